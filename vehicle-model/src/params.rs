//! Parameters of the plant with the defaults of `spec/parameters.md`.

use serde::{Deserialize, Serialize};

use crate::error::PlantError;
use crate::names;
use crate::profile::ProfileParams;

/// One wheel station: suspension (eqs. 3-5), unsprung mass and tyre.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct StationParams {
    /// Signed x of the station from the CG (front +), m.
    pub lx: f64,
    /// Signed y of the station from the CG (left +), m.
    pub ly: f64,
    /// Linear suspension stiffness, N/m.
    pub ka: f64,
    /// Linear damping, N.s/m.
    pub ca: f64,
    /// Cubic stiffness coefficient, 1/m^2 (force term eps*ka*dy^3).
    pub eps: f64,
    /// Asymmetric damping |dy'| coefficient, N.s/m.
    pub cb: f64,
    /// Square-root damping coefficient, N.(s/m)^0.5.
    pub cc: f64,
    /// Unsprung mass, kg.
    pub mu: f64,
    /// Tyre stiffness, N/m.
    pub kw: f64,
    /// Tyre damping, N.s/m.
    pub cw: f64,
}

impl StationParams {
    /// Front station of the reconstructed truck crane at lateral position `ly`.
    pub fn front(ly: f64) -> Self {
        StationParams {
            lx: 2.8,
            ly,
            ka: 4.5e5,
            ca: 2.4e4,
            eps: 50.0,
            cb: 7.2e3,
            cc: 2.4e3,
            mu: 500.0,
            kw: 1.0e6,
            cw: 1.0e3,
        }
    }

    /// Rear (lumped tandem) station at lateral position `ly`.
    pub fn rear(ly: f64) -> Self {
        StationParams {
            lx: -2.0,
            ly,
            ka: 6.0e5,
            ca: 3.2e4,
            eps: 50.0,
            cb: 9.6e3,
            cc: 3.2e3,
            mu: 1200.0,
            kw: 2.5e6,
            cw: 2.5e3,
        }
    }
}

impl Default for StationParams {
    /// Station 1 (front right).
    fn default() -> Self {
        StationParams::front(-1.0)
    }
}

/// Sprung body and its four stations (order 1 FR, 2 FL, 3 RR, 4 RL).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct VehicleParams {
    /// Nominal sprung mass, kg.
    pub mass: f64,
    /// Nominal pitch inertia, kg.m^2.
    pub iy: f64,
    /// Nominal roll inertia, kg.m^2.
    pub ix: f64,
    pub stations: [StationParams; 4],
    /// Gravity, m/s^2 (only the extra load feels it: states are deviations).
    pub g: f64,
    /// Suspension travel limit, m (reporting only).
    pub travel_limit: f64,
}

impl Default for VehicleParams {
    fn default() -> Self {
        VehicleParams {
            mass: 24000.0,
            iy: 1.5e5,
            ix: 2.4e4,
            stations: [
                StationParams::front(-1.0),
                StationParams::front(1.0),
                StationParams::rear(-1.0),
                StationParams::rear(1.0),
            ],
            g: 9.81,
            travel_limit: 0.12,
        }
    }
}

/// Load mismatch (equations.md section 4).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LoadParams {
    /// r: true mass and inertias are (1 + r) times nominal from `time` on.
    pub ratio: f64,
    /// t_L, s (absolute simulation time).
    pub time: f64,
    /// x_L, m (body frame).
    pub x: f64,
    /// y_L, m (body frame).
    pub y: f64,
}

impl Default for LoadParams {
    fn default() -> Self {
        LoadParams {
            ratio: 0.4,
            time: 0.0,
            x: 0.0,
            y: 0.0,
        }
    }
}

/// Where the road under the tyres comes from.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum RoadSource {
    /// Built-in seeded ISO 8608 generator (FMI `road.source` = 0).
    #[default]
    Generator,
    /// `roadInput[i].z/vz` inputs (FMI `road.source` = 1).
    External,
    /// Built-in deterministic event, a half-sine bump or pothole (FMI `road.source` = 2).
    Profile,
}

impl RoadSource {
    /// The FMI Integer value of `road.source`.
    pub fn to_fmi(self) -> i32 {
        match self {
            RoadSource::Generator => 0,
            RoadSource::External => 1,
            RoadSource::Profile => 2,
        }
    }
}

impl TryFrom<i32> for RoadSource {
    type Error = PlantError;

    fn try_from(v: i32) -> Result<Self, PlantError> {
        match v {
            0 => Ok(RoadSource::Generator),
            1 => Ok(RoadSource::External),
            2 => Ok(RoadSource::Profile),
            _ => Err(PlantError::param(
                names::ROAD_SOURCE,
                f64::from(v),
                "must be 0 (generator), 1 (external) or 2 (profile)",
            )),
        }
    }
}

