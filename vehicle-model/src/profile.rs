//! A deterministic road event (`road.source` = 2): one half-sine bump or pothole, under
//! both wheel tracks or under one side only, on an otherwise level road.
//!
//! The height of a track at the distance s travelled by the front axle since the start is
//!
//! ```text
//! z(s) = H sin(pi (s - s0) / L)   for s0 < s < s0 + L,   0 elsewhere,
//! ```
//!
//! with H = `road.profile.height` (negative: a pothole of depth |H|), s0 =
//! `road.profile.start` and L = `road.profile.length`. Like the random road it is sampled
//! on the road grid, grid point k at t0 + k*ds where the front wheels are at
//! s_k = v * (k * ds), interpolated linearly in between, and the rear wheels see the front
//! track of their side delayed by wheelbase / v. A grid value depends on k alone, so the
//! road applied is bit-identical for any communication step; evaluating z(v (t - t0)) at
//! every RK4 stage instead would not be, because a master's clock t0 + h + h + ... drifts
//! off k*ds by rounding, and it would move the road's kinks off the substep ends that the
//! solver already places at grid points for the random road.

use serde::{Deserialize, Serialize};

use crate::error::PlantError;
use crate::names;

/// Which wheel tracks carry the event.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum ProfileSide {
    /// Both tracks: the event spans the lane (FMI `road.profile.side` = 0).
    #[default]
    Both,
    /// Right wheels only, stations 1 and 3 (FMI 1).
    Right,
    /// Left wheels only, stations 2 and 4 (FMI 2).
    Left,
}

impl ProfileSide {
    /// The FMI Integer value of `road.profile.side`.
    pub fn to_fmi(self) -> i32 {
        match self {
            ProfileSide::Both => 0,
            ProfileSide::Right => 1,
            ProfileSide::Left => 2,
        }
    }

    /// Whether the track of `side` (0 right, 1 left) carries the event.
    fn covers(self, side: usize) -> bool {
        match self {
            ProfileSide::Both => true,
            ProfileSide::Right => side == 0,
            ProfileSide::Left => side == 1,
        }
    }
}

impl TryFrom<i32> for ProfileSide {
    type Error = PlantError;

    fn try_from(v: i32) -> Result<Self, PlantError> {
        match v {
            0 => Ok(ProfileSide::Both),
            1 => Ok(ProfileSide::Right),
            2 => Ok(ProfileSide::Left),
            _ => Err(PlantError::param(
                names::ROAD_PROFILE_SIDE,
                f64::from(v),
                "must be 0 (both tracks), 1 (right) or 2 (left)",
            )),
        }
    }
}

/// The event of the built-in profile source.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ProfileParams {
    /// s0: distance the front axle travels before its wheels reach the event, m.
    pub start: f64,
    /// L: length of the event along the road, m.
    pub length: f64,
    /// H: height of the bump, m; negative for a pothole.
    pub height: f64,
    pub side: ProfileSide,
}

impl Default for ProfileParams {
    /// A 5 cm high, 0.5 m long bump across the lane, 10 m ahead (1.8 s at 20 km/h).
    fn default() -> Self {
        ProfileParams {
            start: 10.0,
            length: 0.5,
            height: 0.05,
            side: ProfileSide::Both,
        }
    }
}

impl ProfileParams {
    pub fn validate(&self) -> Result<(), PlantError> {
        if !self.start.is_finite() {
            return Err(PlantError::param(
                names::ROAD_PROFILE_START,
                self.start,
                "must be finite",
            ));
        }
        if !(self.length.is_finite() && self.length > 0.0) {
            return Err(PlantError::param(
                names::ROAD_PROFILE_LENGTH,
                self.length,
                "must be finite and > 0",
            ));
        }
        if !self.height.is_finite() {
            return Err(PlantError::param(
                names::ROAD_PROFILE_HEIGHT,
                self.height,
                "must be finite",
            ));
        }
        Ok(())
    }
}

/// Odd Taylor terms of sin up to x^25: on [0, pi/2] the first omitted term is below
/// (pi/2)^27 / 27! < 2e-23, far under half an ulp of the result.
const SIN_TERMS: usize = 13;

/// The profile as the generator evaluates it on its grid.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub(crate) struct Profile {
    speed: f64,
    ds: f64,
    start: f64,
    length: f64,
    height: f64,
    side: ProfileSide,
    /// (-1)^k / (2k + 1)!, the coefficients of sin x / x in x^2.
    sin_coeffs: [f64; SIN_TERMS],
}

