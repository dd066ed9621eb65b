//! A typed FMI model description (Co-Simulation and Model Exchange) and its writers, for
//! FMI 2.0 and 3.0.
//!
//! The writers emit the elements in the order the XSD of each version demands and never
//! write an empty list element; fmi-schema's own writer breaks both rules, which is why
//! this crate exists. The FMI 2.0 GUID and the FMI 3.0 instantiation token are hashes of
//! the document itself, so the XML and the binary built from the same variable table
//! cannot drift apart.

mod html;
mod terminals;
mod units;
mod xml;
mod xml3;

pub use html::{to_html, to_html_for};
pub use terminals::{MatchingRule, Terminal, TerminalMember};
pub use units::{unit_definition, BaseUnit, DisplayUnit, UnitDefinition};

use sha2::{Digest, Sha256};
use std::collections::HashMap;
use thiserror::Error;

/// The value reference FMI 3.0 descriptions give the independent variable `time`; no
/// variable of a table may use it, so that one numbering serves both versions.
pub const TIME_VALUE_REFERENCE: u32 = 0;

/// The FMI version a document is written for.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum FmiVersion {
    Fmi2,
    Fmi3,
}

impl FmiVersion {
    /// As in the `fmiVersion` attribute.
    pub fn as_str(self) -> &'static str {
        match self {
            FmiVersion::Fmi2 => "2.0",
            FmiVersion::Fmi3 => "3.0",
        }
    }
}

#[derive(Debug, Error)]
pub enum DescriptionError {
    #[error("XML writer failed: {0}")]
    Xml(#[from] quick_xml::Error),
    #[error("I/O while writing XML: {0}")]
    Io(#[from] std::io::Error),
    #[error("variable `{name}`: {reason}")]
    InvalidVariable { name: String, reason: String },
    #[error("value reference {value_reference} is used by both `{first}` and `{second}`")]
    DuplicateValueReference {
        value_reference: u32,
        first: String,
        second: String,
    },
    #[error("unit `{unit}` of variable `{name}` has no definition")]
    UnknownUnit { name: String, unit: String },
    #[error("output `{output}` depends on `{dependency}`, which is not a variable")]
    UnknownDependency { output: String, dependency: String },
    #[error("terminal `{terminal}`: {reason}")]
    InvalidTerminal { terminal: String, reason: String },
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Causality {
    Parameter,
    CalculatedParameter,
    Input,
    Output,
    Local,
    Independent,
}

impl Causality {
    pub fn as_str(self) -> &'static str {
        match self {
            Causality::Parameter => "parameter",
            Causality::CalculatedParameter => "calculatedParameter",
            Causality::Input => "input",
            Causality::Output => "output",
            Causality::Local => "local",
            Causality::Independent => "independent",
        }
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Variability {
    Constant,
    Fixed,
    Tunable,
    Discrete,
    Continuous,
}

impl Variability {
    pub fn as_str(self) -> &'static str {
        match self {
            Variability::Constant => "constant",
            Variability::Fixed => "fixed",
            Variability::Tunable => "tunable",
            Variability::Discrete => "discrete",
            Variability::Continuous => "continuous",
        }
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Initial {
    Exact,
    Approx,
    Calculated,
}

impl Initial {
    pub fn as_str(self) -> &'static str {
        match self {
            Initial::Exact => "exact",
            Initial::Approx => "approx",
            Initial::Calculated => "calculated",
        }
    }
}

/// How an unknown depends on a known near the current point (the `dependenciesKind` of
/// ModelStructure), from the most special to the most general: `Constant` (a literal
/// factor), `Fixed` (a factor fixed after initialization), `Tunable` (changes only when a
/// tunable parameter does), `Discrete` (changes only at events), `Dependent` (anything).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum DependencyKind {
    Constant,
    Fixed,
    Tunable,
    Discrete,
    Dependent,
}

impl DependencyKind {
    pub fn as_str(self) -> &'static str {
        match self {
            DependencyKind::Constant => "constant",
            DependencyKind::Fixed => "fixed",
            DependencyKind::Tunable => "tunable",
            DependencyKind::Discrete => "discrete",
            DependencyKind::Dependent => "dependent",
        }
    }
}

/// The value type of a scalar variable together with its type-specific attributes.
#[derive(Debug, Clone, PartialEq)]
pub enum VariableType {
    Real {
        unit: Option<&'static str>,
        display_unit: Option<&'static str>,
        min: Option<f64>,
        max: Option<f64>,
        start: Option<f64>,
    },
    Integer {
        min: Option<i32>,
        max: Option<i32>,
        start: Option<i32>,
    },
    Boolean {
        start: Option<bool>,
    },
}

impl VariableType {
    pub fn type_name(&self) -> &'static str {
        match self {
            VariableType::Real { .. } => "Real",
            VariableType::Integer { .. } => "Integer",
            VariableType::Boolean { .. } => "Boolean",
        }
    }

    /// The element name in FMI 3.0, which names the C type: an FMI 2.0 Real is an
    /// fmi3Float64 and an Integer an fmi3Int32 (the same 32-bit int).
    pub fn fmi3_type_name(&self) -> &'static str {
        match self {
            VariableType::Real { .. } => "Float64",
            VariableType::Integer { .. } => "Int32",
            VariableType::Boolean { .. } => "Boolean",
        }
    }

