use serde::{Deserialize, Serialize};

use crate::alloc;
use crate::error::ControlError;
use crate::laws::{cbc_command, saturate, sig};
use crate::params::{ControllerParams, Mode, ReferenceMode};
use crate::portable;

/// Measurements the controller reads at a communication point.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct Measurements {
    pub z: f64,
    pub vz: f64,
    pub pitch: f64,
    pub pitch_rate: f64,
    pub roll: f64,
    pub roll_rate: f64,
    /// `dy_i = z_bi - zu_i`, stations FR, FL, RR, RL.
    pub deflection: [f64; 4],
    /// External reference, per channel `[x_d, x_d', x_d'']`; read only in
    /// [`ReferenceMode::External`].
    pub reference: [[f64; 3]; 3],
}

const BODY_INPUT_NAMES: [&str; 6] = [
    "body.z",
    "body.vz",
    "body.pitch",
    "body.pitchRate",
    "body.roll",
    "body.rollRate",
];
const DEFLECTION_NAMES: [&str; 4] = [
    "suspension[1].deflection",
    "suspension[2].deflection",
    "suspension[3].deflection",
    "suspension[4].deflection",
];
const REFERENCE_NAMES: [[&str; 3]; 3] = [
    ["reference.z", "reference.vz", "reference.az"],
    ["reference.pitch", "reference.pitchRate", "reference.pitchAcc"],
    ["reference.roll", "reference.rollRate", "reference.rollAcc"],
];

#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct ChannelOutputs {
    /// Unsaturated generalized command (N or N.m).
    pub u: f64,
    pub u_sat: f64,
    pub saturated: bool,
    /// Network estimate `W.H` of the lumped disturbance.
    pub network: f64,
    /// LESO estimate `z3` of the same quantity.
    pub leso: f64,
    /// Euclidean norm of the weight vector.
    pub weight_norm: f64,
    /// `x_d`.
    pub reference: f64,
    /// `x_d'`.
    pub reference_rate: f64,
    /// Position error of the active law: `x - x_d - l1` (CFABC modes),
    /// `x - x_d` (CBC, passive).
    pub e: f64,
    /// Velocity error of the active law: `v - r1 - l2` (CFABC modes),
    /// `v - alpha` (CBC), `v - x_d'` (passive).
    pub s: f64,
}

#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct ControlOutputs {
    /// Actuator forces after the rating clip, N (what the plant gets).
    pub force: [f64; 4],
    pub force_unclipped: [f64; 4],
    pub actuator_saturated: [bool; 4],
    /// Heave, pitch, roll.
    pub channels: [ChannelOutputs; 3],
}

/// Scalar internal states of one channel, for inspection.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct ChannelStates {
    pub l1: f64,
    pub l2: f64,
    pub eta: f64,
    pub r1: f64,
    pub r2: f64,
    pub s_hat: f64,
    pub z1: f64,
    pub z2: f64,
    pub z3: f64,
    /// Terrain reference filter position and rate.
    pub reference_x: f64,
    pub reference_v: f64,
}

// Layout of the flat state vector: 11 scalars per channel, then the three
// weight vectors. One flat vector lets a single RK4 routine with four
// preallocated buffers integrate everything.
const L1: usize = 0;
const L2: usize = 1;
const ETA: usize = 2;
const R1: usize = 3;
const R2: usize = 4;
const SHAT: usize = 5;
const Z1: usize = 6;
const Z2: usize = 7;
const Z3: usize = 8;
const XR: usize = 9;
const VR: usize = 10;
const PER_CHANNEL: usize = 11;
const SCALARS: usize = 3 * PER_CHANNEL;

const STATE_NAMES: [[&str; PER_CHANNEL]; 3] = [
    [
        "heave.l1",
        "heave.l2",
        "heave.eta",
        "heave.r1",
        "heave.r2",
        "heave.sHat",
        "heave.leso.z1",
        "heave.leso.z2",
        "heave.leso.z3",
        "heave.reference.x",
        "heave.reference.v",
    ],
    [
        "pitch.l1",
        "pitch.l2",
        "pitch.eta",
        "pitch.r1",
        "pitch.r2",
        "pitch.sHat",
        "pitch.leso.z1",
        "pitch.leso.z2",
        "pitch.leso.z3",
        "pitch.reference.x",
        "pitch.reference.v",
    ],
    [
        "roll.l1",
        "roll.l2",
        "roll.eta",
        "roll.r1",
        "roll.r2",
        "roll.sHat",
        "roll.leso.z1",
        "roll.leso.z2",
        "roll.leso.z3",
        "roll.reference.x",
        "roll.reference.v",
    ],
];
const WEIGHT_NAMES: [&str; 3] = ["heave.weights", "pitch.weights", "roll.weights"];
const COMMAND_NAMES: [&str; 3] = ["heave.u", "pitch.u", "roll.u"];
const FORCE_NAMES: [&str; 4] = [
    "actuator[1].force",
    "actuator[2].force",
    "actuator[3].force",
    "actuator[4].force",
];

