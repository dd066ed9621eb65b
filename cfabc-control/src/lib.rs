//! Control laws of the CFABC heavy-vehicle active suspension
//! (`/work/shared/spec/equations.md` sections 5-8), free of any FMI.
//!
//! Per channel (heave, pitch, roll): CFABC (command filter, anti-windup
//! auxiliary system, filter-error compensation, finite-time terms, RBF
//! network with composite learning and state predictor, saturation), the
//! conventional backstepping baseline CBC, passive (zero force), and CFABC
//! with the LESO estimate in place of the network. A third-order LESO runs
//! in every mode. Generalized commands are allocated to four actuators with
//! `pinv(M)` of the nominal geometry and optionally clipped to a rating.
//!
//! The controller is sampled-data: [`Controller::step`] reads measurements
//! at `t`, computes and holds the forces over `[t, t + h]` and integrates
//! its internal states to `t + h` with classical RK4 at a fixed internal
//! step `controller.step` (the last substep shortened to land on `t + h`,
//! or stretched by the few ulp of `t` that the clocks' rounding put on `h`).
//!
//! Parameter names in errors are the FMI names: `nominal.mass`,
//! `nominal.Iy`, `nominal.Ix`, `nominal.lx[i]`, `nominal.ly[i]`,
//! `nominal.ka[i]`, `nominal.ca[i]`, `<channel>.<field>` with channel in
//! [`CHANNEL_NAMES`] and field in [`ChannelGains::FIELD_NAMES`],
//! `rbf.nodesPerAxis`, `rbf.span`, `rbf.width`, `leso.bandwidth`,
//! `actuator.rating`, `controller.step`, `reference.cutoff`, `mode`,
//! `reference.mode`.

mod alloc;
mod controller;
#[cfg(test)]
mod dd;
mod error;
mod laws;
mod params;
mod portable;

pub use controller::{ChannelOutputs, ChannelStates, ControlOutputs, Controller, Measurements};
pub use error::ControlError;
pub use laws::{cbc_command, cbc_virtual_control, saturate, sig, CbcCommand, VirtualControl};
pub use params::{ChannelGains, ControllerParams, Mode, NominalModel, RbfLayout, ReferenceMode, CHANNEL_NAMES};