    /// The element name in the given version.
    pub fn type_name_in(&self, version: FmiVersion) -> &'static str {
        match version {
            FmiVersion::Fmi2 => self.type_name(),
            FmiVersion::Fmi3 => self.fmi3_type_name(),
        }
    }

    fn has_start(&self) -> bool {
        match self {
            VariableType::Real { start, .. } => start.is_some(),
            VariableType::Integer { start, .. } => start.is_some(),
            VariableType::Boolean { start } => start.is_some(),
        }
    }
}

#[derive(Debug, Clone, PartialEq)]
pub struct ScalarVariable {
    pub name: String,
    pub value_reference: u32,
    pub description: String,
    pub causality: Causality,
    pub variability: Variability,
    /// `None` leaves the attribute out, which means the spec's default for the combination.
    pub initial: Option<Initial>,
    pub value_type: VariableType,
    /// Names of the knowns an output or a state derivative depends on at the same instant:
    /// inputs and, with Model Exchange, continuous states (empty: none).
    pub dependencies: Vec<String>,
    /// The kind of each of `dependencies`, in the same order; empty means `dependent` for
    /// all, the general kind.
    pub dependency_kinds: Vec<DependencyKind>,
    /// For a state derivative `der(x)`: the name of the continuous state `x`.
    pub derivative: Option<String>,
    /// For ModelStructure/InitialUnknowns: the inputs and exact parameters the value
    /// depends on in Initialization Mode (empty: a constant there).
    pub initial_dependencies: Vec<String>,
}

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DefaultExperiment {
    pub start_time: f64,
    pub stop_time: f64,
    pub step_size: f64,
}

/// The Co-Simulation capability flags that this project's FMUs declare. Both versions
/// write the shared ones (FMI 3.0 spells some differently); canInterpolateInputs,
/// canRunAsynchronuously and canNotUseMemoryManagementFunctions exist only in FMI 2.0,
/// the fields from `provides_adjoint_derivatives` on only in FMI 3.0.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct CoSimulationCapabilities {
    pub can_handle_variable_communication_step_size: bool,
    pub can_interpolate_inputs: bool,
    pub max_output_derivative_order: u32,
    pub can_run_asynchronuously: bool,
    pub can_be_instantiated_only_once_per_process: bool,
    pub can_not_use_memory_management_functions: bool,
    pub can_get_and_set_fmu_state: bool,
    pub can_serialize_fmu_state: bool,
    pub provides_directional_derivative: bool,
    pub provides_adjoint_derivatives: bool,
    /// FMI 3.0: whether the FMU calls back with intermediate updates inside a step.
    pub provides_intermediate_update: bool,
    pub might_return_early_from_do_step: bool,
    pub can_return_early_after_intermediate_update: bool,
    /// FMI 3.0: whether the FMU supports Event Mode in Co-Simulation; without it the
    /// master changes tunable parameters only at communication points.
    pub has_event_mode: bool,
}

