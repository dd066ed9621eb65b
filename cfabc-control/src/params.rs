use serde::{Deserialize, Serialize};

use crate::alloc;
use crate::error::ControlError;

/// FMI prefixes of the three channels, in the order used by every
/// `[_; 3]` array of this crate.
pub const CHANNEL_NAMES: [&str; 3] = ["heave", "pitch", "roll"];

/// Which control law drives the actuators (FMI Integer `mode`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum Mode {
    Passive = 0,
    Cbc = 1,
    Cfabc = 2,
    /// CFABC with the LESO estimate `z3` in place of the network output.
    CfabcLeso = 3,
}

impl TryFrom<i32> for Mode {
    type Error = ControlError;
    fn try_from(value: i32) -> Result<Self, Self::Error> {
        match value {
            0 => Ok(Mode::Passive),
            1 => Ok(Mode::Cbc),
            2 => Ok(Mode::Cfabc),
            3 => Ok(Mode::CfabcLeso),
            _ => Err(ControlError::InvalidChoice {
                name: "mode",
                value,
                allowed: "0 passive, 1 CBC, 2 CFABC, 3 CFABC with LESO compensation",
            }),
        }
    }
}

/// Where `x_d, x_d', x_d''` come from (FMI Integer `reference.mode`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum ReferenceMode {
    Zero = 0,
    Terrain = 1,
    External = 2,
}

impl TryFrom<i32> for ReferenceMode {
    type Error = ControlError;
    fn try_from(value: i32) -> Result<Self, Self::Error> {
        match value {
            0 => Ok(ReferenceMode::Zero),
            1 => Ok(ReferenceMode::Terrain),
            2 => Ok(ReferenceMode::External),
            _ => Err(ControlError::InvalidChoice {
                name: "reference.mode",
                value,
                allowed: "0 zero, 1 terrain-following, 2 external",
            }),
        }
    }
}

/// What the controller believes about the vehicle (it never sees the
/// overload). Station order FR, FL, RR, RL.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct NominalModel {
    pub mass: f64,
    pub iy: f64,
    pub ix: f64,
    pub lx: [f64; 4],
    pub ly: [f64; 4],
    pub ka: [f64; 4],
    pub ca: [f64; 4],
}

impl Default for NominalModel {
    fn default() -> Self {
        Self {
            mass: 24000.0,
            iy: 1.5e5,
            ix: 2.4e4,
            lx: [2.8, 2.8, -2.0, -2.0],
            ly: [-1.0, 1.0, -1.0, 1.0],
            ka: [4.5e5, 4.5e5, 6.0e5, 6.0e5],
            ca: [2.4e4, 2.4e4, 3.2e4, 3.2e4],
        }
    }
}

/// Gains of one channel. `cbc_*` belong to the CBC baseline only; the rest
/// to CFABC (and `u_max` to both).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ChannelGains {
    pub k1: f64,
    pub k2: f64,
    pub kb1: f64,
    pub kb2: f64,
    pub a1: f64,
    pub a2: f64,
    pub wn: f64,
    pub zeta: f64,
    pub zw: f64,
    pub xi: f64,
    pub gamma: f64,
    pub chi: f64,
    pub psi1: f64,
    pub psi2: f64,
    pub cbc_k1: f64,
    pub cbc_kb1: f64,
    pub u_max: f64,
    pub rbf_scale_x: f64,
    pub rbf_scale_v: f64,
}

impl ChannelGains {
    /// FMI name suffixes of the fields, in declaration order (the full name
    /// is `"<channel>.<suffix>"`, e.g. `heave.cbcKb1`).
    pub const FIELD_NAMES: [&'static str; 19] = [
        "k1",
        "k2",
        "kb1",
        "kb2",
        "a1",
        "a2",
        "wn",
        "zeta",
        "zw",
        "xi",
        "gamma",
        "chi",
        "psi1",
        "psi2",
        "cbcK1",
        "cbcKb1",
        "uMax",
        "rbfScaleX",
        "rbfScaleV",
    ];

    /// Field values in the order of [`Self::FIELD_NAMES`].
    pub fn values(&self) -> [f64; 19] {
        [
            self.k1,
            self.k2,
            self.kb1,
            self.kb2,
            self.a1,
            self.a2,
            self.wn,
            self.zeta,
            self.zw,
            self.xi,
            self.gamma,
            self.chi,
            self.psi1,
            self.psi2,
            self.cbc_k1,
            self.cbc_kb1,
            self.u_max,
            self.rbf_scale_x,
            self.rbf_scale_v,
        ]
    }