/// Everything held constant over one communication step.
#[derive(Debug, Clone, Copy, Default)]
struct Held {
    x: [f64; 3],
    v: [f64; 3],
    /// `F(x, v)` as used by the laws (zero unless `cancelNominal`).
    big_f: [f64; 3],
    /// Unsaturated command.
    u: [f64; 3],
    /// Generalized command the actuators deliver: `U_sat`, or `M Fu` after
    /// the rating clip when the clip is active.
    u_applied: [f64; 3],
    /// Wheel-plane heave, pitch, roll (input of the terrain reference).
    wheel: [f64; 3],
    external: [[f64; 3]; 3],
}

/// Immutable after construction; everything here derives from the
/// parameters.
#[derive(Debug, Clone)]
struct Core {
    params: ControllerParams,
    m: [[f64; 4]; 3],
    pinv: [[f64; 3]; 4],
    beta: [f64; 3],
    /// Channel stiffness and damping sums of `f_q`, e.g. `sum lx_i^2 ka_i`.
    stiffness: [f64; 3],
    damping: [f64; 3],
    /// RBF centre coordinates along one normalised axis; the 2-D grid is
    /// their Cartesian product, node `j = ix * n + iv`.
    centres: Vec<f64>,
    nodes: usize,
    /// Pole frequency of the terrain reference filter, rad/s.
    ref_w: f64,
    adaptive: bool,
}

/// Work buffers, sized at `new`, so that a step allocates nothing.
#[derive(Debug, Clone, Default)]
struct Scratch {
    next: Vec<f64>,
    acc: Vec<f64>,
    tmp: Vec<f64>,
    k: Vec<f64>,
    basis: Vec<f64>,
    axis: Vec<f64>,
}

impl Scratch {
    fn sized(states: usize, nodes: usize, per_axis: usize) -> Self {
        Self {
            next: vec![0.0; states],
            acc: vec![0.0; states],
            tmp: vec![0.0; states],
            k: vec![0.0; states],
            basis: vec![0.0; 3 * nodes],
            axis: vec![0.0; per_axis],
        }
    }
}

/// The sampled-data controller: CFABC, CBC, passive, and CFABC with LESO
/// compensation, with a LESO running beside every mode.
///
/// Serializes as its parameters plus its dynamic state; deserializing
/// rebuilds everything derived from the parameters and refuses a state
/// that does not fit them, so a corrupted FMU state cannot cause a panic
/// later.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(into = "SavedController", try_from = "SavedController")]
pub struct Controller {
    core: Core,
    state: Vec<f64>,
    initialized: bool,
    outputs: ControlOutputs,
    scratch: Scratch,
    last_substeps: u64,
}

#[derive(Serialize, Deserialize)]
struct SavedController {
    params: ControllerParams,
    state: Vec<f64>,
    initialized: bool,
    outputs: ControlOutputs,
}

impl From<Controller> for SavedController {
    fn from(c: Controller) -> Self {
        Self {
            params: c.core.params,
            state: c.state,
            initialized: c.initialized,
            outputs: c.outputs,
        }
    }
}

impl TryFrom<SavedController> for Controller {
    type Error = ControlError;
    fn try_from(saved: SavedController) -> Result<Self, Self::Error> {
        let mut c = Controller::new(saved.params)?;
        if saved.state.len() != c.state.len() {
            return Err(ControlError::CorruptState {
                reason: "the state vector does not match rbf.nodesPerAxis",
            });
        }
        if saved.state.iter().any(|v| !v.is_finite()) {
            return Err(ControlError::CorruptState {
                reason: "the state vector holds a non-finite value",
            });
        }
        c.state = saved.state;
        c.initialized = saved.initialized;
        c.outputs = saved.outputs;
        Ok(c)
    }
}

