//! Which FMI version an instance was created through, and the name each version gives to
//! a call. The runtime core is shared by both ABIs; only the names in its messages (and
//! a handful of rules such as the independent variable of FMI 3.0) depend on the version.

use std::fmt;

/// The C API an instance was instantiated through.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Api {
    Fmi2,
    Fmi3,
}

impl Api {
    /// The token the master must pass at instantiation: the GUID in FMI 2.0, the
    /// instantiation token in FMI 3.0.
    pub fn token_name(self) -> &'static str {
        match self {
            Api::Fmi2 => "GUID",
            Api::Fmi3 => "instantiationToken",
        }
    }

    pub fn version(self) -> &'static str {
        match self {
            Api::Fmi2 => "FMI 2.0",
            Api::Fmi3 => "FMI 3.0",
        }
    }
}

/// The calls of the shared core, named per version where their messages mention them.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Call {
    Instantiate,
    SetDebugLogging,
    /// FMI 3.0 has no separate call: its EnterInitializationMode carries the arguments.
    SetupExperiment,
    EnterInitializationMode,
    ExitInitializationMode,
    Terminate,
    Reset,
    GetReal,
    GetInteger,
    GetBoolean,
    GetString,
    SetReal,
    SetInteger,
    SetBoolean,
    SetString,
    GetFmuState,
    SetFmuState,
    FreeFmuState,
    SerializedFmuStateSize,
    SerializeFmuState,
    DeserializeFmuState,
    DoStep,
}

impl Call {
    pub fn name(self, api: Api) -> &'static str {
        let (fmi2, fmi3) = match self {
            Call::Instantiate => ("fmi2Instantiate", "fmi3InstantiateCoSimulation"),
            Call::SetDebugLogging => ("fmi2SetDebugLogging", "fmi3SetDebugLogging"),
            Call::SetupExperiment => ("fmi2SetupExperiment", "fmi3EnterInitializationMode"),
            Call::EnterInitializationMode => ("fmi2EnterInitializationMode", "fmi3EnterInitializationMode"),
            Call::ExitInitializationMode => ("fmi2ExitInitializationMode", "fmi3ExitInitializationMode"),
            Call::Terminate => ("fmi2Terminate", "fmi3Terminate"),
            Call::Reset => ("fmi2Reset", "fmi3Reset"),
            Call::GetReal => ("fmi2GetReal", "fmi3GetFloat64"),
            Call::GetInteger => ("fmi2GetInteger", "fmi3GetInt32"),
            Call::GetBoolean => ("fmi2GetBoolean", "fmi3GetBoolean"),
            Call::GetString => ("fmi2GetString", "fmi3GetString"),
            Call::SetReal => ("fmi2SetReal", "fmi3SetFloat64"),
            Call::SetInteger => ("fmi2SetInteger", "fmi3SetInt32"),
            Call::SetBoolean => ("fmi2SetBoolean", "fmi3SetBoolean"),
            Call::SetString => ("fmi2SetString", "fmi3SetString"),
            Call::GetFmuState => ("fmi2GetFMUstate", "fmi3GetFMUState"),
            Call::SetFmuState => ("fmi2SetFMUstate", "fmi3SetFMUState"),
            Call::FreeFmuState => ("fmi2FreeFMUstate", "fmi3FreeFMUState"),
            Call::SerializedFmuStateSize => ("fmi2SerializedFMUstateSize", "fmi3SerializedFMUStateSize"),
            Call::SerializeFmuState => ("fmi2SerializeFMUstate", "fmi3SerializeFMUState"),
            Call::DeserializeFmuState => ("fmi2DeSerializeFMUstate", "fmi3DeserializeFMUState"),
            Call::DoStep => ("fmi2DoStep", "fmi3DoStep"),
        };
        match api {
            Api::Fmi2 => fmi2,
            Api::Fmi3 => fmi3,
        }
    }
}

/// A number as a person reads it in a log line: the shortest decimal that round-trips,
/// in scientific notation when plain decimals would be long (Rust's `{}` prints 1e-300 with
/// 300 digits).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Num(pub f64);

impl fmt::Display for Num {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let x = self.0;
        let magnitude = x.abs();
        if x == 0.0 || !x.is_finite() || (1e-4..1e15).contains(&magnitude) {
            write!(f, "{x}")
        } else {
            write!(f, "{x:e}")
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn numbers_print_compactly_and_round_trip() {
        for (x, text) in [
            (0.0, "0"),
            (1e-300, "1e-300"),
            (0.37, "0.37"),
            (20.0, "20"),
            (1.0e-3, "0.001"),
            (2.5e-5, "2.5e-5"),
            (-3.0e20, "-3e20"),
            (f64::NAN, "NaN"),
            (f64::INFINITY, "inf"),
        ] {
            assert_eq!(Num(x).to_string(), text);
            if x.is_finite() {
                assert_eq!(text.parse::<f64>().ok(), Some(x));
            }
        }
    }

    #[test]
    fn every_call_has_a_name_of_its_version() {
        for call in [
            Call::DoStep,
            Call::GetReal,
            Call::DeserializeFmuState,
            Call::Instantiate,
        ] {
            assert!(call.name(Api::Fmi2).starts_with("fmi2"));
            assert!(call.name(Api::Fmi3).starts_with("fmi3"));
        }
    }
}