/// Road (equations.md section 3).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RoadParams {
    pub source: RoadSource,
    pub seed: u64,
    /// Vehicle speed, m/s.
    pub speed: f64,
    /// Gq(n0), m^3.
    pub gq: f64,
    /// Reference spatial frequency, 1/m.
    pub n0: f64,
    /// Lower cut-off spatial frequency, 1/m.
    pub nc: f64,
    /// Left/right correlation of the white noises.
    pub correlation: f64,
    /// Two-sided intensity S_w of the white noise.
    pub noise_intensity: f64,
    /// Road grid step, s.
    pub sample_step: f64,
    /// The event of the Profile source (unused by the others).
    pub profile: ProfileParams,
}

impl Default for RoadParams {
    fn default() -> Self {
        RoadParams {
            source: RoadSource::Generator,
            seed: 1,
            speed: 20.0 / 3.6,
            gq: 2560e-6,
            n0: 0.1,
            nc: 0.011,
            correlation: 0.6,
            noise_intensity: 0.5,
            sample_step: 1e-3,
            profile: ProfileParams::default(),
        }
    }
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SolverParams {
    /// Fixed RK4 step, s.
    pub step: f64,
}

impl Default for SolverParams {
    fn default() -> Self {
        SolverParams { step: 1e-3 }
    }
}

#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct PlantParams {
    pub vehicle: VehicleParams,
    pub load: LoadParams,
    pub road: RoadParams,
    pub solver: SolverParams,
}

fn finite(name: impl FnOnce() -> String, v: f64) -> Result<(), PlantError> {
    if v.is_finite() {
        Ok(())
    } else {
        Err(PlantError::param(name(), v, "must be finite"))
    }
}

fn positive(name: impl FnOnce() -> String, v: f64) -> Result<(), PlantError> {
    if v.is_finite() && v > 0.0 {
        Ok(())
    } else {
        Err(PlantError::param(name(), v, "must be finite and > 0"))
    }
}

fn non_negative(name: impl FnOnce() -> String, v: f64) -> Result<(), PlantError> {
    if v.is_finite() && v >= 0.0 {
        Ok(())
    } else {
        Err(PlantError::param(name(), v, "must be finite and >= 0"))
    }
}

impl StationParams {
    fn validate(&self, i: usize) -> Result<(), PlantError> {
        let n = |what: &'static str| move || names::station(i, what);
        finite(n("lx"), self.lx)?;
        finite(n("ly"), self.ly)?;
        positive(n("ka"), self.ka)?;
        non_negative(n("ca"), self.ca)?;
        non_negative(n("eps"), self.eps)?;
        finite(n("cb"), self.cb)?;
        // The damper power is ca*v^2 + cb*v*|v| + cc*|v|^1.5: it stays >= 0 in
        // both rebound and compression only if |cb| <= ca and cc >= 0. A
        // negative cc would also dominate near v = 0 and make the equilibrium
        // unstable.
        if self.cb.abs() > self.ca {
            return Err(PlantError::param(
                names::station(i, "cb"),
                self.cb,
                "|cb| must not exceed ca, else the damper pumps energy in (compression damping ca - cb < 0)",
            ));
        }
        non_negative(n("cc"), self.cc)?;
        positive(n("mu"), self.mu)?;
        positive(n("kw"), self.kw)?;
        non_negative(n("cw"), self.cw)?;
        Ok(())
    }
}

impl VehicleParams {
    /// Wheelbase of the right (stations 1, 3) and left (2, 4) side, m.
    pub fn wheelbase(&self) -> [f64; 2] {
        let s = &self.stations;
        [s[0].lx - s[2].lx, s[1].lx - s[3].lx]
    }

    pub fn validate(&self) -> Result<(), PlantError> {
        positive(|| names::BODY_MASS.into(), self.mass)?;
        positive(|| names::BODY_IY.into(), self.iy)?;
        positive(|| names::BODY_IX.into(), self.ix)?;
        for (i, s) in self.stations.iter().enumerate() {
            s.validate(i)?;
        }
        let s = &self.stations;
        // Station order is fixed (1 FR, 2 FL, 3 RR, 4 RL): the rear stations
        // follow the front track, so they must be behind it, and the right
        // ones must be right of the left ones for the tracks to be assigned
        // to the right wheels.
        for (front, rear) in [(0, 2), (1, 3)] {
            if s[front].lx <= s[rear].lx {
                return Err(PlantError::param(
                    names::station(rear, "lx"),
                    s[rear].lx,
                    "rear station must be behind the front station of its side",
                ));
            }
        }
        for (right, left) in [(0, 1), (2, 3)] {
            if s[right].ly >= s[left].ly {
                return Err(PlantError::param(
                    names::station(left, "ly"),
                    s[left].ly,
                    "left station must be left of the right station of its axle",
                ));
            }
        }
        non_negative(|| names::GRAVITY.into(), self.g)?;
        positive(|| names::TRAVEL_LIMIT.into(), self.travel_limit)?;
        Ok(())
    }
}

