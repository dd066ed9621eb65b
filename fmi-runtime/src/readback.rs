//! Reads an FMU's generated model description back with rust-fmi's `fmi-schema`, an
//! independent parser, and compares it with the variable table it came from.

use crate::{describe, FmuModel};
use fmi_schema::fmi2::{Fmi2ModelDescription, ScalarVariableElement};
use model_description::{Causality, VariableType};
use std::str::FromStr;

/// Every disagreement between the variable table of `M` and its XML as fmi-schema reads it.
pub fn check<M: FmuModel>() -> Vec<String> {
    let md = describe::<M>();
    let xml = match md.to_xml() {
        Ok(xml) => xml,
        Err(e) => return vec![format!("the description does not render: {e}")],
    };
    let parsed = match Fmi2ModelDescription::from_str(&xml) {
        Ok(p) => p,
        Err(e) => return vec![format!("fmi-schema cannot read the XML: {e}")],
    };
    let mut problems = Vec::new();
    if Some(parsed.guid.clone()) != md.guid().ok() {
        problems.push(format!("GUID {} in the XML", parsed.guid));
    }
    let identifier = parsed.co_simulation.as_ref().map(|cs| cs.model_identifier.clone());
    if identifier.as_deref() != Some(M::MODEL_IDENTIFIER) {
        problems.push(format!("CoSimulation modelIdentifier {identifier:?}"));
    }
    let variables = &parsed.model_variables.variables;
    if variables.len() != md.variables.len() {
        problems.push(format!(
            "{} variables read back, {} in the table",
            variables.len(),
            md.variables.len()
        ));
    }
    for (ours, theirs) in md.variables.iter().zip(variables) {
        let mut differs = |what: &str| problems.push(format!("{}: {what} differs", ours.name));
        if ours.name != theirs.name {
            differs("name");
        }
        if ours.value_reference != theirs.value_reference {
            differs("value reference");
        }
        if ours.causality.as_str() != theirs.causality.to_string() {
            differs("causality");
        }
        if Some(ours.variability.as_str().to_string()) != theirs.variability.map(|v| v.to_string()) {
            differs("variability");
        }
        let start_matches = match (&ours.value_type, &theirs.elem) {
            (VariableType::Real { start, .. }, ScalarVariableElement::Real(r)) => {
                start.map(f64::to_bits) == r.start.map(f64::to_bits)
            }
            (VariableType::Integer { start, .. }, ScalarVariableElement::Integer(i)) => *start == i.start,
            (VariableType::Boolean { start }, ScalarVariableElement::Boolean(b)) => *start == b.start,
            _ => false,
        };
        if !start_matches {
            differs("type or start value");
        }
    }
    problems
}

/// Unit, causality and type name of the variable `name` of `M`, for tests of the fixed
/// interface; `None` if `M` has no such variable.
pub fn declared<M: FmuModel>(name: &str) -> Option<(Option<&'static str>, Causality, &'static str)> {
    let md = describe::<M>();
    let v = md.variables.iter().find(|v| v.name == name)?;
    let unit = match &v.value_type {
        VariableType::Real { unit, .. } => *unit,
        _ => None,
    };
    Some((unit, v.causality, v.value_type.type_name()))
}