impl Core {
    fn new(params: ControllerParams) -> Result<Self, ControlError> {
        params.validate()?;
        let n = &params.nominal;
        let pinv = alloc::pinv(&n.lx, &n.ly).ok_or_else(|| ControlError::InvalidParameter {
            name: "nominal.lx".into(),
            value: n.lx[0],
            reason: "M M' is not positive definite",
        })?;
        let m = alloc::m_matrix(&n.lx, &n.ly);
        let mut stiffness = [0.0; 3];
        let mut damping = [0.0; 3];
        for i in 0..4 {
            let lever2 = [1.0, n.lx[i] * n.lx[i], n.ly[i] * n.ly[i]];
            for c in 0..3 {
                stiffness[c] += lever2[c] * n.ka[i];
                damping[c] += lever2[c] * n.ca[i];
            }
        }
        let per_axis = params.rbf.nodes_per_axis as usize;
        let centres = if per_axis == 1 {
            vec![0.0]
        } else {
            let span = params.rbf.span;
            let d = 2.0 * span / (per_axis - 1) as f64;
            (0..per_axis).map(|i| -span + d * i as f64).collect()
        };
        Ok(Self {
            beta: [1.0 / n.mass, 1.0 / n.iy, 1.0 / n.ix],
            stiffness,
            damping,
            m,
            pinv,
            centres,
            nodes: per_axis * per_axis,
            ref_w: params.reference_pole(),
            adaptive: matches!(params.mode, Mode::Cfabc | Mode::CfabcLeso),
            params,
        })
    }

    fn state_len(&self) -> usize {
        SCALARS + 3 * self.nodes
    }

    fn nominal_f(&self, c: usize, x: f64, v: f64) -> f64 {
        -self.beta[c] * (self.stiffness[c] * x + self.damping[c] * v)
    }

    fn big_f(&self, c: usize, x: f64, v: f64) -> f64 {
        if self.params.cancel_nominal {
            self.nominal_f(c, x, v)
        } else {
            0.0
        }
    }

    /// `x_d, x_d'` seen by channel `c` in state `y`.
    #[inline]
    fn reference(&self, c: usize, y: &[f64], held: &Held) -> (f64, f64) {
        match self.params.reference_mode {
            ReferenceMode::Zero => (0.0, 0.0),
            ReferenceMode::Terrain => (y[c * PER_CHANNEL + XR], y[c * PER_CHANNEL + VR]),
            ReferenceMode::External => (held.external[c][0], held.external[c][1]),
        }
    }

    fn reference_acc(&self, c: usize, y: &[f64], held: &Held) -> f64 {
        match self.params.reference_mode {
            ReferenceMode::Zero => 0.0,
            ReferenceMode::Terrain => {
                let b = c * PER_CHANNEL;
                let w = self.ref_w;
                w * w * (held.wheel[c] - y[b + XR]) - 2.0 * w * y[b + VR]
            }
            ReferenceMode::External => held.external[c][2],
        }
    }

    /// Wheel-plane heave, pitch and roll: the least-squares plane through
    /// the four wheel positions, `pinv(M)' zu`. Since `z_b = M' q`, this is
    /// `q - pinv(M)' dy`. For the rectangular layout of parameters.md (one
    /// lx per axle, one half track) it equals the mean-based formulas of
    /// equations.md section 8, and it stays meaningful for any layout.
    fn wheel_plane(&self, q: [f64; 3], deflection: &[f64; 4]) -> [f64; 3] {
        let mut out = q;
        for (c, o) in out.iter_mut().enumerate() {
            for (i, dy) in deflection.iter().enumerate() {
                *o -= self.pinv[i][c] * dy;
            }
        }
        out
    }

    /// Gaussian basis of channel `c` at the held measurement, using the
    /// separability of the 2-D Gaussian: 2n exponentials instead of n^2.
    fn basis(&self, c: usize, x: f64, v: f64, axis: &mut [f64], out: &mut [f64]) {
        let g = &self.params.channels[c];
        let inv_b2 = 1.0 / (self.params.rbf.width * self.params.rbf.width);
        let xn = x / g.rbf_scale_x;
        let vn = v / g.rbf_scale_v;
        for (a, &cv) in axis.iter_mut().zip(&self.centres) {
            let d = vn - cv;
            *a = portable::exp(-d * d * inv_b2);
        }
        let n = self.centres.len();
        for (ix, &cx) in self.centres.iter().enumerate() {
            let d = xn - cx;
            let ex = portable::exp(-d * d * inv_b2);
            for (o, a) in out[ix * n..(ix + 1) * n].iter_mut().zip(axis.iter()) {
                *o = ex * a;
            }
        }
    }

    /// Starts observers and filters at the first measurement instead of at
    /// zero, so that a plant that does not start at the equilibrium does not
    /// kick the LESO (gain w_o^3 on the initial error) or the filters.
    fn initialize(&self, held: &Held, y: &mut [f64]) {
        for c in 0..3 {
            let b = c * PER_CHANNEL;
            y[b + Z1] = held.x[c];
            y[b + Z2] = held.v[c];
            y[b + Z3] = 0.0;
            if self.params.reference_mode == ReferenceMode::Terrain {
                y[b + XR] = held.wheel[c];
                y[b + VR] = 0.0;
            }
            if self.adaptive {
                let g = &self.params.channels[c];
                let (xd, xd_dot) = self.reference(c, y, held);
                let e = held.x[c] - xd - y[b + L1];
                let ec = e - y[b + ETA];
                let alpha = -g.k1 * e - g.k2 * sig(ec) - g.a1 * y[b + L1] + xd_dot;
                y[b + R1] = alpha;
                y[b + R2] = 0.0;
                y[b + SHAT] = held.v[c] - alpha - y[b + L2];
            }
        }
    }