impl LoadParams {
    pub fn validate(&self) -> Result<(), PlantError> {
        finite(|| names::LOAD_RATIO.into(), self.ratio)?;
        if self.ratio <= -1.0 {
            return Err(PlantError::param(
                names::LOAD_RATIO,
                self.ratio,
                "must be > -1 (the true mass (1 + r)*m must stay positive)",
            ));
        }
        finite(|| names::LOAD_TIME.into(), self.time)?;
        finite(|| names::LOAD_X.into(), self.x)?;
        finite(|| names::LOAD_Y.into(), self.y)?;
        Ok(())
    }
}

impl RoadParams {
    pub fn validate(&self) -> Result<(), PlantError> {
        non_negative(|| names::ROAD_SPEED.into(), self.speed)?;
        non_negative(|| names::ROAD_GQ.into(), self.gq)?;
        positive(|| names::ROAD_N0.into(), self.n0)?;
        non_negative(|| names::ROAD_NC.into(), self.nc)?;
        finite(|| names::ROAD_CORRELATION.into(), self.correlation)?;
        if self.correlation.abs() > 1.0 {
            return Err(PlantError::param(
                names::ROAD_CORRELATION,
                self.correlation,
                "must lie in [-1, 1]",
            ));
        }
        non_negative(|| names::ROAD_NOISE_INTENSITY.into(), self.noise_intensity)?;
        positive(|| names::ROAD_SAMPLE_STEP.into(), self.sample_step)?;
        self.profile.validate()
    }
}

impl SolverParams {
    pub fn validate(&self) -> Result<(), PlantError> {
        positive(|| names::SOLVER_STEP.into(), self.step)
    }
}

impl PlantParams {
    /// Checks every value; the error names the offending FMI parameter.
    pub fn validate(&self) -> Result<(), PlantError> {
        self.vehicle.validate()?;
        self.load.validate()?;
        self.road.validate()?;
        self.solver.validate()?;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn name_of(e: PlantError) -> (String, f64) {
        match e {
            PlantError::InvalidParameter { name, value, .. } => (name, value),
            other => panic!("unexpected {other:?}"),
        }
    }

    #[test]
    fn defaults_are_valid() {
        PlantParams::default().validate().expect("defaults valid");
    }

    #[test]
    fn errors_name_the_fmi_parameter() {
        let mut p = PlantParams::default();
        p.vehicle.mass = -1.0;
        assert_eq!(name_of(p.validate().unwrap_err()), ("body.mass".into(), -1.0));

        let mut p = PlantParams::default();
        p.vehicle.stations[1].ka = 0.0;
        assert_eq!(name_of(p.validate().unwrap_err()), ("suspension[2].ka".into(), 0.0));

        let mut p = PlantParams::default();
        p.vehicle.stations[2].cb = 4.0e4;
        assert_eq!(name_of(p.validate().unwrap_err()), ("suspension[3].cb".into(), 4.0e4));

        let mut p = PlantParams::default();
        p.road.correlation = 1.5;
        assert_eq!(name_of(p.validate().unwrap_err()), ("road.correlation".into(), 1.5));

        let mut p = PlantParams::default();
        p.solver.step = f64::NAN;
        let (n, v) = name_of(p.validate().unwrap_err());
        assert_eq!(n, "solver.step");
        assert!(v.is_nan());

        let mut p = PlantParams::default();
        p.road.sample_step = 0.0;
        assert_eq!(name_of(p.validate().unwrap_err()), ("road.sampleStep".into(), 0.0));

        let mut p = PlantParams::default();
        p.load.ratio = -1.0;
        assert_eq!(name_of(p.validate().unwrap_err()), ("load.ratio".into(), -1.0));

        let mut p = PlantParams::default();
        p.vehicle.stations[3].mu = f64::INFINITY;
        assert_eq!(name_of(p.validate().unwrap_err()).0, "wheel[4].mass".to_string());

        let mut p = PlantParams::default();
        p.vehicle.stations[2].lx = 3.0;
        assert_eq!(name_of(p.validate().unwrap_err()), ("suspension[3].lx".into(), 3.0));
    }

    #[test]
    fn boundary_values_accepted() {
        let mut p = PlantParams::default();
        p.road.speed = 0.0;
        p.road.gq = 0.0;
        p.road.nc = 0.0;
        p.road.correlation = -1.0;
        p.load.ratio = -0.5;
        for s in &mut p.vehicle.stations {
            s.ca = 0.0;
            s.cb = 0.0;
            s.cc = 0.0;
            s.eps = 0.0;
            s.cw = 0.0;
        }
        p.validate().expect("boundary values are legal");
    }

    #[test]
    fn road_source_fmi_mapping() {
        assert_eq!(RoadSource::try_from(0), Ok(RoadSource::Generator));
        assert_eq!(RoadSource::try_from(1), Ok(RoadSource::External));
        assert_eq!(RoadSource::try_from(2), Ok(RoadSource::Profile));
        assert!(RoadSource::try_from(3).is_err());
        assert_eq!(RoadSource::External.to_fmi(), 1);
        assert_eq!(RoadSource::Profile.to_fmi(), 2);
    }
}