impl Default for CoSimulationCapabilities {
    fn default() -> Self {
        CoSimulationCapabilities {
            can_handle_variable_communication_step_size: true,
            can_interpolate_inputs: false,
            max_output_derivative_order: 0,
            can_run_asynchronuously: false,
            can_be_instantiated_only_once_per_process: false,
            can_not_use_memory_management_functions: true,
            can_get_and_set_fmu_state: true,
            can_serialize_fmu_state: true,
            provides_directional_derivative: false,
            provides_adjoint_derivatives: false,
            provides_intermediate_update: false,
            might_return_early_from_do_step: false,
            can_return_early_after_intermediate_update: false,
            has_event_mode: false,
        }
    }
}

/// The log categories every FMU of this project declares, with their meaning.
pub const STANDARD_LOG_CATEGORIES: [(&str, &str); 6] = [
    (
        "logEvents",
        "Lifecycle events: instantiation, initialization, reset, state handling",
    ),
    ("logStatusWarning", "Messages with status fmi2Warning"),
    ("logStatusDiscard", "Messages with status fmi2Discard"),
    ("logStatusError", "Messages with status fmi2Error"),
    ("logStatusFatal", "Messages with status fmi2Fatal"),
    ("logAll", "Every message, including per-step diagnostics"),
];

/// The Model Exchange capability flags, for an FMU whose model has continuous states.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ModelExchangeCapabilities {
    pub completed_integrator_step_not_needed: bool,
    pub can_be_instantiated_only_once_per_process: bool,
    pub can_not_use_memory_management_functions: bool,
    pub can_get_and_set_fmu_state: bool,
    pub can_serialize_fmu_state: bool,
    pub provides_directional_derivative: bool,
    pub provides_adjoint_derivatives: bool,
    /// Whether the FMI 3.0 description offers Model Exchange too (the FMI 2.0 one does
    /// whenever this struct is present).
    pub in_fmi3: bool,
}

impl Default for ModelExchangeCapabilities {
    fn default() -> Self {
        ModelExchangeCapabilities {
            completed_integrator_step_not_needed: true,
            can_be_instantiated_only_once_per_process: false,
            can_not_use_memory_management_functions: true,
            can_get_and_set_fmu_state: true,
            can_serialize_fmu_state: true,
            provides_directional_derivative: false,
            provides_adjoint_derivatives: false,
            in_fmi3: true,
        }
    }
}

#[derive(Debug, Clone, PartialEq)]
pub struct ModelDescription {
    pub model_name: String,
    pub model_identifier: String,
    pub description: String,
    pub author: String,
    pub version: String,
    pub generation_tool: String,
    pub capabilities: CoSimulationCapabilities,
    /// `Some` for an FMU that offers Model Exchange beside Co-Simulation.
    pub model_exchange: Option<ModelExchangeCapabilities>,
    pub default_experiment: DefaultExperiment,
    pub variables: Vec<ScalarVariable>,
    /// FMI 3.0 terminals (terminalsAndIcons/terminalsAndIcons.xml); FMI 2.0 has none.
    pub terminals: Vec<Terminal>,
}