    /// Generalized commands at the communication point, their allocation
    /// and clip; fills `held.u` and `held.u_applied`.
    fn command(&self, held: &mut Held, y: &[f64], basis: &[f64]) -> ControlOutputs {
        let mut out = ControlOutputs::default();
        let mut u_sat = [0.0; 3];
        for c in 0..3 {
            let g = &self.params.channels[c];
            let b = c * PER_CHANNEL;
            let beta = self.beta[c];
            let (x, v, big_f) = (held.x[c], held.v[c], held.big_f[c]);
            let (xd, xd_dot) = self.reference(c, y, held);
            let w = &y[SCALARS + c * self.nodes..SCALARS + (c + 1) * self.nodes];
            let h = &basis[c * self.nodes..(c + 1) * self.nodes];
            let network: f64 = w.iter().zip(h).map(|(w, h)| w * h).sum();
            let ch = &mut out.channels[c];
            ch.network = network;
            ch.leso = y[b + Z3];
            ch.weight_norm = w.iter().map(|w| w * w).sum::<f64>().sqrt();
            ch.reference = xd;
            ch.reference_rate = xd_dot;
            let u = match self.params.mode {
                Mode::Passive => {
                    ch.e = x - xd;
                    ch.s = v - xd_dot;
                    0.0
                }
                Mode::Cbc => {
                    let xdd = self.reference_acc(c, y, held);
                    let cmd = cbc_command(g.cbc_k1, g.cbc_kb1, beta, big_f, x, v, [xd, xd_dot, xdd]);
                    ch.e = cmd.e;
                    ch.s = cmd.s;
                    cmd.u
                }
                Mode::Cfabc | Mode::CfabcLeso => {
                    let (l1, l2) = (y[b + L1], y[b + L2]);
                    let e = x - xd - l1;
                    let ec = e - y[b + ETA];
                    let s = v - y[b + R1] - l2;
                    let r1_dot = g.wn * y[b + R2];
                    let estimate = if self.params.mode == Mode::Cfabc {
                        network
                    } else {
                        y[b + Z3]
                    };
                    ch.e = e;
                    ch.s = s;
                    (-big_f - g.kb1 * s - g.kb2 * sig(s) - estimate + r1_dot - g.a2 * l2 - ec) / beta
                }
            };
            let (us, saturated) = saturate(u, g.u_max);
            ch.u = u;
            ch.u_sat = us;
            ch.saturated = saturated;
            held.u[c] = u;
            u_sat[c] = us;
        }

        let rating = self.params.rating_enabled().then_some(self.params.actuator_rating);
        let mut clipped = false;
        for i in 0..4 {
            let f: f64 = (0..3).map(|c| self.pinv[i][c] * u_sat[c]).sum();
            out.force_unclipped[i] = f;
            out.force[i] = f;
            if let Some(r) = rating {
                if f.abs() > r {
                    out.force[i] = r.copysign(f);
                    out.actuator_saturated[i] = true;
                    clipped = true;
                }
            }
        }
        // Without a clip M pinv(M) U_sat is U_sat up to rounding; using
        // U_sat itself keeps the laws exactly as printed in that case.
        held.u_applied = if clipped {
            let mut ua = [0.0; 3];
            for (c, row) in self.m.iter().enumerate() {
                ua[c] = row.iter().zip(&out.force).map(|(m, f)| m * f).sum();
            }
            ua
        } else {
            u_sat
        };
        out
    }

