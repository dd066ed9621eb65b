use crate::api::Num;
use thiserror::Error;

/// Why a call was refused. Every variant names what was wrong, with the value and, where
/// it matters, the time, and is logged before the call returns.
#[derive(Debug, Error)]
pub enum FmiError {
    #[error("{function}: illegal call sequence, not allowed in state {state}")]
    IllegalCall {
        function: &'static str,
        /// The state's name in the standard of the instance's API.
        state: &'static str,
    },
    #[error("{function}: argument `{argument}` is NULL")]
    NullArgument {
        function: &'static str,
        argument: &'static str,
    },
    #[error("{function}: unknown {kind} value reference {value_reference}")]
    UnknownValueReference {
        function: &'static str,
        kind: &'static str,
        value_reference: u32,
    },
    #[error("{function}: `{name}` ({causality}, {variability}) cannot be set {when}")]
    NotSettable {
        function: &'static str,
        name: String,
        causality: &'static str,
        variability: &'static str,
        when: &'static str,
    },
    #[error("{function}: `{name}` = {} is not a finite number", Num(*.value))]
    NonFinite {
        function: &'static str,
        name: String,
        value: f64,
    },
    #[error("{function}: `{name}` = {} is outside [{}, {}]", Num(*.value), Num(*.min), Num(*.max))]
    OutOfRange {
        function: &'static str,
        name: String,
        value: f64,
        min: f64,
        max: f64,
    },
    #[error("{function}: {message}")]
    InvalidArgument { function: &'static str, message: String },
    #[error("{function} at t = {}: {source}", Num(*.time))]
    Model {
        function: &'static str,
        time: f64,
        source: Box<dyn std::error::Error + Send + Sync>,
    },
    #[error("{function}: {message}")]
    Unsupported {
        function: &'static str,
        message: &'static str,
    },
    #[error("{function}: {message}")]
    State { function: &'static str, message: String },
}