impl ModelDescription {
    /// Checks the rules of the FMI 2.0 standard that a typed struct cannot enforce, and
    /// the one numbering both versions share: value references unique across all types
    /// (FMI 3.0 demands it; FMI 2.0 would allow a Real and an Integer to share one) and
    /// none equal to [`TIME_VALUE_REFERENCE`].
    pub fn check(&self) -> Result<(), DescriptionError> {
        let mut seen_names = std::collections::HashSet::new();
        let mut seen_refs: HashMap<u32, &str> = HashMap::new();
        for v in &self.variables {
            let bad = |reason: &str| DescriptionError::InvalidVariable {
                name: v.name.clone(),
                reason: reason.to_string(),
            };
            if !seen_names.insert(v.name.as_str()) {
                return Err(bad("name used twice"));
            }
            if v.value_reference == TIME_VALUE_REFERENCE {
                return Err(bad(
                    "value reference 0 is reserved for the independent variable `time` of FMI 3.0",
                ));
            }
            if let Some(first) = seen_refs.insert(v.value_reference, v.name.as_str()) {
                return Err(DescriptionError::DuplicateValueReference {
                    value_reference: v.value_reference,
                    first: first.to_string(),
                    second: v.name.clone(),
                });
            }
            if !is_structured_name(&v.name) {
                return Err(bad("not a legal structured name"));
            }
            check_combination(v).map_err(bad)?;
            if let VariableType::Real {
                unit,
                display_unit,
                min,
                max,
                start,
            } = &v.value_type
            {
                for x in [min, max, start].into_iter().flatten() {
                    if !x.is_finite() {
                        return Err(bad("non-finite min, max or start"));
                    }
                }
                if let Some(u) = unit {
                    let def = unit_definition(u).ok_or_else(|| DescriptionError::UnknownUnit {
                        name: v.name.clone(),
                        unit: u.to_string(),
                    })?;
                    if let Some(d) = display_unit {
                        if !def.display_units.iter().any(|du| du.name == *d) {
                            return Err(bad("display unit not defined for its unit"));
                        }
                    }
                } else if display_unit.is_some() {
                    return Err(bad("display unit without a unit"));
                }
            }
            if !v.dependency_kinds.is_empty() && v.dependency_kinds.len() != v.dependencies.len() {
                return Err(bad("one dependency kind per dependency, or none"));
            }
            if let Some(state) = &v.derivative {
                let continuous_real = |w: &ScalarVariable| {
                    matches!(w.value_type, VariableType::Real { .. }) && w.variability == Variability::Continuous
                };
                if !continuous_real(v) {
                    return Err(bad("a state derivative must be a continuous Real"));
                }
                match self.variable(state) {
                    Some(x) if continuous_real(x) && x.derivative.is_none() => {}
                    _ => return Err(bad("the derivative of no continuous Real state of this model")),
                }
                if self
                    .variables
                    .iter()
                    .filter(|w| w.derivative.as_ref() == Some(state))
                    .count()
                    > 1
                {
                    return Err(bad("a state has one derivative"));
                }
            }
            for dep in &v.dependencies {
                if !self
                    .variables
                    .iter()
                    .any(|w| w.name == *dep && (w.causality == Causality::Input || self.is_state(&w.name)))
                {
                    return Err(DescriptionError::UnknownDependency {
                        output: v.name.clone(),
                        dependency: dep.clone(),
                    });
                }
            }
            // In Initialization Mode the knowns are the inputs and the exact variables.
            for dep in &v.initial_dependencies {
                let known = self.variables.iter().any(|w| {
                    w.name == *dep
                        && (w.causality == Causality::Input || matches!(effective_initial(w), Some(Initial::Exact)))
                });
                if !known {
                    return Err(DescriptionError::UnknownDependency {
                        output: v.name.clone(),
                        dependency: dep.clone(),
                    });
                }
            }
        }
        Ok(())
    }

    /// [`ModelDescription::check`] and the rules only FMI 3.0 has: the writer adds the
    /// independent variable `time` itself, so no variable may take its name or causality,
    /// and every terminal must name signals of this model.
    pub fn check_fmi3(&self) -> Result<(), DescriptionError> {
        self.check()?;
        for v in &self.variables {
            if v.name == "time" || v.causality == Causality::Independent {
                return Err(DescriptionError::InvalidVariable {
                    name: v.name.clone(),
                    reason: "the FMI 3.0 description declares the independent variable `time` itself".to_string(),
                });
            }
        }
        terminals::check(self)
    }

    /// The FMI 2.0 XML document, with the GUID given by [`ModelDescription::guid`].
    pub fn to_xml(&self) -> Result<String, DescriptionError> {
        self.check()?;
        xml::write(self, &self.guid()?)
    }

    /// A GUID derived from the interface itself: the document rendered without a GUID,
    /// hashed. A rebuild of the same interface keeps its GUID; any change to a name,
    /// reference, type, unit, start value or flag changes it.
    pub fn guid(&self) -> Result<String, DescriptionError> {
        Ok(token_of(&xml::write(self, "")?))
    }

    /// The FMI 3.0 XML document, with the token given by
    /// [`ModelDescription::instantiation_token`].
    pub fn to_xml_fmi3(&self) -> Result<String, DescriptionError> {
        self.check_fmi3()?;
        xml3::write(self, &self.instantiation_token()?)
    }