    fn common(u_max: f64, rbf_scale_x: f64, rbf_scale_v: f64) -> Self {
        Self {
            k1: 3.0,
            k2: 0.02,
            kb1: 6.0,
            kb2: 0.02,
            a1: 2.0,
            a2: 5.0,
            wn: 60.0,
            zeta: 0.9,
            zw: 5.0,
            xi: 2.0,
            gamma: 0.01,
            chi: 0.001,
            psi1: 40.0,
            psi2: 0.5,
            cbc_k1: 3.0,
            cbc_kb1: 6.0,
            u_max,
            rbf_scale_x,
            rbf_scale_v,
        }
    }

    pub fn heave() -> Self {
        Self::common(2.0e5, 0.08, 0.4)
    }

    pub fn pitch() -> Self {
        Self::common(2.0e5, 0.02, 0.15)
    }

    pub fn roll() -> Self {
        Self::common(1.0e5, 0.02, 0.15)
    }
}

impl Default for ChannelGains {
    fn default() -> Self {
        Self::heave()
    }
}

/// Grid of Gaussian nodes, `nodes_per_axis^2` per channel, over the
/// normalised inputs `[x/sx, v/sv]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RbfLayout {
    pub nodes_per_axis: u32,
    /// Centres lie evenly in `[-span, span]` on both axes.
    pub span: f64,
    /// Width `b` of `exp(-|X - c|^2 / b^2)`.
    pub width: f64,
}

impl RbfLayout {
    /// Caps the network at 64 x 64 nodes per channel so that a typo cannot
    /// make every step take seconds.
    pub const MAX_NODES_PER_AXIS: u32 = 64;
}

