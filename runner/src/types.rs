//! The variable types, causalities and variabilities of both FMI standards as the runner
//! sees them, shared by the FMU importer ([`crate::fmu`]) and the FMI 3.0 model
//! description reader ([`crate::md3`]).

/// How the runner exchanges a variable. FMI 2.0 Real, Integer, Boolean, String and
/// Enumeration are themselves; FMI 3.0 Float64, Int32, Boolean and String scalars map
/// onto Real, Integer, Boolean and String. Every other FMI 3.0 type (Float32, the other
/// integer widths, Enumeration, Binary, Clock) and every array is `Other`: listed, never
/// exchanged.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum VarType {
    Real,
    Integer,
    Boolean,
    String,
    Enumeration,
    Other,
}

impl VarType {
    pub fn as_str(self) -> &'static str {
        match self {
            VarType::Real => "Real",
            VarType::Integer => "Integer",
            VarType::Boolean => "Boolean",
            VarType::String => "String",
            VarType::Enumeration => "Enumeration",
            VarType::Other => "other",
        }
    }

    /// The FMI get/set function family that carries the type (FMI 2.0 Enumerations
    /// travel as Integers); None for String and Other, which the runner does not
    /// exchange per step.
    pub fn kind(self) -> Option<Kind> {
        match self {
            VarType::Real => Some(Kind::Real),
            VarType::Integer | VarType::Enumeration => Some(Kind::Integer),
            VarType::Boolean => Some(Kind::Boolean),
            VarType::String | VarType::Other => None,
        }
    }
}

/// The three value families exchanged per step.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Kind {
    Real,
    Integer,
    Boolean,
}

/// Causality of a variable, for both standards.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Causality {
    Parameter,
    CalculatedParameter,
    StructuralParameter,
    Input,
    Output,
    Local,
    Independent,
}

impl std::fmt::Display for Causality {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            Causality::Parameter => "parameter",
            Causality::CalculatedParameter => "calculatedParameter",
            Causality::StructuralParameter => "structuralParameter",
            Causality::Input => "input",
            Causality::Output => "output",
            Causality::Local => "local",
            Causality::Independent => "independent",
        })
    }
}

/// Variability of a variable, for both standards.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Variability {
    Constant,
    Fixed,
    Tunable,
    Discrete,
    Continuous,
}

impl std::fmt::Display for Variability {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            Variability::Constant => "constant",
            Variability::Fixed => "fixed",
            Variability::Tunable => "tunable",
            Variability::Discrete => "discrete",
            Variability::Continuous => "continuous",
        })
    }
}