    /// The FMI 3.0 instantiation token, derived like the GUID: the FMI 3.0 document
    /// rendered with an empty token, hashed, in the same `{8-4-4-4-12}` form. It differs
    /// from the GUID because the documents differ, so neither version's XML is accepted
    /// by the other version's instantiate call.
    pub fn instantiation_token(&self) -> Result<String, DescriptionError> {
        Ok(token_of(&xml3::write(self, "")?))
    }

    /// terminalsAndIcons/terminalsAndIcons.xml (FMI 3.0), listing [`ModelDescription::terminals`].
    pub fn to_terminals_and_icons_xml(&self) -> Result<String, DescriptionError> {
        self.check_fmi3()?;
        xml3::write_terminals_and_icons(self)
    }

    /// Whether `name` is a continuous state: a variable some `der()` variable is the
    /// derivative of.
    pub fn is_state(&self, name: &str) -> bool {
        self.variables.iter().any(|v| v.derivative.as_deref() == Some(name))
    }

    /// The state derivatives in the order of the continuous state vector (the order of
    /// ModelStructure/Derivatives), with their 1-based indices.
    pub fn derivatives(&self) -> impl Iterator<Item = (usize, &ScalarVariable)> {
        self.variables
            .iter()
            .enumerate()
            .filter(|(_, v)| v.derivative.is_some())
            .map(|(i, v)| (i + 1, v))
    }

    /// The variable called `name`, if any.
    pub fn variable(&self, name: &str) -> Option<&ScalarVariable> {
        self.variables.iter().find(|v| v.name == name)
    }

    /// The 1-based index of a variable in ModelVariables, as ModelStructure refers to it.
    pub fn index_of(&self, name: &str) -> Option<usize> {
        self.variables.iter().position(|v| v.name == name).map(|i| i + 1)
    }

    /// Units used by at least one variable, in order of first use.
    pub fn used_units(&self) -> Vec<&'static UnitDefinition> {
        let mut units: Vec<&'static UnitDefinition> = Vec::new();
        for v in &self.variables {
            if let VariableType::Real { unit: Some(u), .. } = &v.value_type {
                if let Some(def) = unit_definition(u) {
                    if !units.iter().any(|d| d.name == def.name) {
                        units.push(def);
                    }
                }
            }
        }
        units
    }

    /// Variables listed in ModelStructure/InitialUnknowns, in index order: outputs whose
    /// initial is approx or calculated and calculated parameters (the rule of
    /// Co-Simulation), and with continuous states (Model Exchange) every state and state
    /// derivative whose initial is approx or calculated.
    pub fn initial_unknowns(&self) -> impl Iterator<Item = (usize, &ScalarVariable)> {
        self.variables.iter().enumerate().filter_map(|(i, v)| {
            let not_exact = !matches!(effective_initial(v), Some(Initial::Exact));
            let listed = match v.causality {
                Causality::Output => not_exact,
                Causality::CalculatedParameter => true,
                _ => not_exact && (v.derivative.is_some() || self.is_state(&v.name)),
            };
            listed.then_some((i + 1, v))
        })
    }
}

/// The first 128 bits of the SHA-256 of `document` in the `{8-4-4-4-12}` form of a GUID.
fn token_of(document: &str) -> String {
    let digest = Sha256::digest(document.as_bytes());
    let hex: String = digest[..16].iter().map(|b| format!("{b:02x}")).collect();
    format!(
        "{{{}-{}-{}-{}-{}}}",
        &hex[0..8],
        &hex[8..12],
        &hex[12..16],
        &hex[16..20],
        &hex[20..32]
    )
}

/// The initial attribute in force, resolving the defaults of the FMI 2.0 table (FMI 3.0
/// has the same defaults for the combinations this crate allows).
pub fn effective_initial(v: &ScalarVariable) -> Option<Initial> {
    if v.initial.is_some() {
        return v.initial;
    }
    use Causality as C;
    use Variability as V;
    match (v.causality, v.variability) {
        (_, V::Constant) => Some(Initial::Exact),
        (C::Parameter, _) => Some(Initial::Exact),
        (C::CalculatedParameter, _) => Some(Initial::Calculated),
        (C::Output | C::Local, _) => Some(Initial::Calculated),
        (C::Input | C::Independent, _) => None,
    }
}