    /// Right-hand side of all internal dynamics with the held inputs.
    fn deriv(&self, held: &Held, basis: &[f64], y: &[f64], dy: &mut [f64]) {
        let (ys, yw) = y.split_at(SCALARS);
        let (ds, dw) = dy.split_at_mut(SCALARS);
        let wo = self.params.leso_bandwidth;
        for c in 0..3 {
            let g = &self.params.channels[c];
            let b = c * PER_CHANNEL;
            let beta = self.beta[c];
            let (x, v, big_f) = (held.x[c], held.v[c], held.big_f[c]);
            let range = c * self.nodes..(c + 1) * self.nodes;
            let (w, h, dwc) = (&yw[range.clone()], &basis[range.clone()], &mut dw[range]);

            if self.adaptive {
                let (xd, xd_dot) = self.reference(c, ys, held);
                let (l1, l2, eta, r1, r2, s_hat) = (
                    ys[b + L1],
                    ys[b + L2],
                    ys[b + ETA],
                    ys[b + R1],
                    ys[b + R2],
                    ys[b + SHAT],
                );
                let e = x - xd - l1;
                let ec = e - eta;
                let alpha = -g.k1 * e - g.k2 * sig(ec) - g.a1 * l1 + xd_dot;
                let s = v - r1 - l2;
                let r1_dot = g.wn * r2;
                let network: f64 = w.iter().zip(h).map(|(w, h)| w * h).sum();
                let delta = held.u_applied[c] - held.u[c];
                ds[b + L1] = -g.a1 * l1 + l2;
                ds[b + L2] = -g.a2 * l2 + beta * delta;
                ds[b + ETA] = -g.k1 * eta + (r1 - alpha);
                ds[b + R1] = r1_dot;
                ds[b + R2] = -2.0 * g.zeta * g.wn * r2 - g.wn * (r1 - alpha);
                let ep = s - s_hat;
                ds[b + SHAT] = g.psi1 * ep + g.psi2 * sig(ep) + big_f + beta * held.u[c] - r1_dot + g.a2 * l2 + network;
                let drive = s + g.xi * ep;
                for ((d, &wj), &hj) in dwc.iter_mut().zip(w).zip(h) {
                    *d = g.zw * (drive * hj - g.gamma * wj - g.chi * sig(wj));
                }
            } else {
                ds[b + L1..=b + SHAT].fill(0.0);
                dwc.fill(0.0);
            }

            let ex = x - ys[b + Z1];
            ds[b + Z1] = ys[b + Z2] + 3.0 * wo * ex;
            ds[b + Z2] = ys[b + Z3] + big_f + beta * held.u_applied[c] + 3.0 * wo * wo * ex;
            ds[b + Z3] = wo * wo * wo * ex;

            if self.params.reference_mode == ReferenceMode::Terrain {
                let wr = self.ref_w;
                ds[b + XR] = ys[b + VR];
                ds[b + VR] = wr * wr * (held.wheel[c] - ys[b + XR]) - 2.0 * wr * ys[b + VR];
            } else {
                ds[b + XR] = 0.0;
                ds[b + VR] = 0.0;
            }
        }
    }
}

/// One classical RK4 step of length `dt` in place on `y`.
fn rk4(core: &Core, held: &Held, basis: &[f64], y: &mut [f64], s: &mut RkBuffers<'_>, dt: f64) {
    let RkBuffers { acc, tmp, k } = s;
    core.deriv(held, basis, y, k);
    for i in 0..y.len() {
        acc[i] = y[i] + dt / 6.0 * k[i];
        tmp[i] = y[i] + 0.5 * dt * k[i];
    }
    core.deriv(held, basis, tmp, k);
    for i in 0..y.len() {
        acc[i] += dt / 3.0 * k[i];
        tmp[i] = y[i] + 0.5 * dt * k[i];
    }
    core.deriv(held, basis, tmp, k);
    for i in 0..y.len() {
        acc[i] += dt / 3.0 * k[i];
        tmp[i] = y[i] + dt * k[i];
    }
    core.deriv(held, basis, tmp, k);
    for i in 0..y.len() {
        y[i] = acc[i] + dt / 6.0 * k[i];
    }
}

struct RkBuffers<'a> {
    acc: &'a mut [f64],
    tmp: &'a mut [f64],
    k: &'a mut [f64],
}

/// A step needing more internal steps than this is refused rather than
/// left to run for hours.
const MAX_SUBSTEPS: f64 = 1e7;

/// How a communication step of length `h` from `t` is cut: `full` internal
/// steps of `step`, then one last of `last = h - full * step`, so that the
/// substeps add up to `h` exactly whatever `h` is (0.37 ms: one of 0.37 ms;
/// 2.37 ms: two full and one of 0.37 ms).
///
/// `h` is the span between two rounded clocks (the runtime integrates from
/// its own time to the master's `t + h`), so a master stepping by exactly
/// `step` hands over `step` give or take a few ulp of `t`: from t = 8 s those
/// exceed the relative 1e-12 that used to be allowed, and every step that came
/// out long took a second RK4 substep of about 1e-15 s. A remainder within
/// that rounding of a whole number of steps is therefore not a substep of its
/// own but stretches (or shortens) the last one by at most a few ulp of `t`.
/// `ratio = h / step` must be below [`MAX_SUBSTEPS`].
fn substeps(t: f64, h: f64, step: f64) -> (u64, f64) {
    let ratio = h / step;
    // Each rounded clock is off by half an ulp of its value, at most
    // EPSILON / 2 of it; four of those cover both ends of the span and the
    // master's own rounding of t. The relative term covers the rounding of
    // h / step and of full * step. The cap keeps a coarse clock (t near 1e12
    // with a 1 us step) from merging whole steps.
    let slack = (4.0 * f64::EPSILON * (t.abs() + h) / step + 1e-12 * ratio).min(0.5);
    let target = ratio - slack;
    // ceil(target) without a libm call; exact, as target < 1e7.
    let mut count = target as u64;
    if (count as f64) < target {
        count += 1;
    }
    let full = count.max(1) - 1;
    (full, h - full as f64 * step)
}