impl Profile {
    /// The profile of `p` for a vehicle at `speed` (m/s) on a road grid of `ds` (s).
    pub(crate) fn new(p: &ProfileParams, speed: f64, ds: f64) -> Profile {
        let mut sin_coeffs = [1.0; SIN_TERMS];
        for k in 1..SIN_TERMS {
            let n = (2 * k) as f64;
            sin_coeffs[k] = -sin_coeffs[k - 1] / (n * (n + 1.0));
        }
        Profile {
            speed,
            ds,
            start: p.start,
            length: p.length,
            height: p.height,
            side: p.side,
            sin_coeffs,
        }
    }

    /// True when the road stays level: no height, or a vehicle that never gets there.
    pub(crate) fn is_flat(&self) -> bool {
        self.height == 0.0 || self.speed == 0.0
    }

    /// Height of the track of `side` (0 right, 1 left) at grid point `j` (>= 0, integral).
    pub(crate) fn grid_value(&self, side: usize, j: f64) -> f64 {
        if !self.side.covers(side) {
            return 0.0;
        }
        let s = self.speed * (j * self.ds);
        let u = (s - self.start) / self.length;
        // Outside the event, and at its ends where sin(0) = sin(pi) = 0, the road is level.
        if !(u > 0.0 && u < 1.0) {
            return 0.0;
        }
        self.height * self.sin_pi(u)
    }