fn check_combination(v: &ScalarVariable) -> Result<(), &'static str> {
    use Causality as C;
    use Variability as V;
    let legal = matches!(
        (v.causality, v.variability),
        (C::Parameter | C::CalculatedParameter, V::Fixed | V::Tunable)
            | (C::Input | C::Output | C::Local, V::Discrete | V::Continuous)
            | (C::Output | C::Local, V::Constant)
            | (C::Independent, V::Continuous)
    );
    if !legal {
        return Err("illegal causality/variability combination");
    }
    if matches!(
        v.value_type,
        VariableType::Integer { .. } | VariableType::Boolean { .. }
    ) && v.variability == V::Continuous
    {
        return Err("Integer and Boolean variables cannot be continuous");
    }
    let initial = effective_initial(v);
    let allowed_initial = match (v.causality, v.variability) {
        (C::Parameter, _) => matches!(initial, Some(Initial::Exact)),
        (C::CalculatedParameter, _) => {
            matches!(initial, Some(Initial::Approx | Initial::Calculated))
        }
        (C::Input, _) => initial.is_none(),
        (_, V::Constant) => matches!(initial, Some(Initial::Exact)),
        (C::Output | C::Local, _) => initial.is_some(),
        (C::Independent, _) => initial.is_none(),
    };
    if !allowed_initial {
        return Err("illegal initial for this causality/variability");
    }
    let needs_start = v.causality == C::Input || matches!(initial, Some(Initial::Exact | Initial::Approx));
    let forbids_start = matches!(initial, Some(Initial::Calculated)) || v.causality == C::Independent;
    if needs_start && !v.value_type.has_start() {
        return Err("a start value is required");
    }
    if forbids_start && v.value_type.has_start() {
        return Err("a calculated variable must not carry a start value");
    }
    Ok(())
}