impl Controller {
    pub fn new(params: ControllerParams) -> Result<Self, ControlError> {
        let core = Core::new(params)?;
        let len = core.state_len();
        let scratch = Scratch::sized(len, core.nodes, core.centres.len());
        Ok(Self {
            state: vec![0.0; len],
            initialized: false,
            outputs: ControlOutputs::default(),
            scratch,
            core,
            last_substeps: 0,
        })
    }

    pub fn params(&self) -> &ControllerParams {
        &self.core.params
    }

    /// Back to the state right after [`Controller::new`].
    pub fn reset(&mut self) {
        self.state.fill(0.0);
        self.initialized = false;
        self.outputs = ControlOutputs::default();
        self.last_substeps = 0;
    }

    /// Reads measurements taken at time `t`, computes the command (available
    /// in [`Controller::outputs`]), holds it over `[t, t + h]` and integrates
    /// all internal states (filters, anti-windup, eta, predictor, weights,
    /// LESO, reference filter) to `t + h` with measurements held. On error
    /// nothing changes.
    pub fn step(&mut self, t: f64, h: f64, meas: &Measurements) -> Result<(), ControlError> {
        if !t.is_finite() {
            return Err(ControlError::InvalidStep {
                step: h,
                time: t,
                reason: "the communication point is not finite",
            });
        }
        if !(h.is_finite() && h > 0.0) {
            return Err(ControlError::InvalidStep {
                step: h,
                time: t,
                reason: "the step size must be positive and finite",
            });
        }
        let ratio = h / self.core.params.step;
        if ratio > MAX_SUBSTEPS {
            return Err(ControlError::InvalidStep {
                step: h,
                time: t,
                reason: "the step needs more than 1e7 internal steps of controller.step",
            });
        }
        self.check_inputs(t, meas)?;

        let core = &self.core;
        let Scratch {
            next,
            acc,
            tmp,
            k,
            basis,
            axis,
        } = &mut self.scratch;
        next.copy_from_slice(&self.state);

        let q = [meas.z, meas.pitch, meas.roll];
        let mut held = Held {
            x: q,
            v: [meas.vz, meas.pitch_rate, meas.roll_rate],
            wheel: core.wheel_plane(q, &meas.deflection),
            external: meas.reference,
            ..Held::default()
        };
        for c in 0..3 {
            held.big_f[c] = core.big_f(c, held.x[c], held.v[c]);
            let nodes = core.nodes;
            core.basis(c, held.x[c], held.v[c], axis, &mut basis[c * nodes..(c + 1) * nodes]);
        }
        if !self.initialized {
            core.initialize(&held, next);
        }
        let outputs = core.command(&mut held, next, basis);
        for (name, ch) in COMMAND_NAMES.iter().zip(&outputs.channels) {
            if !ch.u.is_finite() {
                return Err(non_finite(name, ch.u, t));
            }
        }
        for (i, f) in outputs.force.iter().enumerate() {
            if !f.is_finite() {
                return Err(non_finite(FORCE_NAMES[i], *f, t));
            }
        }

        let step = core.params.step;
        let (full, last) = substeps(t, h, step);
        let mut bufs = RkBuffers { acc, tmp, k };
        for _ in 0..full {
            rk4(core, &held, basis, next, &mut bufs, step);
        }
        rk4(core, &held, basis, next, &mut bufs, last);

        // One branch-free test (an early-exit search over the 108 states cost 3 % of the
        // step); only a failure searches for the first.
        if !all_finite(next) {
            return Err(first_non_finite_state(next, core.nodes, t));
        }

        std::mem::swap(&mut self.state, &mut self.scratch.next);
        self.outputs = outputs;
        self.initialized = true;
        self.last_substeps = full + 1;
        Ok(())
    }

    /// RK4 substeps the last successful [`Controller::step`] took; 0 before the first
    /// step, after [`Controller::reset`] and in a deserialized controller (the count is
    /// diagnostic, not state, so it is not saved).
    pub fn last_substeps(&self) -> u64 {
        self.last_substeps
    }

    /// Refuses a non-finite measurement (and, with the external reference, a non-finite
    /// reference), naming the first. The common case, all finite, is one branch-free test.
    #[inline]
    fn check_inputs(&self, t: f64, meas: &Measurements) -> Result<(), ControlError> {
        let body = [meas.z, meas.vz, meas.pitch, meas.pitch_rate, meas.roll, meas.roll_rate];
        let mut finite = body
            .iter()
            .chain(&meas.deflection)
            .fold(true, |ok, v| ok & v.is_finite());
        if self.core.params.reference_mode == ReferenceMode::External {
            finite &= meas.reference.iter().flatten().fold(true, |ok, v| ok & v.is_finite());
        }
        if finite {
            return Ok(());
        }
        self.name_non_finite_input(t, meas)
    }