impl Default for RbfLayout {
    fn default() -> Self {
        Self {
            nodes_per_axis: 5,
            span: 1.0,
            width: 1.0,
        }
    }
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ControllerParams {
    pub mode: Mode,
    pub reference_mode: ReferenceMode,
    /// -3 dB cut-off frequency of the critically damped second-order
    /// terrain reference filter, Hz (its double pole sits at
    /// `reference_cutoff / sqrt(sqrt(2) - 1)`, 1.554 times higher).
    pub reference_cutoff: f64,
    pub cancel_nominal: bool,
    pub nominal: NominalModel,
    /// Heave, pitch, roll.
    pub channels: [ChannelGains; 3],
    pub rbf: RbfLayout,
    /// LESO bandwidth `w_o`, rad/s.
    pub leso_bandwidth: f64,
    /// Per-actuator force rating, N; `<= 0` or infinite disables the clip.
    pub actuator_rating: f64,
    /// Internal integration step, s.
    pub step: f64,
}

impl Default for ControllerParams {
    fn default() -> Self {
        Self {
            mode: Mode::Cfabc,
            reference_mode: ReferenceMode::Terrain,
            reference_cutoff: 0.3,
            cancel_nominal: false,
            nominal: NominalModel::default(),
            channels: [ChannelGains::heave(), ChannelGains::pitch(), ChannelGains::roll()],
            rbf: RbfLayout::default(),
            leso_bandwidth: 100.0,
            actuator_rating: 80e3,
            step: 1e-3,
        }
    }
}

/// Explicit RK4 is stable on the negative real axis up to |h*lambda| of
/// about 2.78; a bound of 1 keeps the fastest internal pole well inside the
/// accurate region, not just the stable one.
pub(crate) const MAX_STEP_TIMES_RATE: f64 = 1.0;

fn invalid(name: impl Into<String>, value: f64, reason: &'static str) -> ControlError {
    ControlError::InvalidParameter {
        name: name.into(),
        value,
        reason,
    }
}

fn positive(name: &str, value: f64) -> Result<(), ControlError> {
    if !value.is_finite() {
        return Err(invalid(name, value, "must be finite"));
    }
    if value <= 0.0 {
        return Err(invalid(name, value, "must be positive"));
    }
    Ok(())
}

fn non_negative(name: &str, value: f64) -> Result<(), ControlError> {
    if !value.is_finite() {
        return Err(invalid(name, value, "must be finite"));
    }
    if value < 0.0 {
        return Err(invalid(name, value, "must not be negative"));
    }
    Ok(())
}

fn finite(name: &str, value: f64) -> Result<(), ControlError> {
    if value.is_finite() {
        Ok(())
    } else {
        Err(invalid(name, value, "must be finite"))
    }
}

impl ControllerParams {
    pub fn validate(&self) -> Result<(), ControlError> {
        let n = &self.nominal;
        positive("nominal.mass", n.mass)?;
        positive("nominal.Iy", n.iy)?;
        positive("nominal.Ix", n.ix)?;
        for i in 0..4 {
            finite(&format!("nominal.lx[{}]", i + 1), n.lx[i])?;
            finite(&format!("nominal.ly[{}]", i + 1), n.ly[i])?;
            non_negative(&format!("nominal.ka[{}]", i + 1), n.ka[i])?;
            non_negative(&format!("nominal.ca[{}]", i + 1), n.ca[i])?;
        }
        // Hadamard: det(A) <= prod(A_ii) for a symmetric positive
        // semi-definite A, so this ratio lies in [0, 1] whatever the units
        // and is near 0 exactly when M has (nearly) dependent rows.
        let (mmt, det) = alloc::mmt_and_det(&n.lx, &n.ly);
        let diag = mmt[0][0] * mmt[1][1] * mmt[2][2];
        let ratio = if diag > 0.0 { det / diag } else { 0.0 };
        if ratio <= 1e-9 {
            // Tell the user which lever arms to look at: lx when the x
            // positions alone are degenerate (all equal), ly otherwise
            // (equal y positions or collinear stations).
            let lx_diag = mmt[0][0] * mmt[1][1];
            let lx_minor = lx_diag - mmt[0][1] * mmt[0][1];
            let (name, value) = if lx_minor <= 1e-9 * lx_diag {
                ("nominal.lx", n.lx[0])
            } else {
                ("nominal.ly", n.ly[0])
            };
            return Err(invalid(
                name,
                value,
                "the lever arms make M singular: heave, pitch and roll cannot be commanded independently",
            ));
        }

        for (c, g) in self.channels.iter().enumerate() {
            let prefix = CHANNEL_NAMES[c];
            for (suffix, value) in ChannelGains::FIELD_NAMES.iter().zip(g.values()) {
                let name = format!("{prefix}.{suffix}");
                match *suffix {
                    "wn" | "zeta" | "uMax" | "rbfScaleX" | "rbfScaleV" => positive(&name, value)?,
                    _ => non_negative(&name, value)?,
                }
            }
        }

        let r = &self.rbf;
        if r.nodes_per_axis == 0 || r.nodes_per_axis > RbfLayout::MAX_NODES_PER_AXIS {
            return Err(invalid(
                "rbf.nodesPerAxis",
                f64::from(r.nodes_per_axis),
                "must lie in 1..=64",
            ));
        }
        non_negative("rbf.span", r.span)?;
        positive("rbf.width", r.width)?;
        positive("leso.bandwidth", self.leso_bandwidth)?;
        positive("reference.cutoff", self.reference_cutoff)?;
        if self.actuator_rating.is_nan() {
            return Err(invalid(
                "actuator.rating",
                self.actuator_rating,
                "must be a number (<= 0 or infinite disables the clip)",
            ));
        }
        positive("controller.step", self.step)?;
        let rate = self.fastest_internal_rate();
        if self.step * rate > MAX_STEP_TIMES_RATE {
            return Err(invalid(
                "controller.step",
                self.step,
                "too large for the fastest internal dynamics (step * max(leso.bandwidth, wn, psi1, ...) must not exceed 1)",
            ));
        }
        Ok(())
    }

    /// Largest eigenvalue magnitude (rad/s) among the linear parts of the
    /// internal dynamics: LESO, command filter, predictor, anti-windup,
    /// eta and reference filter.
    pub(crate) fn fastest_internal_rate(&self) -> f64 {
        let mut rate = self.leso_bandwidth.max(self.reference_pole());
        if matches!(self.mode, Mode::Cfabc | Mode::CfabcLeso) {
            for g in &self.channels {
                // Both poles of s^2 + 2 zeta wn s + wn^2 are bounded by
                // 2 zeta wn (overdamped) or wn (underdamped).
                let filter = g.wn * (2.0 * g.zeta).max(1.0);
                rate = rate.max(filter).max(g.psi1).max(g.a1).max(g.a2).max(g.k1);
            }
        }
        rate
    }

    /// Pole frequency (rad/s) of the terrain reference filter.
    ///
    /// "Cut-off" is read as the -3 dB frequency, its usual meaning: a
    /// critically damped pair of poles at `w` has `|H| = 1/sqrt(2)` at
    /// `w * sqrt(sqrt(2) - 1)`, so the poles sit 1.554 times above it.
    pub fn reference_pole(&self) -> f64 {
        2.0 * std::f64::consts::PI * self.reference_cutoff / (std::f64::consts::SQRT_2 - 1.0).sqrt()
    }

    /// Whether the per-actuator clip is active.
    pub fn rating_enabled(&self) -> bool {
        self.actuator_rating > 0.0 && self.actuator_rating.is_finite()
    }
}
