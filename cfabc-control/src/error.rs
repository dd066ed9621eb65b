use thiserror::Error;

/// Everything that can go wrong in this crate. Names are the FMI variable
/// names so that the FMU glue can forward the message to the master's log
/// verbatim.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum ControlError {
    /// A parameter outside its admissible range.
    #[error("parameter {name} = {value}: {reason}")]
    InvalidParameter {
        name: String,
        value: f64,
        reason: &'static str,
    },
    /// An Integer parameter that selects among named choices.
    #[error("parameter {name} = {value} is not one of {allowed}")]
    InvalidChoice {
        name: &'static str,
        value: i32,
        allowed: &'static str,
    },
    /// A measurement or reference input that is NaN or infinite.
    #[error("input {name} = {value} at t = {time} s is not finite")]
    NonFiniteInput { name: &'static str, value: f64, time: f64 },
    /// A communication step that is not a positive finite number, or a
    /// non-finite communication point.
    #[error("invalid communication step h = {step} at t = {time} s: {reason}")]
    InvalidStep { step: f64, time: f64, reason: &'static str },
    /// An internal state or output that left the finite numbers; the
    /// controller refuses to hand it out.
    #[error("controller variable {name} became non-finite ({value}) in the step from t = {time} s")]
    NonFiniteState { name: String, value: f64, time: f64 },
    /// A saved controller state that does not fit its own parameters.
    #[error("saved controller state refused: {reason}")]
    CorruptState { reason: &'static str },
}