    #[cold]
    #[inline(never)]
    fn name_non_finite_input(&self, t: f64, meas: &Measurements) -> Result<(), ControlError> {
        let body = [meas.z, meas.vz, meas.pitch, meas.pitch_rate, meas.roll, meas.roll_rate];
        let bad = |name: &'static str, value: f64| ControlError::NonFiniteInput { name, value, time: t };
        for (name, &value) in BODY_INPUT_NAMES.iter().zip(&body) {
            if !value.is_finite() {
                return Err(bad(name, value));
            }
        }
        for (name, &value) in DEFLECTION_NAMES.iter().zip(&meas.deflection) {
            if !value.is_finite() {
                return Err(bad(name, value));
            }
        }
        // Unconnected reference inputs must not fail the other modes.
        if self.core.params.reference_mode == ReferenceMode::External {
            for (names, values) in REFERENCE_NAMES.iter().zip(&meas.reference) {
                for (name, &value) in names.iter().zip(values) {
                    if !value.is_finite() {
                        return Err(bad(name, value));
                    }
                }
            }
        }
        Ok(())
    }

    /// Outputs of the last successful step; zero forces before the first.
    pub fn outputs(&self) -> &ControlOutputs {
        &self.outputs
    }

    /// Whether a step has been taken since `new` or `reset`.
    pub fn is_initialized(&self) -> bool {
        self.initialized
    }

    /// `pinv(M) = M'(M M')^-1`, rows FR, FL, RR, RL.
    pub fn pinv_m(&self) -> [[f64; 3]; 4] {
        self.core.pinv
    }

    /// `M`, rows heave, pitch, roll.
    pub fn m_matrix(&self) -> [[f64; 4]; 3] {
        self.core.m
    }

    /// Nominal linear part `f_q(x, v)` of channel 0 heave, 1 pitch, 2 roll
    /// (equations.md section 5), whatever `cancelNominal` says. NaN for a
    /// channel index above 2.
    pub fn nominal_f(&self, channel: usize, x: f64, v: f64) -> f64 {
        if channel < 3 {
            self.core.nominal_f(channel, x, v)
        } else {
            f64::NAN
        }
    }

    /// `F(x, v)` as used by the laws: `f_q` with `cancelNominal`, else 0.
    /// NaN for a channel index above 2.
    pub fn control_f(&self, channel: usize, x: f64, v: f64) -> f64 {
        if channel < 3 {
            self.core.big_f(channel, x, v)
        } else {
            f64::NAN
        }
    }

    /// Nominal control gain `beta_q` (1/m, 1/Iy, 1/Ix). NaN above 2.
    pub fn beta(&self, channel: usize) -> f64 {
        self.core.beta.get(channel).copied().unwrap_or(f64::NAN)
    }

    /// The value the network and the LESO estimate (equations.md section 5):
    /// `x'' - F(x, v) - beta U_applied`. NaN for a channel index above 2.
    pub fn true_lumped_disturbance(&self, channel: usize, x: f64, v: f64, acceleration: f64, u_applied: f64) -> f64 {
        acceleration - self.control_f(channel, x, v) - self.beta(channel) * u_applied
    }

    /// `M Fu` of the forces currently output: the generalized commands the
    /// actuators actually deliver.
    pub fn applied_generalized(&self) -> [f64; 3] {
        let mut u = [0.0; 3];
        for (c, row) in self.core.m.iter().enumerate() {
            u[c] = row.iter().zip(&self.outputs.force).map(|(m, f)| m * f).sum();
        }
        u
    }

    /// Scalar internal states of a channel (0 heave, 1 pitch, 2 roll);
    /// `None` above 2.
    pub fn channel_states(&self, channel: usize) -> Option<ChannelStates> {
        if channel > 2 {
            return None;
        }
        let y = &self.state[channel * PER_CHANNEL..(channel + 1) * PER_CHANNEL];
        Some(ChannelStates {
            l1: y[L1],
            l2: y[L2],
            eta: y[ETA],
            r1: y[R1],
            r2: y[R2],
            s_hat: y[SHAT],
            z1: y[Z1],
            z2: y[Z2],
            z3: y[Z3],
            reference_x: y[XR],
            reference_v: y[VR],
        })
    }

    /// RBF weights of a channel; `None` above 2.
    pub fn weights(&self, channel: usize) -> Option<&[f64]> {
        (channel < 3)
            .then(|| &self.state[SCALARS + channel * self.core.nodes..SCALARS + (channel + 1) * self.core.nodes])
    }

