use thiserror::Error;

/// Everything that can go wrong in the plant. Names are the FMI variable
/// names (see [`crate::names`]) so a master's log points at the variable the
/// user set.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum PlantError {
    #[error("invalid parameter {name} = {value}: {reason}")]
    InvalidParameter {
        name: String,
        value: f64,
        reason: &'static str,
    },
    #[error("non-finite input {name} = {value} at t = {time} s")]
    NonFiniteInput { name: String, value: f64, time: f64 },
    #[error("state {state} diverged ({value}) at t = {time} s")]
    Diverged { state: String, value: f64, time: f64 },
    #[error("invalid communication step h = {h} s at t = {time} s: {reason}")]
    InvalidStep { h: f64, time: f64, reason: String },
    /// Model Exchange: a time so far beyond the road computed so far that one evaluation
    /// would draw more than [`crate::MAX_SUBSTEPS`] road samples (a hang to the master).
    #[error("t = {time} s is {samples:.3e} road samples beyond the road computed so far (at most 1e7 per evaluation): advance the time in smaller steps")]
    TooFarAhead { time: f64, samples: f64 },
    /// A restored (deserialized) plant whose stored values contradict each other.
    #[error("corrupt plant state: {field} = {value} {reason}")]
    CorruptState {
        field: String,
        value: f64,
        reason: &'static str,
    },
}

impl PlantError {
    pub(crate) fn param(name: impl Into<String>, value: f64, reason: &'static str) -> Self {
        PlantError::InvalidParameter {
            name: name.into(),
            value,
            reason,
        }
    }
}