    /// sin(pi u) for u in (0, 1) from +, -, * and / only, so that the heights are the same
    /// bits on every platform (the reason `portable` exists; the platform's `sin` may round
    /// differently).
    fn sin_pi(&self, u: f64) -> f64 {
        // sin(pi u) = sin(pi (1 - u)); 1 - u is exact for u >= 0.5 (Sterbenz).
        let r = if u > 0.5 { 1.0 - u } else { u };
        let x = std::f64::consts::PI * r;
        let x2 = x * x;
        let mut acc = 0.0;
        for c in self.sin_coeffs.iter().rev() {
            acc = acc * x2 + c;
        }
        x * acc
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::params::{PlantParams, RoadSource};
    use crate::plant::Plant;
    use crate::road::{RoadGenerator, RoadPoint};

    const NO_FORCE: [f64; 4] = [0.0; 4];
    const NO_ROAD: [RoadPoint; 4] = [RoadPoint { z: 0.0, vz: 0.0 }; 4];

    fn params(side: ProfileSide, height: f64) -> PlantParams {
        let mut p = PlantParams::default();
        p.road.source = RoadSource::Profile;
        p.road.profile = ProfileParams {
            start: 3.0,
            length: 0.8,
            height,
            side,
        };
        p
    }

    /// The formula of the module documentation with the platform's sin.
    fn formula(p: &PlantParams, s: f64) -> f64 {
        let q = &p.road.profile;
        let u = (s - q.start) / q.length;
        if u > 0.0 && u < 1.0 {
            q.height * (std::f64::consts::PI * u).sin()
        } else {
            0.0
        }
    }

    #[test]
    fn sin_pi_is_within_two_ulp_of_sin() {
        let p = Profile::new(&ProfileParams::default(), 1.0, 1e-3);
        for k in 1..100_000 {
            let u = k as f64 / 100_000.0;
            // Against sin of the same reduced argument: PI * u itself rounds by up to half
            // an ulp of 3.1, which would dominate the comparison for u near 1.
            let r = if u > 0.5 { 1.0 - u } else { u };
            let (ours, libm) = (p.sin_pi(u), (std::f64::consts::PI * r).sin());
            assert!(
                (ours - libm).abs() <= 2.0 * f64::EPSILON * libm,
                "u = {u}: {ours} vs {libm}"
            );
        }
    }

    #[test]
    fn grid_values_follow_the_formula_and_the_rear_follows_the_front() {
        let p = params(ProfileSide::Both, 0.06);
        let (v, ds) = (p.road.speed, p.road.sample_step);
        let mut g = RoadGenerator::new(&p.road, p.vehicle.wheelbase(), 0.0).expect("valid");
        let delay = g.rear_delay()[0];
        let mut peak = 0.0f64;
        for k in 0..3000 {
            let t = k as f64 * ds;
            let r = g.sample(t);
            let front = formula(&p, v * (k as f64 * ds));
            for (i, station) in r.iter().take(2).enumerate() {
                assert!((station.z - front).abs() <= 1e-15, "station {i}, t = {t}");
            }
            peak = peak.max(r[0].z);
            // A rear wheel is where its front wheel was one wheelbase earlier.
            let rear_s = v * (t - delay);
            let rear = if rear_s > 0.0 { formula(&p, rear_s) } else { 0.0 };
            // Off the grid by the delay: the linear interpolation error, H (pi/L)^2 (v ds)^2 / 8 < 4e-6.
            assert!((r[2].z - rear).abs() < 1e-5 && (r[3].z - rear).abs() < 1e-5, "t = {t}");
        }
        // The bump is reached and its crest is sampled within a grid step of its top.
        assert!(peak > 0.0599 && peak <= 0.06, "{peak}");
    }

    #[test]
    fn one_side_only() {
        for (side, loaded, level) in [
            (ProfileSide::Right, [0, 2], [1, 3]),
            (ProfileSide::Left, [1, 3], [0, 2]),
        ] {
            let p = params(side, -0.04);
            let mut g = RoadGenerator::new(&p.road, p.vehicle.wheelbase(), 0.0).expect("valid");
            let mut lowest = [0.0f64; 4];
            for k in 0..3000 {
                let r = g.sample(k as f64 * 1e-3);
                for (low, station) in lowest.iter_mut().zip(r) {
                    *low = low.min(station.z);
                }
            }
            for i in loaded {
                assert!(lowest[i] < -0.039, "{side:?}: station {}", i + 1);
            }
            for i in level {
                assert_eq!(lowest[i], 0.0, "{side:?}: station {}", i + 1);
            }
        }
    }

    /// The road the plant applies at the multiples of 37 ms, for communication step `h`.
    fn road_at_marks(p: &PlantParams, h: f64, steps_per_mark: usize, marks: usize) -> Vec<[RoadPoint; 4]> {
        let mut plant = Plant::new(p.clone()).expect("valid");
        let mut out = Vec::new();
        for _ in 0..marks {
            for _ in 0..steps_per_mark {
                plant.step(h, &NO_FORCE, &NO_ROAD).expect("step");
            }
            out.push(plant.outputs().road);
        }
        out
    }

    #[test]
    fn bit_identical_for_any_communication_step() {
        let p = params(ProfileSide::Both, 0.05);
        // 37 ms = 37 steps of 1 ms = 100 steps of 0.37 ms; 60 marks = 2.22 s, past the
        // front (0.54 s) and the rear (1.4 s) passing the event.
        let a = road_at_marks(&p, 1e-3, 37, 60);
        let b = road_at_marks(&p, 0.37e-3, 100, 60);
        assert_eq!(a, b);
        assert!(a.iter().any(|r| r[0].z > 0.01) && a.iter().any(|r| r[3].z > 0.01));
    }

    #[test]
    fn flat_when_there_is_nothing_to_meet() {
        let mut p = params(ProfileSide::Both, 0.0);
        let g = RoadGenerator::new(&p.road, p.vehicle.wheelbase(), 0.0).expect("valid");
        assert!(g.is_flat());
        p.road.profile.height = 0.05;
        p.road.speed = 0.0;
        let g = RoadGenerator::new(&p.road, p.vehicle.wheelbase(), 0.0).expect("valid");
        assert!(g.is_flat());
    }

    #[test]
    fn invalid_parameters_are_named() {
        let mut p = params(ProfileSide::Both, 0.05);
        p.road.profile.length = 0.0;
        assert!(
            matches!(p.validate(), Err(PlantError::InvalidParameter { name, .. }) if name == "road.profile.length")
        );
        let mut p = params(ProfileSide::Both, f64::NAN);
        assert!(
            matches!(p.validate(), Err(PlantError::InvalidParameter { name, .. }) if name == "road.profile.height")
        );
        p.road.profile.height = 0.05;
        p.road.profile.start = f64::INFINITY;
        assert!(matches!(p.validate(), Err(PlantError::InvalidParameter { name, .. }) if name == "road.profile.start"));
        assert_eq!(ProfileSide::try_from(2), Ok(ProfileSide::Left));
        assert!(ProfileSide::try_from(3).is_err());
    }

    #[test]
    fn restored_state_keeps_the_profile() {
        let p = params(ProfileSide::Right, 0.05);
        let mut a = Plant::new(p).expect("valid");
        for _ in 0..500 {
            a.step(1e-3, &NO_FORCE, &NO_ROAD).expect("step");
        }
        let bytes = postcard::to_allocvec(&a).expect("serialize");
        let b: Plant = postcard::from_bytes(&bytes).expect("deserialize");
        assert_eq!(a, b, "the profile travels with the state");
        let mut b = b.restored().expect("a consistent state");
        for _ in 0..1000 {
            a.step(1e-3, &NO_FORCE, &NO_ROAD).expect("step");
            b.step(1e-3, &NO_FORCE, &NO_ROAD).expect("step");
        }
        assert_eq!(a.outputs(), b.outputs());
        assert!(
            a.outputs().road[0].z == 0.0 && a.state()[3] != 0.0,
            "the right front wheel went over it"
        );
    }
}
