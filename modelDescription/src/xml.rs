//! The XML writer. Element order follows fmiModelDescription.xsd of FMI 2.0.

use crate::{effective_initial, Causality, DescriptionError, ModelDescription, VariableType, STANDARD_LOG_CATEGORIES};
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

fn flag(b: bool) -> &'static str {
    if b {
        "true"
    } else {
        "false"
    }
}

type XmlWriter = Writer<Cursor<Vec<u8>>>;

fn start(w: &mut XmlWriter, tag: &str, attrs: &[(&str, &str)]) -> Result<(), DescriptionError> {
    let mut el = BytesStart::new(tag);
    for (k, v) in attrs {
        el.push_attribute((*k, *v));
    }
    w.write_event(Event::Start(el))?;
    Ok(())
}

fn empty(w: &mut XmlWriter, tag: &str, attrs: &[(&str, &str)]) -> Result<(), DescriptionError> {
    let mut el = BytesStart::new(tag);
    for (k, v) in attrs {
        el.push_attribute((*k, *v));
    }
    w.write_event(Event::Empty(el))?;
    Ok(())
}

fn end(w: &mut XmlWriter, tag: &str) -> Result<(), DescriptionError> {
    w.write_event(Event::End(BytesEnd::new(tag)))?;
    Ok(())
}

pub(crate) fn write(md: &ModelDescription, guid: &str) -> Result<String, DescriptionError> {
    let mut w = Writer::new_with_indent(Cursor::new(Vec::new()), b' ', 2);
    w.write_event(Event::Decl(BytesDecl::new("1.0", Some("UTF-8"), None)))?;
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

    let units = md.used_units();
    if !units.is_empty() {
        start(&mut w, "UnitDefinitions", &[])?;
        for unit in units {
            let has_children = unit.base.is_some() || !unit.display_units.is_empty();
            if !has_children {
                empty(&mut w, "Unit", &[("name", unit.name)])?;
                continue;
            }
            start(&mut w, "Unit", &[("name", unit.name)])?;
            if let Some(b) = unit.base {
                let mut attrs: Vec<(&str, String)> = Vec::new();
                for (k, e) in [("kg", b.kg), ("m", b.m), ("s", b.s), ("rad", b.rad)] {
                    if e != 0 {
                        attrs.push((k, e.to_string()));
                    }
                }
                let borrowed: Vec<(&str, &str)> = attrs.iter().map(|(k, v)| (*k, v.as_str())).collect();
                empty(&mut w, "BaseUnit", &borrowed)?;
            }
            for du in unit.display_units {
                let factor = format_real(du.factor);
                empty(&mut w, "DisplayUnit", &[("name", du.name), ("factor", &factor)])?;
            }
            end(&mut w, "Unit")?;
        }
        end(&mut w, "UnitDefinitions")?;
    }

    start(&mut w, "LogCategories", &[])?;
    for (name, description) in STANDARD_LOG_CATEGORIES {
        empty(&mut w, "Category", &[("name", name), ("description", description)])?;
    }
    end(&mut w, "LogCategories")?;

    let de = &md.default_experiment;
    empty(
        &mut w,
        "DefaultExperiment",
        &[
            ("startTime", &format_real(de.start_time)),
            ("stopTime", &format_real(de.stop_time)),
            ("stepSize", &format_real(de.step_size)),
        ],
    )?;

    start(&mut w, "ModelVariables", &[])?;
    for v in &md.variables {
        let vr = v.value_reference.to_string();
        let mut attrs: Vec<(&str, String)> = vec![("name", v.name.clone()), ("valueReference", vr)];
        if !v.description.is_empty() {
            attrs.push(("description", v.description.clone()));
        }
        attrs.push(("causality", v.causality.as_str().to_string()));
        attrs.push(("variability", v.variability.as_str().to_string()));
        if let Some(initial) = v.initial {
            attrs.push(("initial", initial.as_str().to_string()));
        }
        let borrowed: Vec<(&str, &str)> = attrs.iter().map(|(k, s)| (*k, s.as_str())).collect();
        start(&mut w, "ScalarVariable", &borrowed)?;
        let mut type_attrs: Vec<(&str, String)> = Vec::new();
        match &v.value_type {
            VariableType::Real {
                unit,
                display_unit,
                min,
                max,
                start,
            } => {
                if let Some(u) = unit {
                    type_attrs.push(("unit", u.to_string()));
                }
                if let Some(d) = display_unit {
                    type_attrs.push(("displayUnit", d.to_string()));
                }
                if let Some(x) = min {
                    type_attrs.push(("min", format_real(*x)));
                }
                if let Some(x) = max {
                    type_attrs.push(("max", format_real(*x)));
                }
                if let Some(x) = start {
                    type_attrs.push(("start", format_real(*x)));
                }
            }
            VariableType::Integer { min, max, start } => {
                if let Some(x) = min {
                    type_attrs.push(("min", x.to_string()));
                }
                if let Some(x) = max {
                    type_attrs.push(("max", x.to_string()));
                }
                if let Some(x) = start {
                    type_attrs.push(("start", x.to_string()));
                }
            }
            VariableType::Boolean { start } => {
                if let Some(x) = start {
                    type_attrs.push(("start", flag(*x).to_string()));
                }
            }
        }
        let borrowed: Vec<(&str, &str)> = type_attrs.iter().map(|(k, s)| (*k, s.as_str())).collect();
        empty(&mut w, v.value_type.type_name(), &borrowed)?;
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
            let deps = dependency_list(&v.dependencies);
            empty(
                &mut w,
                "Unknown",
                &[("index", &index.to_string()), ("dependencies", &deps)],
            )?;
        }
        end(&mut w, "Outputs")?;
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

    let bytes = w.into_inner().into_inner();
    String::from_utf8(bytes).map_err(|e| DescriptionError::Io(std::io::Error::new(std::io::ErrorKind::InvalidData, e)))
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