    /// Centre coordinates along one normalised axis; node `j = ix * n + iv`
    /// sits at `(c[ix], c[iv])`.
    pub fn rbf_axis_centres(&self) -> &[f64] {
        &self.core.centres
    }

    /// RBF basis of a channel at a measurement, written into `out`
    /// (length `nodes_per_axis^2`); `false` if the channel or length is
    /// wrong. Allocates nothing.
    pub fn rbf_basis(&self, channel: usize, x: f64, v: f64, out: &mut [f64]) -> bool {
        if channel > 2 || out.len() != self.core.nodes {
            return false;
        }
        // Direct 2-D evaluation, independent of the separable one the step
        // uses, so that tests can cross-check the two.
        let g = &self.core.params.channels[channel];
        let inv_b2 = 1.0 / (self.core.params.rbf.width * self.core.params.rbf.width);
        let (xn, vn) = (x / g.rbf_scale_x, v / g.rbf_scale_v);
        let n = self.core.centres.len();
        for (j, o) in out.iter_mut().enumerate() {
            let dx = xn - self.core.centres[j / n];
            let dv = vn - self.core.centres[j % n];
            *o = portable::exp(-(dx * dx + dv * dv) * inv_b2);
        }
        true
    }

    /// Wheel-plane heave, pitch and roll seen by the terrain reference.
    pub fn wheel_plane(&self, meas: &Measurements) -> [f64; 3] {
        self.core.wheel_plane([meas.z, meas.pitch, meas.roll], &meas.deflection)
    }
}

/// Whether every value is finite, in one pass with no branch: `x * 0.0` is 0 for a finite
/// `x` and NaN for an infinite or NaN one, and a sum is NaN when a term is. Four partial
/// sums let the compiler put them in SIMD lanes.
fn all_finite(values: &[f64]) -> bool {
    let mut acc = [0.0; 4];
    let chunks = values.chunks_exact(4);
    for (a, x) in acc.iter_mut().zip(chunks.remainder()) {
        *a += x * 0.0;
    }
    for chunk in chunks {
        for (a, x) in acc.iter_mut().zip(chunk) {
            *a += x * 0.0;
        }
    }
    !(acc[0] + acc[1] + acc[2] + acc[3]).is_nan()
}

/// The error for the first non-finite value of `state` (which has one).
#[cold]
#[inline(never)]
fn first_non_finite_state(state: &[f64], nodes: usize, time: f64) -> ControlError {
    let j = state.iter().position(|v| !v.is_finite()).unwrap_or(0);
    let name = if j < SCALARS {
        STATE_NAMES[j / PER_CHANNEL][j % PER_CHANNEL]
    } else {
        WEIGHT_NAMES[((j - SCALARS) / nodes).min(2)]
    };
    non_finite(name, state[j], time)
}

fn non_finite(name: &str, value: f64, time: f64) -> ControlError {
    ControlError::NonFiniteState {
        name: name.to_string(),
        value,
        time,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn all_finite_finds_any_non_finite_value_at_any_position() {
        for len in [0, 1, 3, 4, 5, 108] {
            let mut v = vec![0.0; len];
            v.iter_mut()
                .enumerate()
                .for_each(|(i, x)| *x = (i as f64 - 50.0) * 1e300);
            assert!(all_finite(&v), "{len}");
            for j in 0..len {
                for bad in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
                    let mut w = v.clone();
                    w[j] = bad;
                    assert!(!all_finite(&w), "{len} {j} {bad}");
                }
            }
        }
        assert!(all_finite(&[f64::MAX, -f64::MAX, 5e-324, -0.0]));
    }

    #[test]
    fn the_first_non_finite_state_is_named() {
        let nodes = 25;
        let mut y = vec![0.0; SCALARS + 3 * nodes];
        y[40] = f64::INFINITY;
        y[SCALARS + 2 * nodes + 3] = f64::NAN;
        let e = first_non_finite_state(&y, nodes, 1.5);
        assert!(
            matches!(e, ControlError::NonFiniteState { ref name, time, .. } if name == "heave.weights" && time == 1.5)
        );
        y[PER_CHANNEL + 2] = f64::NAN;
        let e = first_non_finite_state(&y, nodes, 1.5);
        assert!(
            matches!(e, ControlError::NonFiniteState { ref name, .. } if name == STATE_NAMES[1][2]),
            "{e:?}"
        );
        y[PER_CHANNEL + 2] = 0.0;
        y[40] = 0.0;
        let e = first_non_finite_state(&y, nodes, 1.5);
        assert!(matches!(e, ControlError::NonFiniteState { ref name, .. } if name == "roll.weights"));
    }
}
