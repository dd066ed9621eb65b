//! Reads an FMU's generated model description back with rust-fmi's `fmi-schema`, an
//! independent parser, and compares it with the variable table it came from: the FMI 2.0
//! document with [`check`], the FMI 3.0 documents (modelDescription.xml and
//! terminalsAndIcons.xml) with [`check_fmi3`].

use crate::{describe, FmuModel};
use fmi_schema::fmi2::{Fmi2ModelDescription, ScalarVariableElement};
use fmi_schema::fmi3::{self, AbstractVariableTrait, Fmi3ModelDescription, Fmi3TerminalsAndIcons, Variable};
use model_description::{
    effective_initial, Causality, FmiVersion, Initial, ModelDescription, ScalarVariable, VariableType,
    STANDARD_LOG_CATEGORIES, TIME_VALUE_REFERENCE,
};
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
    let me_identifier = parsed.model_exchange.as_ref().map(|me| me.model_identifier.clone());
    if me_identifier.as_deref() != M::MODEL_EXCHANGE.then_some(M::MODEL_IDENTIFIER) {
        problems.push(format!("ModelExchange modelIdentifier {me_identifier:?}"));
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

/// `unit` and `displayUnit` of one Float64 element, as written.
type UnitAttributes = (Option<String>, Option<String>);

/// fmi-schema 0.8 models neither `unit` nor `displayUnit` on an FMI 3.0 Float64 (the XSD
/// has both, in fmi3RealBaseAttributes) and refuses attributes it does not know, so the
/// check takes them off each Float64 start tag, compares them itself and lets fmi-schema
/// read the rest. The writer escapes `"`, `<` and `>` inside attribute values, so a tag
/// ends at the first `>` and ` unit="` cannot occur inside another attribute's value.
fn take_unit_attributes(xml: &str) -> Result<(String, Vec<UnitAttributes>), String> {
    let mut rest = xml;
    let mut out = String::with_capacity(xml.len());
    let mut units = Vec::new();
    while let Some(at) = rest.find("<Float64 ") {
        out.push_str(&rest[..at]);
        let tag_end = rest[at..].find('>').ok_or("a Float64 tag does not end")? + at;
        let mut tag = rest[at..tag_end].to_string();
        let mut take = |name: &str| -> Result<Option<String>, String> {
            let key = format!(" {name}=\"");
            let Some(start) = tag.find(&key) else {
                return Ok(None);
            };
            let value_start = start + key.len();
            let value_len = tag[value_start..]
                .find('"')
                .ok_or_else(|| format!("unterminated {name} in `{tag}`"))?;
            let value = unescape(&tag[value_start..value_start + value_len]);
            tag.replace_range(start..value_start + value_len + 1, "");
            Ok(Some(value))
        };
        let unit = take("unit")?;
        let display_unit = take("displayUnit")?;
        units.push((unit, display_unit));
        out.push_str(&tag);
        rest = &rest[tag_end..];
    }
    out.push_str(rest);
    Ok((out, units))
}

fn unescape(text: &str) -> String {
    text.replace("&quot;", "\"")
        .replace("&apos;", "'")
        .replace("&lt;", "<")
        .replace("&gt;", ">")
        .replace("&amp;", "&")
}

/// Every disagreement between `M` (its variable table, capabilities, units and
/// terminals) and its FMI 3.0 modelDescription.xml and terminalsAndIcons.xml as
/// fmi-schema reads them back, field by field.
pub fn check_fmi3<M: FmuModel>() -> Vec<String> {
    let md = describe::<M>();
    let mut problems = Vec::new();
    let xml = match md.to_xml_fmi3() {
        Ok(xml) => xml,
        Err(e) => return vec![format!("the FMI 3.0 description does not render: {e}")],
    };
    let (readable, units) = match take_unit_attributes(&xml) {
        Ok(split) => split,
        Err(e) => return vec![e],
    };
    let parsed: Fmi3ModelDescription = match fmi_schema::deserialize(&readable) {
        Ok(p) => p,
        Err(e) => return vec![format!("fmi-schema cannot read the FMI 3.0 XML: {e}")],
    };
    compare_header(&md, &parsed, &mut problems);
    compare_variables(&md, &parsed, &units, &mut problems);
    compare_structure(&md, &parsed, &mut problems);
    compare_terminals(&md, &parsed, &mut problems);
    problems
}

fn compare_header(md: &ModelDescription, parsed: &Fmi3ModelDescription, problems: &mut Vec<String>) {
    let mut expect = |what: &str, ok: bool| {
        if !ok {
            problems.push(format!("{what} differs"));
        }
    };
    expect("fmiVersion", parsed.fmi_version == FmiVersion::Fmi3.as_str());
    expect("modelName", parsed.model_name == md.model_name);
    expect(
        "instantiationToken",
        md.instantiation_token().ok().as_ref() == Some(&parsed.instantiation_token),
    );
    expect("description", parsed.description.as_ref() == Some(&md.description));
    expect("author", parsed.author.as_ref() == Some(&md.author));
    expect("version", parsed.version.as_ref() == Some(&md.version));
    expect(
        "generationTool",
        parsed.generation_tool.as_ref() == Some(&md.generation_tool),
    );
    expect(
        "generationDateAndTime (none)",
        parsed.generation_date_and_time.is_none(),
    );
    expect(
        "variableNamingConvention",
        parsed.variable_naming_convention.as_deref() == Some("structured"),
    );
    expect(
        "interfaces (Co-Simulation, and Model Exchange if the model has continuous states)",
        parsed.model_exchange.as_ref().map(|me| me.model_identifier.as_str())
            == md
                .model_exchange
                .filter(|me| me.in_fmi3)
                .map(|_| md.model_identifier.as_str())
            && parsed.scheduled_execution.is_none(),
    );
    expect("TypeDefinitions (none)", parsed.type_definitions.is_none());
    match &parsed.co_simulation {
        None => expect("CoSimulation", false),
        Some(cs) => {
            let c = &md.capabilities;
            expect(
                "CoSimulation modelIdentifier",
                cs.model_identifier == md.model_identifier,
            );
            expect("needsExecutionTool", cs.needs_execution_tool == Some(false));
            expect(
                "canBeInstantiatedOnlyOncePerProcess",
                cs.can_be_instantiated_only_once_per_process == Some(c.can_be_instantiated_only_once_per_process),
            );
            expect(
                "canGetAndSetFMUState",
                cs.can_get_and_set_fmu_state == Some(c.can_get_and_set_fmu_state),
            );
            expect(
                "canSerializeFMUState",
                cs.can_serialize_fmu_state == Some(c.can_serialize_fmu_state),
            );
            expect(
                "providesDirectionalDerivatives",
                cs.provides_directional_derivatives == Some(c.provides_directional_derivative),
            );
            expect(
                "providesAdjointDerivatives",
                cs.provides_adjoint_derivatives == Some(c.provides_adjoint_derivatives),
            );
            expect(
                "canHandleVariableCommunicationStepSize",
                cs.can_handle_variable_communication_step_size == Some(c.can_handle_variable_communication_step_size),
            );
            expect("fixedInternalStepSize (none)", cs.fixed_internal_step_size.is_none());
            expect(
                "maxOutputDerivativeOrder",
                cs.max_output_derivative_order == Some(c.max_output_derivative_order),
            );
            expect(
                "providesIntermediateUpdate",
                cs.provides_intermediate_update == Some(c.provides_intermediate_update),
            );
            expect(
                "mightReturnEarlyFromDoStep",
                cs.might_return_early_from_do_step == Some(c.might_return_early_from_do_step),
            );
            expect(
                "canReturnEarlyAfterIntermediateUpdate",
                cs.can_return_early_after_intermediate_update == Some(c.can_return_early_after_intermediate_update),
            );
            expect("hasEventMode", cs.has_event_mode == Some(c.has_event_mode));
        }
    }
    let used = md.used_units();
    let read = parsed
        .unit_definitions
        .as_ref()
        .map(|u| u.units.as_slice())
        .unwrap_or_default();
    expect("number of units", read.len() == used.len());
    for (ours, theirs) in used.iter().zip(read) {
        expect(&format!("unit {} name", ours.name), ours.name == theirs.name);
        let base_ok = match (ours.base, &theirs.base_unit) {
            (None, None) => true,
            (Some(b), Some(t)) => {
                let exponent = |e: i32| (e != 0).then_some(e);
                (exponent(b.kg), exponent(b.m), exponent(b.s), exponent(b.rad)) == (t.kg, t.m, t.s, t.rad)
                    && (t.a, t.k, t.mol, t.cd, t.factor, t.offset) == (None, None, None, None, None, None)
            }
            _ => false,
        };
        expect(&format!("unit {} BaseUnit", ours.name), base_ok);
        let displays_ok = ours.display_units.len() == theirs.display_unit.len()
            && ours.display_units.iter().zip(&theirs.display_unit).all(|(o, t)| {
                o.name == t.name
                    && Some(o.factor.to_bits()) == t.factor.map(f64::to_bits)
                    && t.offset.unwrap_or(0.0) == o.offset
                    && t.inverse.unwrap_or(false) == o.inverse
            });
        expect(&format!("unit {} DisplayUnits", ours.name), displays_ok);
    }
    let categories: Vec<&str> = parsed
        .log_categories
        .as_ref()
        .map(|l| l.categories.iter().map(|c| c.name.as_str()).collect())
        .unwrap_or_default();
    let standard: Vec<&str> = STANDARD_LOG_CATEGORIES.iter().map(|(name, _)| *name).collect();
    expect("LogCategories", categories == standard);
    let de = &md.default_experiment;
    let read_de = parsed.default_experiment.as_ref();
    expect(
        "DefaultExperiment",
        read_de.is_some_and(|d| {
            d.start_time == Some(de.start_time)
                && d.stop_time == Some(de.stop_time)
                && d.step_size == Some(de.step_size)
        }),
    );
}

fn compare_variables(
    md: &ModelDescription,
    parsed: &Fmi3ModelDescription,
    units: &[UnitAttributes],
    problems: &mut Vec<String>,
) {
    let variables = &parsed.model_variables.variables;
    if variables.len() != md.variables.len() + 1 {
        problems.push(format!(
            "{} variables read back, {} in the table and `time`",
            variables.len(),
            md.variables.len()
        ));
    }
    match variables.first() {
        Some(Variable::Float64(t))
            if t.name == "time"
                && t.value_reference == TIME_VALUE_REFERENCE
                && t.causality() == fmi3::Causality::Independent
                && t.variability() == fmi3::Variability::Continuous
                && t.start.is_none()
                && t.initial.is_none() => {}
        other => problems.push(format!("the first variable is not the independent `time`: {other:?}")),
    }
    // The Float64 elements in document order, `time` first, as the unit list has them.
    let mut float_units = units.iter();
    if !matches!(float_units.next(), Some((None, None))) {
        problems.push("`time` carries a unit".to_string());
    }
    for (ours, theirs) in md.variables.iter().zip(variables.iter().skip(1)) {
        let mut differs = |what: &str| problems.push(format!("{}: {what} differs", ours.name));
        let abstract_var: &dyn AbstractVariableTrait = match theirs {
            Variable::Float64(v) => v,
            Variable::Int32(v) => v,
            Variable::Boolean(v) => v,
            _ => {
                differs("type");
                continue;
            }
        };
        if ours.name != abstract_var.name() {
            differs("name");
        }
        if ours.value_reference != abstract_var.value_reference() {
            differs("value reference");
        }
        let description = (!ours.description.is_empty()).then_some(ours.description.as_str());
        if description != abstract_var.description() {
            differs("description");
        }
        if ours.causality.as_str() != abstract_var.causality().to_string() {
            differs("causality");
        }
        if ours.variability.as_str() != abstract_var.variability().to_string() {
            differs("variability");
        }
        let initial = |i: Option<fmi3::Initial>| i.map(|i| i.to_string());
        let written_initial = ours.initial.map(|i| i.as_str().to_string());
        let type_matches = match (&ours.value_type, theirs) {
            (
                VariableType::Real {
                    unit,
                    display_unit,
                    min,
                    max,
                    start,
                },
                Variable::Float64(v),
            ) => {
                let read_units = float_units.next().cloned().unwrap_or_default();
                let bits = |x: &Option<f64>| x.map(f64::to_bits);
                let units_match = (unit.map(str::to_string), display_unit.map(str::to_string)) == read_units;
                if !units_match {
                    differs("unit or displayUnit");
                }
                initial(v.initial) == written_initial
                    && bits(min) == bits(&v.min)
                    && bits(max) == bits(&v.max)
                    && start.map(|s| vec![s.to_bits()])
                        == v.start.as_ref().map(|s| s.iter().map(|x| x.to_bits()).collect())
            }
            (VariableType::Integer { min, max, start }, Variable::Int32(v)) => {
                initial(v.initial) == written_initial
                    && *min == v.min
                    && *max == v.max
                    && start.map(|s| vec![s]) == v.start.as_ref().map(|s| s.to_vec())
            }
            (VariableType::Boolean { start }, Variable::Boolean(v)) => {
                initial(v.initial) == written_initial && start.map(|s| vec![s]) == v.start.as_ref().map(|s| s.to_vec())
            }
            _ => false,
        };
        if !type_matches {
            differs("type, initial, range or start value");
        }
    }
    if float_units.next().is_some() {
        problems.push("more Float64 elements than Real variables".to_string());
    }
}

/// The value references of `names` in `md`, ascending, as the FMI 3.0 writer lists them.
fn references(md: &ModelDescription, names: &[String]) -> Vec<u32> {
    let mut refs: Vec<u32> = names
        .iter()
        .filter_map(|n| md.variable(n))
        .map(|v| v.value_reference)
        .collect();
    refs.sort_unstable();
    refs.dedup();
    refs
}

fn compare_structure(md: &ModelDescription, parsed: &Fmi3ModelDescription, problems: &mut Vec<String>) {
    let structure = &parsed.model_structure;
    // The kind of each reference of `deps` as the table gives it (the most general one for
    // a known named twice), in the order of `references`.
    let kinds_of = |v: &ScalarVariable, deps: &[String], initial: bool| -> Vec<String> {
        references(md, deps)
            .into_iter()
            .map(|r| {
                let kind = v
                    .dependencies
                    .iter()
                    .zip(&v.dependency_kinds)
                    .filter(|(d, _)| !initial && md.variable(d).map(|x| x.value_reference) == Some(r))
                    .map(|(_, k)| *k)
                    .max()
                    .unwrap_or(model_description::DependencyKind::Dependent);
                kind.as_str().to_string()
            })
            .collect()
    };
    let compare = |kind: &str,
                   expected: Vec<(&ScalarVariable, &[String])>,
                   read: Vec<&fmi3::Fmi3Unknown>,
                   problems: &mut Vec<String>| {
        if expected.len() != read.len() {
            problems.push(format!("{} {kind} read back, {} expected", read.len(), expected.len()));
        }
        for ((v, deps), unknown) in expected.into_iter().zip(read) {
            if unknown.value_reference != v.value_reference {
                problems.push(format!(
                    "{kind} {}: value reference {}",
                    v.name, unknown.value_reference
                ));
                continue;
            }
            let expected_refs = references(md, deps);
            // Always explicit: a missing attribute would mean "depends on every known".
            match &unknown.dependencies {
                Some(list) if list.0 == expected_refs => {}
                other => problems.push(format!("{kind} {}: dependencies {other:?}", v.name)),
            }
            let expected_kinds = kinds_of(v, deps, kind == "InitialUnknown");
            let kinds_ok = match &unknown.dependencies_kind {
                None => expected_refs.is_empty(),
                Some(kinds) => {
                    let read: Vec<String> = kinds.0.iter().map(|k| format!("{k:?}").to_lowercase()).collect();
                    read == expected_kinds
                }
            };
            if !kinds_ok {
                problems.push(format!(
                    "{kind} {}: dependenciesKind {:?}",
                    v.name, unknown.dependencies_kind
                ));
            }
        }
    };
    let outputs = md
        .variables
        .iter()
        .filter(|v| v.causality == Causality::Output)
        .map(|v| (v, v.dependencies.as_slice()))
        .collect();
    compare("Output", outputs, structure.outputs().collect(), problems);
    let derivatives = md
        .variables
        .iter()
        .filter(|v| v.derivative.is_some())
        .map(|v| (v, v.dependencies.as_slice()))
        .collect();
    compare(
        "ContinuousStateDerivative",
        derivatives,
        structure.continuous_state_derivatives().collect(),
        problems,
    );
    // The FMI 3.0 rule, independently of the writer: outputs that are not exact,
    // calculated parameters, and continuous states and their derivatives that are not exact.
    let is_state = |name: &str| md.variables.iter().any(|v| v.derivative.as_deref() == Some(name));
    let initial_unknowns = md
        .variables
        .iter()
        .filter(|v| {
            let not_exact = effective_initial(v) != Some(Initial::Exact);
            match v.causality {
                Causality::Output => not_exact,
                Causality::CalculatedParameter => true,
                _ => not_exact && (v.derivative.is_some() || is_state(&v.name)),
            }
        })
        .map(|v| (v, v.initial_dependencies.as_slice()))
        .collect();
    compare(
        "InitialUnknown",
        initial_unknowns,
        structure.initial_unknowns().collect(),
        problems,
    );
    let others = structure.clocked_states().count() + structure.event_indicators().count();
    if others > 0 {
        problems.push(format!("{others} clocked states or event indicators in ModelStructure"));
    }
}

fn compare_terminals(md: &ModelDescription, parsed: &Fmi3ModelDescription, problems: &mut Vec<String>) {
    let xml = match md.to_terminals_and_icons_xml() {
        Ok(xml) => xml,
        Err(e) => return problems.push(format!("terminalsAndIcons.xml does not render: {e}")),
    };
    let read: Fmi3TerminalsAndIcons = match fmi_schema::deserialize(&xml) {
        Ok(t) => t,
        Err(e) => return problems.push(format!("fmi-schema cannot read terminalsAndIcons.xml: {e}")),
    };
    if read.fmi_version != FmiVersion::Fmi3.as_str() {
        problems.push(format!("terminalsAndIcons fmiVersion {}", read.fmi_version));
    }
    let terminals = read
        .terminals
        .as_ref()
        .map(|t| t.terminals.as_slice())
        .unwrap_or_default();
    if terminals.len() != md.terminals.len() {
        problems.push(format!(
            "{} terminals read back, {} declared",
            terminals.len(),
            md.terminals.len()
        ));
    }
    for (ours, theirs) in md.terminals.iter().zip(terminals) {
        let same = theirs.name == ours.name
            && theirs.matching_rule == ours.matching_rule.as_str()
            && theirs.terminal_kind.is_none()
            && theirs.description.as_deref() == (!ours.description.is_empty()).then_some(ours.description.as_str())
            && theirs.terminals.is_empty()
            && theirs.terminal_stream_member_variables.is_empty()
            && theirs.terminal_member_variables.len() == ours.members.len()
            && ours
                .members
                .iter()
                .zip(&theirs.terminal_member_variables)
                .all(|(o, t)| {
                    t.variable_name == o.variable_name
                        && t.member_name.as_deref() == Some(o.member_name.as_str())
                        && t.variable_kind == "signal"
                });
        if !same {
            problems.push(format!("terminal {}: read back as {theirs:?}", ours.name));
        }
        if let Err(e) = theirs.validate_matching_rule() {
            problems.push(format!("terminal {}: {e}", ours.name));
        }
    }
    // fmi-schema's own resolution: every member names a variable of the parsed XML.
    if let Err(e) = fmi3::resolve_terminals(&read, parsed) {
        problems.push(format!("terminals do not resolve against modelDescription.xml: {e:?}"));
    }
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

#[cfg(test)]
mod tests {
    use super::take_unit_attributes;

    #[test]
    fn unit_attributes_come_off_float64_tags_only() {
        let xml = r#"<ModelVariables>
  <Float64 name="time" valueReference="0" causality="independent"/>
  <Float64 name="x" valueReference="1" description="a &quot;unit=&quot; in text" unit="m" displayUnit="mm" start="0"/>
  <Int32 name="unit" valueReference="2"/>
  <Float64 name="v" valueReference="3" unit="m/s"/>
</ModelVariables>"#;
        let (rest, units) = take_unit_attributes(xml).unwrap();
        assert_eq!(
            units,
            [
                (None, None),
                (Some("m".into()), Some("mm".into())),
                (Some("m/s".into()), None)
            ]
        );
        assert!(!rest.contains(" unit=") && !rest.contains("displayUnit"), "{rest}");
        assert!(
            rest.contains(r#"description="a &quot;unit=&quot; in text" start="0"/>"#),
            "{rest}"
        );
        assert!(rest.contains(r#"<Int32 name="unit" valueReference="2"/>"#), "{rest}");
    }
}