/// `variableNamingConvention="structured"`: identifiers separated by dots, each
/// optionally followed by one or more `[n]` array subscripts.
pub fn is_structured_name(name: &str) -> bool {
    if name == "time" {
        return true;
    }
    // der(name) or der(name, order): the derivative of a variable.
    if let Some(inner) = name.strip_prefix("der(").and_then(|r| r.strip_suffix(')')) {
        let (of, order) = match inner.split_once(',') {
            Some((of, order)) => (of, Some(order.trim())),
            None => (inner, None),
        };
        let order_ok = order.is_none_or(|o| !o.is_empty() && o.chars().all(|c| c.is_ascii_digit()));
        return order_ok && !of.starts_with("der(") && is_structured_name(of);
    }
    name.split('.').all(|part| {
        let (ident, rest) = match part.find('[') {
            Some(i) => part.split_at(i),
            None => (part, ""),
        };
        let mut chars = ident.chars();
        let ident_ok = matches!(chars.next(), Some(c) if c.is_ascii_alphabetic() || c == '_')
            && chars.all(|c| c.is_ascii_alphanumeric() || c == '_');
        let mut subscripts = rest;
        let mut subscripts_ok = true;
        while !subscripts.is_empty() {
            match subscripts.strip_prefix('[').and_then(|s| s.split_once(']')) {
                Some((digits, tail)) if !digits.is_empty() && digits.chars().all(|c| c.is_ascii_digit()) => {
                    subscripts = tail;
                }
                _ => {
                    subscripts_ok = false;
                    break;
                }
            }
        }
        ident_ok && subscripts_ok
    })
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;

    pub(crate) fn real(
        name: &str,
        vr: u32,
        causality: Causality,
        variability: Variability,
        start: Option<f64>,
    ) -> ScalarVariable {
        ScalarVariable {
            name: name.into(),
            value_reference: vr,
            description: String::new(),
            causality,
            variability,
            initial: None,
            value_type: VariableType::Real {
                unit: Some("m"),
                display_unit: Some("mm"),
                min: None,
                max: None,
                start,
            },
            dependencies: vec![],
            dependency_kinds: vec![],
            derivative: None,
            initial_dependencies: vec![],
        }
    }

    /// Three Reals, then an Integer parameter, a Boolean output and an output that depends
    /// on the input; one terminal.
    pub(crate) fn sample() -> ModelDescription {
        ModelDescription {
            model_name: "Sample".into(),
            model_identifier: "Sample".into(),
            description: "test".into(),
            author: String::new(),
            version: "0.1".into(),
            generation_tool: "test".into(),
            capabilities: CoSimulationCapabilities::default(),
            model_exchange: None,
            default_experiment: DefaultExperiment {
                start_time: 0.0,
                stop_time: 20.0,
                step_size: 1e-3,
            },
            variables: vec![
                real("u[1]", 1, Causality::Input, Variability::Continuous, Some(0.0)),
                real("p.gain", 2, Causality::Parameter, Variability::Fixed, Some(2.0)),
                real("y", 3, Causality::Output, Variability::Continuous, None),
                ScalarVariable {
                    name: "mode".into(),
                    value_reference: 4,
                    description: "0 off, 1 on".into(),
                    causality: Causality::Parameter,
                    variability: Variability::Fixed,
                    initial: None,
                    value_type: VariableType::Integer {
                        min: Some(0),
                        max: Some(1),
                        start: Some(1),
                    },
                    dependencies: vec![],
                    dependency_kinds: vec![],
                    derivative: None,
                    initial_dependencies: vec![],
                },
                ScalarVariable {
                    name: "y.saturated".into(),
                    value_reference: 5,
                    description: String::new(),
                    causality: Causality::Output,
                    variability: Variability::Discrete,
                    initial: None,
                    value_type: VariableType::Boolean { start: None },
                    dependencies: vec![],
                    dependency_kinds: vec![],
                    derivative: None,
                    initial_dependencies: vec!["p.gain".into()],
                },
                ScalarVariable {
                    dependencies: vec!["u[1]".into()],
                    initial_dependencies: vec!["u[1]".into(), "p.gain".into()],
                    ..real("feedthrough", 6, Causality::Output, Variability::Continuous, None)
                },
            ],
            terminals: vec![Terminal::plug("signals", "test terminal", ["u[1]", "y"])],
        }
    }

    /// [`sample`] with a continuous state `y` (already an output), its derivative
    /// `der(y)` depending on `y` and `u[1]`, and Model Exchange.
    pub(crate) fn sample_me() -> ModelDescription {
        let mut d = sample();
        d.model_exchange = Some(ModelExchangeCapabilities::default());
        d.variables.push(ScalarVariable {
            derivative: Some("y".into()),
            dependencies: vec!["y".into(), "u[1]".into()],
            dependency_kinds: vec![DependencyKind::Dependent, DependencyKind::Fixed],
            initial_dependencies: vec!["u[1]".into()],
            ..real("der(y)", 7, Causality::Local, Variability::Continuous, None)
        });
        d
    }

    #[test]
    fn model_exchange_writes_its_element_the_derivatives_and_their_initial_unknowns() {
        let d = sample_me();
        let xml = d.to_xml().expect("valid");
        let order = [
            "<ModelExchange",
            "<CoSimulation",
            "<Outputs>",
            "<Derivatives>",
            "<InitialUnknowns>",
        ];
        let positions: Vec<usize> = order
            .iter()
            .map(|t| xml.find(t).unwrap_or_else(|| panic!("{t}")))
            .collect();
        assert!(positions.windows(2).all(|w| w[0] < w[1]), "{xml}");
        assert!(
            xml.contains(r#"<Real unit="m" displayUnit="mm" derivative="3"/>"#),
            "{xml}"
        );
        assert!(
            xml.contains(r#"<Unknown index="7" dependencies="1 3" dependenciesKind="fixed dependent"/>"#),
            "{xml}"
        );
        // der(y) is an initial unknown; y, an output, was one already.
        assert!(xml.contains(r#"<Unknown index="7" dependencies="1"/>"#), "{xml}");
        let xml3 = d.to_xml_fmi3().expect("valid");
        assert!(xml3.contains(r#"derivative="3""#), "{xml3}");
        assert!(
            xml3.contains(r#"<ContinuousStateDerivative valueReference="7" dependencies="1 3" dependenciesKind="fixed dependent"/>"#),
            "{xml3}"
        );
        assert!(xml3.contains("<ModelExchange modelIdentifier=\"Sample\""), "{xml3}");
    }

    #[test]
    fn a_derivative_names_one_continuous_real_state() {
        let mut d = sample_me();
        d.variables[6].derivative = Some("mode".into());
        assert!(d.check().is_err(), "an Integer state");
        let mut d = sample_me();
        d.variables[6].derivative = Some("nope".into());
        assert!(d.check().is_err(), "no such state");
        let mut d = sample_me();
        d.variables[6].dependency_kinds.pop();
        assert!(d.check().is_err(), "a kind per dependency");
        let mut d = sample_me();
        d.variables[6].dependencies[0] = "p.gain".into();
        assert!(d.check().is_err(), "a parameter is no known of an unknown");
    }

    #[test]
    fn structured_names() {
        assert!(is_structured_name("der(body.z)"));
        assert!(is_structured_name("der(wheel[2].vz,2)"));
        assert!(!is_structured_name("der(der(x))"));
        assert!(!is_structured_name("der(x"));
        assert!(is_structured_name("suspension[1].deflection"));
        assert!(is_structured_name("a.b[2][3].c_d"));
        assert!(!is_structured_name("1a"));
        assert!(!is_structured_name("a..b"));
        assert!(!is_structured_name("a[]"));
        assert!(!is_structured_name("a[x]"));
        assert!(!is_structured_name("a b"));
    }

    #[test]
    fn elements_follow_xsd_order_and_no_empty_lists() {
        let xml = sample().to_xml().expect("valid description");
        let order = [
            "<CoSimulation",
            "<UnitDefinitions>",
            "<LogCategories>",
            "<DefaultExperiment",
            "<ModelVariables>",
            "<ModelStructure>",
            "<Outputs>",
            "<InitialUnknowns>",
        ];
        let positions: Vec<usize> = order
            .iter()
            .map(|tag| xml.find(tag).unwrap_or_else(|| panic!("{tag} missing in\n{xml}")))
            .collect();
        assert!(positions.windows(2).all(|w| w[0] < w[1]), "{xml}");
        assert!(!xml.contains("<Derivatives"));
        assert!(xml.contains(r#"<Unknown index="3" dependencies=""/>"#), "{xml}");
    }

    #[test]
    fn guid_is_stable_and_sensitive_to_the_interface() {
        let a = sample();
        let mut b = sample();
        assert_eq!(a.guid().unwrap(), b.guid().unwrap());
        b.variables[1].value_reference = 7;
        assert_ne!(a.guid().unwrap(), b.guid().unwrap());
        let xml = a.to_xml().unwrap();
        assert!(xml.contains(&a.guid().unwrap()));
    }

    #[test]
    fn rejects_illegal_combinations() {
        let mut d = sample();
        d.variables[2] = real("y", 3, Causality::Output, Variability::Continuous, Some(1.0));
        assert!(d.check().is_err(), "calculated output with start");
        let mut d = sample();
        d.variables[1] = real("p.gain", 2, Causality::Parameter, Variability::Continuous, Some(1.0));
        assert!(d.check().is_err(), "continuous parameter");
        let mut d = sample();
        d.variables[0] = real("u[1]", 1, Causality::Input, Variability::Continuous, None);
        assert!(d.check().is_err(), "input without start");
        let mut d = sample();
        d.variables[1] = real("p.gain", 2, Causality::Parameter, Variability::Fixed, Some(f64::NAN));
        assert!(d.check().is_err(), "NaN start");
        let mut d = sample();
        d.variables[2].dependencies = vec!["nope".into()];
        assert!(d.check().is_err(), "unknown dependency");
    }

    #[test]
    fn value_references_are_unique_across_types_and_never_zero() {
        let mut d = sample();
        // The Integer takes the number of a Real: legal in FMI 2.0, not in FMI 3.0, and
        // refused for both since one table serves both.
        d.variables[3].value_reference = 1;
        match d.check() {
            Err(DescriptionError::DuplicateValueReference {
                value_reference: 1,
                first,
                second,
            }) => assert_eq!((first.as_str(), second.as_str()), ("u[1]", "mode")),
            other => panic!("{other:?}"),
        }
        assert!(d.to_xml().is_err() && d.to_xml_fmi3().is_err());
        let mut d = sample();
        d.variables[4].value_reference = 0;
        assert!(
            matches!(d.check(), Err(DescriptionError::InvalidVariable { ref name, .. }) if name == "y.saturated"),
            "vr 0 is the FMI 3.0 time"
        );
    }
}
