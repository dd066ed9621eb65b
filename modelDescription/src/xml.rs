//! The FMI 2.0 XML writer, and the pieces the FMI 3.0 writer ([`crate::xml3`]) shares
//! with it: attribute helpers, number formatting, UnitDefinitions, LogCategories and
//! DefaultExperiment, whose content is the same in both versions. Element order follows
//! fmiModelDescription.xsd of FMI 2.0.

use crate::{
    effective_initial, Causality, DescriptionError, FmiVersion, ModelDescription, VariableType, STANDARD_LOG_CATEGORIES,
};
use quick_xml::events::{BytesDecl, BytesEnd, BytesStart, Event};
use quick_xml::Writer;
use std::io::Cursor;

/// Shortest text that reads back to the same f64 and stays short for tiny or huge values.
pub(crate) fn format_real(x: f64) -> String {
    let magnitude = x.abs();
    if x == 0.0 {
        "0".to_string()
    } else if (1e-4..1e15).contains(&magnitude) {
        format!("{x}")
    } else {
        format!("{x:e}")
    }
}

pub(crate) fn flag(b: bool) -> &'static str {
    if b {
        "true"
    } else {
        "false"
    }
}

pub(crate) type XmlWriter = Writer<Cursor<Vec<u8>>>;

/// An owned attribute list, for elements whose attributes depend on the variable.
#[derive(Default)]
pub(crate) struct Attrs(Vec<(&'static str, String)>);

impl Attrs {
    pub(crate) fn push(&mut self, key: &'static str, value: impl Into<String>) {
        self.0.push((key, value.into()));
    }

    pub(crate) fn pairs(&self) -> Vec<(&str, &str)> {
        self.0.iter().map(|(k, v)| (*k, v.as_str())).collect()
    }
}

/// A writer that has emitted the XML declaration.
pub(crate) fn document() -> Result<XmlWriter, DescriptionError> {
    let mut w = Writer::new_with_indent(Cursor::new(Vec::new()), b' ', 2);
    w.write_event(Event::Decl(BytesDecl::new("1.0", Some("UTF-8"), None)))?;
    Ok(w)
}

pub(crate) fn finish(w: XmlWriter) -> Result<String, DescriptionError> {
    let bytes = w.into_inner().into_inner();
    String::from_utf8(bytes).map_err(|e| DescriptionError::Io(std::io::Error::new(std::io::ErrorKind::InvalidData, e)))
}

pub(crate) fn start(w: &mut XmlWriter, tag: &str, attrs: &[(&str, &str)]) -> Result<(), DescriptionError> {
    let mut el = BytesStart::new(tag);
    for (k, v) in attrs {
        el.push_attribute((*k, *v));
    }
    w.write_event(Event::Start(el))?;
    Ok(())
}

pub(crate) fn empty(w: &mut XmlWriter, tag: &str, attrs: &[(&str, &str)]) -> Result<(), DescriptionError> {
    let mut el = BytesStart::new(tag);
    for (k, v) in attrs {
        el.push_attribute((*k, *v));
    }
    w.write_event(Event::Empty(el))?;
    Ok(())
}

pub(crate) fn end(w: &mut XmlWriter, tag: &str) -> Result<(), DescriptionError> {
    w.write_event(Event::End(BytesEnd::new(tag)))?;
    Ok(())
}

/// The type-specific attributes of a variable in XSD order: on the `Real`, `Integer` or
/// `Boolean` child in FMI 2.0, on the `Float64`, `Int32` or `Boolean` element itself in
/// FMI 3.0, where they follow the common attributes.
pub(crate) fn type_attributes(value_type: &VariableType, attrs: &mut Attrs) {
    match value_type {
        VariableType::Real {
            unit,
            display_unit,
            min,
            max,
            start,
        } => {
            if let Some(u) = unit {
                attrs.push("unit", *u);
            }
            if let Some(d) = display_unit {
                attrs.push("displayUnit", *d);
            }
            if let Some(x) = min {
                attrs.push("min", format_real(*x));
            }
            if let Some(x) = max {
                attrs.push("max", format_real(*x));
            }
            if let Some(x) = start {
                attrs.push("start", format_real(*x));
            }
        }
        VariableType::Integer { min, max, start } => {
            if let Some(x) = min {
                attrs.push("min", x.to_string());
            }
            if let Some(x) = max {
                attrs.push("max", x.to_string());
            }
            if let Some(x) = start {
                attrs.push("start", x.to_string());
            }
        }
        VariableType::Boolean { start } => {
            if let Some(x) = start {
                attrs.push("start", flag(*x));
            }
        }
    }
}

/// UnitDefinitions: the same elements in both versions (FMI 3.0 only adds `inverse` to
/// DisplayUnit, which is written where it is true and only for FMI 3.0). Never empty.
pub(crate) fn write_unit_definitions(
    w: &mut XmlWriter,
    md: &ModelDescription,
    version: FmiVersion,
) -> Result<(), DescriptionError> {
    let units = md.used_units();
    if units.is_empty() {
        return Ok(());
    }
    start(w, "UnitDefinitions", &[])?;
    for unit in units {
        let has_children = unit.base.is_some() || !unit.display_units.is_empty();
        if !has_children {
            empty(w, "Unit", &[("name", unit.name)])?;
            continue;
        }
        start(w, "Unit", &[("name", unit.name)])?;
        if let Some(b) = unit.base {
            let mut attrs = Attrs::default();
            for (k, e) in [("kg", b.kg), ("m", b.m), ("s", b.s), ("rad", b.rad)] {
                if e != 0 {
                    attrs.push(k, e.to_string());
                }
            }
            empty(w, "BaseUnit", &attrs.pairs())?;
        }
        for du in unit.display_units {
            let mut attrs = Attrs::default();
            attrs.push("name", du.name);
            attrs.push("factor", format_real(du.factor));
            if du.offset != 0.0 {
                attrs.push("offset", format_real(du.offset));
            }
            if du.inverse && version == FmiVersion::Fmi3 {
                attrs.push("inverse", "true");
            }
            empty(w, "DisplayUnit", &attrs.pairs())?;
        }
        end(w, "Unit")?;
    }
    end(w, "UnitDefinitions")
}

/// LogCategories: the same categories in both versions; the descriptions name the status
/// of the version (fmi2Warning or fmi3Warning).
pub(crate) fn write_log_categories(w: &mut XmlWriter, version: FmiVersion) -> Result<(), DescriptionError> {
    start(w, "LogCategories", &[])?;
    for (name, description) in STANDARD_LOG_CATEGORIES {
        let description = match version {
            FmiVersion::Fmi2 => description.to_string(),
            FmiVersion::Fmi3 => description.replace("fmi2", "fmi3"),
        };
        empty(w, "Category", &[("name", name), ("description", &description)])?;
    }
    end(w, "LogCategories")
}

pub(crate) fn write_default_experiment(w: &mut XmlWriter, md: &ModelDescription) -> Result<(), DescriptionError> {
    let de = &md.default_experiment;
    empty(
        w,
        "DefaultExperiment",
        &[
            ("startTime", &format_real(de.start_time)),
            ("stopTime", &format_real(de.stop_time)),
            ("stepSize", &format_real(de.step_size)),
        ],
    )
}

pub(crate) fn write(md: &ModelDescription, guid: &str) -> Result<String, DescriptionError> {
    let mut w = document()?;
    start(
        &mut w,
        "fmiModelDescription",
        &[
            ("fmiVersion", "2.0"),
            ("modelName", &md.model_name),
            ("guid", guid),
            ("description", &md.description),
            ("author", &md.author),
            ("version", &md.version),
            ("generationTool", &md.generation_tool),
            ("variableNamingConvention", "structured"),
            ("numberOfEventIndicators", "0"),
        ],
    )?;

    if let Some(me) = &md.model_exchange {
        empty(
            &mut w,
            "ModelExchange",
            &[
                ("modelIdentifier", &md.model_identifier),
                ("needsExecutionTool", "false"),
                (
                    "completedIntegratorStepNotNeeded",
                    flag(me.completed_integrator_step_not_needed),
                ),
                (
                    "canBeInstantiatedOnlyOncePerProcess",
                    flag(me.can_be_instantiated_only_once_per_process),
                ),
                (
                    "canNotUseMemoryManagementFunctions",
                    flag(me.can_not_use_memory_management_functions),
                ),
                ("canGetAndSetFMUstate", flag(me.can_get_and_set_fmu_state)),
                ("canSerializeFMUstate", flag(me.can_serialize_fmu_state)),
                (
                    "providesDirectionalDerivative",
                    flag(me.provides_directional_derivative),
                ),
            ],
        )?;
    }

    let cs = &md.capabilities;
    let order = cs.max_output_derivative_order.to_string();
    empty(
        &mut w,
        "CoSimulation",
        &[
            ("modelIdentifier", &md.model_identifier),
            ("needsExecutionTool", "false"),
            (
                "canHandleVariableCommunicationStepSize",
                flag(cs.can_handle_variable_communication_step_size),
            ),
            ("canInterpolateInputs", flag(cs.can_interpolate_inputs)),
            ("maxOutputDerivativeOrder", &order),
            ("canRunAsynchronuously", flag(cs.can_run_asynchronuously)),
            (
                "canBeInstantiatedOnlyOncePerProcess",
                flag(cs.can_be_instantiated_only_once_per_process),
            ),
            (
                "canNotUseMemoryManagementFunctions",
                flag(cs.can_not_use_memory_management_functions),
            ),
            ("canGetAndSetFMUstate", flag(cs.can_get_and_set_fmu_state)),
            ("canSerializeFMUstate", flag(cs.can_serialize_fmu_state)),
            (
                "providesDirectionalDerivative",
                flag(cs.provides_directional_derivative),
            ),
        ],
    )?;

    write_unit_definitions(&mut w, md, FmiVersion::Fmi2)?;
    write_log_categories(&mut w, FmiVersion::Fmi2)?;
    write_default_experiment(&mut w, md)?;

    start(&mut w, "ModelVariables", &[])?;
    for v in &md.variables {
        let mut attrs = Attrs::default();
        attrs.push("name", v.name.as_str());
        attrs.push("valueReference", v.value_reference.to_string());
        if !v.description.is_empty() {
            attrs.push("description", v.description.as_str());
        }
        attrs.push("causality", v.causality.as_str());
        attrs.push("variability", v.variability.as_str());
        if let Some(initial) = v.initial {
            attrs.push("initial", initial.as_str());
        }
        start(&mut w, "ScalarVariable", &attrs.pairs())?;
        let mut type_attrs = Attrs::default();
        type_attributes(&v.value_type, &mut type_attrs);
        // FMI 2.0 names the state of a derivative by its 1-based index.
        if let Some(index) = v.derivative.as_deref().and_then(|x| md.index_of(x)) {
            type_attrs.push("derivative", index.to_string());
        }
        empty(&mut w, v.value_type.type_name(), &type_attrs.pairs())?;
        end(&mut w, "ScalarVariable")?;
    }
    end(&mut w, "ModelVariables")?;

    start(&mut w, "ModelStructure", &[])?;
    let dependency_list = |deps: &[String]| -> String {
        deps.iter()
            .filter_map(|d| md.index_of(d))
            .map(|i| i.to_string())
            .collect::<Vec<_>>()
            .join(" ")
    };
    // An Unknown of Outputs or Derivatives: its knowns by index in ascending order (as the
    // standard asks) with their kinds, if the table gives them.
    let unknown = |w: &mut XmlWriter, index: usize, v: &crate::ScalarVariable| -> Result<(), DescriptionError> {
        let mut pairs: Vec<(usize, Option<crate::DependencyKind>)> = v
            .dependencies
            .iter()
            .enumerate()
            .filter_map(|(k, d)| md.index_of(d).map(|i| (i, v.dependency_kinds.get(k).copied())))
            .collect();
        // A known named twice keeps its most general kind.
        pairs.sort_unstable_by(|a, b| a.0.cmp(&b.0).then(b.1.cmp(&a.1)));
        pairs.dedup_by_key(|p| p.0);
        let mut attrs = Attrs::default();
        attrs.push("index", index.to_string());
        attrs.push(
            "dependencies",
            pairs.iter().map(|p| p.0.to_string()).collect::<Vec<_>>().join(" "),
        );
        if !pairs.is_empty() && !v.dependency_kinds.is_empty() {
            let kinds: Vec<&str> = pairs
                .iter()
                .map(|p| p.1.unwrap_or(crate::DependencyKind::Dependent).as_str())
                .collect();
            attrs.push("dependenciesKind", kinds.join(" "));
        }
        empty(w, "Unknown", &attrs.pairs())
    };
    let outputs: Vec<(usize, &crate::ScalarVariable)> = md
        .variables
        .iter()
        .enumerate()
        .filter(|(_, v)| v.causality == Causality::Output)
        .map(|(i, v)| (i + 1, v))
        .collect();
    if !outputs.is_empty() {
        start(&mut w, "Outputs", &[])?;
        for (index, v) in &outputs {
            unknown(&mut w, *index, v)?;
        }
        end(&mut w, "Outputs")?;
    }
    let derivatives: Vec<_> = md.derivatives().collect();
    if !derivatives.is_empty() {
        start(&mut w, "Derivatives", &[])?;
        for (index, v) in derivatives {
            unknown(&mut w, index, v)?;
        }
        end(&mut w, "Derivatives")?;
    }
    let initial_unknowns: Vec<_> = md.initial_unknowns().collect();
    if !initial_unknowns.is_empty() {
        start(&mut w, "InitialUnknowns", &[])?;
        for (index, v) in initial_unknowns {
            debug_assert!(effective_initial(v).is_some());
            let deps = dependency_list(&v.initial_dependencies);
            empty(
                &mut w,
                "Unknown",
                &[("index", &index.to_string()), ("dependencies", &deps)],
            )?;
        }
        end(&mut w, "InitialUnknowns")?;
    }
    end(&mut w, "ModelStructure")?;
    end(&mut w, "fmiModelDescription")?;
    finish(w)
}

#[cfg(test)]
mod tests {
    use super::format_real;

    #[test]
    fn reals_round_trip() {
        for x in [0.0, 1e-3, 2560e-6, 1e-12, 24000.0, -2.8, 1e20, 57.29577951308232] {
            let text = format_real(x);
            assert_eq!(text.parse::<f64>().unwrap(), x, "{text}");
        }
        assert_eq!(format_real(1e-3), "0.001");
    }
}
