//! The FMI 3.0 writers: modelDescription.xml in the element order of
//! fmi3ModelDescription.xsd, and terminalsAndIcons.xml (fmi3TerminalsAndIcons.xsd).
//! What is the same in FMI 2.0 comes from [`crate::xml`].

use crate::xml::{
    document, empty, end, finish, flag, start, type_attributes, write_default_experiment, write_log_categories,
    write_unit_definitions, Attrs, XmlWriter,
};
use crate::{Causality, DescriptionError, FmiVersion, ModelDescription, TIME_VALUE_REFERENCE};

pub(crate) fn write(md: &ModelDescription, token: &str) -> Result<String, DescriptionError> {
    let mut w = document()?;
    // No generationDateAndTime: the FMI 2.0 description has none either, and a date would
    // change the instantiation token of every rebuild.
    start(
        &mut w,
        "fmiModelDescription",
        &[
            ("fmiVersion", FmiVersion::Fmi3.as_str()),
            ("modelName", &md.model_name),
            ("instantiationToken", token),
            ("description", &md.description),
            ("author", &md.author),
            ("version", &md.version),
            ("generationTool", &md.generation_tool),
            ("variableNamingConvention", "structured"),
        ],
    )?;

    if let Some(me) = md.model_exchange.as_ref().filter(|me| me.in_fmi3) {
        empty(
            &mut w,
            "ModelExchange",
            &[
                ("modelIdentifier", &md.model_identifier),
                ("needsExecutionTool", "false"),
                (
                    "canBeInstantiatedOnlyOncePerProcess",
                    flag(me.can_be_instantiated_only_once_per_process),
                ),
                ("canGetAndSetFMUState", flag(me.can_get_and_set_fmu_state)),
                ("canSerializeFMUState", flag(me.can_serialize_fmu_state)),
                (
                    "providesDirectionalDerivatives",
                    flag(me.provides_directional_derivative),
                ),
                ("providesAdjointDerivatives", flag(me.provides_adjoint_derivatives)),
                (
                    "needsCompletedIntegratorStep",
                    flag(!me.completed_integrator_step_not_needed),
                ),
            ],
        )?;
    }

    let cs = &md.capabilities;
    let order = cs.max_output_derivative_order.to_string();
    // fixedInternalStepSize is left out on purpose. Both models do integrate with an
    // internal step, but it is a parameter the master may set before initialization
    // (solver.step of the plant, controller.step of the controller), and each
    // communication step ends with a shorter substep so that it ends exactly at t + h. A
    // constant attribute would state a step the FMU does not necessarily take.
    empty(
        &mut w,
        "CoSimulation",
        &[
            ("modelIdentifier", &md.model_identifier),
            ("needsExecutionTool", "false"),
            (
                "canBeInstantiatedOnlyOncePerProcess",
                flag(cs.can_be_instantiated_only_once_per_process),
            ),
            ("canGetAndSetFMUState", flag(cs.can_get_and_set_fmu_state)),
            ("canSerializeFMUState", flag(cs.can_serialize_fmu_state)),
            (
                "providesDirectionalDerivatives",
                flag(cs.provides_directional_derivative),
            ),
            ("providesAdjointDerivatives", flag(cs.provides_adjoint_derivatives)),
            (
                "canHandleVariableCommunicationStepSize",
                flag(cs.can_handle_variable_communication_step_size),
            ),
            ("maxOutputDerivativeOrder", &order),
            ("providesIntermediateUpdate", flag(cs.provides_intermediate_update)),
            ("mightReturnEarlyFromDoStep", flag(cs.might_return_early_from_do_step)),
            (
                "canReturnEarlyAfterIntermediateUpdate",
                flag(cs.can_return_early_after_intermediate_update),
            ),
            ("hasEventMode", flag(cs.has_event_mode)),
        ],
    )?;

    // Units and display units are attributes of each Float64, so no TypeDefinitions.
    write_unit_definitions(&mut w, md, FmiVersion::Fmi3)?;
    write_log_categories(&mut w, FmiVersion::Fmi3)?;
    write_default_experiment(&mut w, md)?;

    start(&mut w, "ModelVariables", &[])?;
    // FMI 3.0 requires exactly one independent variable; the runtime answers
    // fmi3GetFloat64 for its value reference with the current time.
    let time_vr = TIME_VALUE_REFERENCE.to_string();
    empty(
        &mut w,
        "Float64",
        &[
            ("name", "time"),
            ("valueReference", &time_vr),
            ("description", "Simulation time"),
            ("causality", Causality::Independent.as_str()),
            ("variability", "continuous"),
        ],
    )?;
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
        // start, min, max, unit and displayUnit are attributes of the variable in FMI 3.0,
        // and so is `derivative`, the value reference of the state.
        type_attributes(&v.value_type, &mut attrs);
        if let Some(x) = v.derivative.as_deref().and_then(|x| md.variable(x)) {
            attrs.push("derivative", x.value_reference.to_string());
        }
        empty(&mut w, v.value_type.fmi3_type_name(), &attrs.pairs())?;
    }
    end(&mut w, "ModelVariables")?;

    // Dependencies are value references in FMI 3.0. The attribute is always written:
    // leaving it out would mean "depends on every known", while an empty list says
    // "none". The kind is `dependent`, the general one, since the table records only
    // whether a dependency exists.
    let dependency_attrs = |deps: &[String], kinds: &[crate::DependencyKind], attrs: &mut Attrs| {
        let mut refs: Vec<(u32, crate::DependencyKind)> = deps
            .iter()
            .enumerate()
            .filter_map(|(k, d)| {
                let kind = kinds.get(k).copied().unwrap_or(crate::DependencyKind::Dependent);
                md.variable(d).map(|d| (d.value_reference, kind))
            })
            .collect();
        // A known named twice keeps its most general kind.
        refs.sort_unstable_by(|a, b| a.0.cmp(&b.0).then(b.1.cmp(&a.1)));
        refs.dedup_by_key(|r| r.0);
        let list: Vec<String> = refs.iter().map(|r| r.0.to_string()).collect();
        attrs.push("dependencies", list.join(" "));
        if !refs.is_empty() {
            let kinds: Vec<&str> = refs.iter().map(|r| r.1.as_str()).collect();
            attrs.push("dependenciesKind", kinds.join(" "));
        }
    };
    start(&mut w, "ModelStructure", &[])?;
    for v in md.variables.iter().filter(|v| v.causality == Causality::Output) {
        let mut attrs = Attrs::default();
        attrs.push("valueReference", v.value_reference.to_string());
        dependency_attrs(&v.dependencies, &v.dependency_kinds, &mut attrs);
        empty(&mut w, "Output", &attrs.pairs())?;
    }
    for (_, v) in md.derivatives() {
        let mut attrs = Attrs::default();
        attrs.push("valueReference", v.value_reference.to_string());
        dependency_attrs(&v.dependencies, &v.dependency_kinds, &mut attrs);
        empty(&mut w, "ContinuousStateDerivative", &attrs.pairs())?;
    }
    // Outputs with initial approx or calculated and calculated parameters, and with Model
    // Exchange the states and derivatives that are not exact.
    for (_, v) in md.initial_unknowns() {
        let mut attrs = Attrs::default();
        attrs.push("valueReference", v.value_reference.to_string());
        dependency_attrs(&v.initial_dependencies, &[], &mut attrs);
        empty(&mut w, "InitialUnknown", &attrs.pairs())?;
    }
    end(&mut w, "ModelStructure")?;
    end(&mut w, "fmiModelDescription")?;
    finish(w)
}

/// terminalsAndIcons.xml. Without terminals the document has no `Terminals` element
/// (the XSD wants at least one Terminal inside it).
pub(crate) fn write_terminals_and_icons(md: &ModelDescription) -> Result<String, DescriptionError> {
    let mut w = document()?;
    start(
        &mut w,
        "fmiTerminalsAndIcons",
        &[("fmiVersion", FmiVersion::Fmi3.as_str())],
    )?;
    if !md.terminals.is_empty() {
        start(&mut w, "Terminals", &[])?;
        for t in &md.terminals {
            write_terminal(&mut w, t)?;
        }
        end(&mut w, "Terminals")?;
    }
    end(&mut w, "fmiTerminalsAndIcons")?;
    finish(w)
}

fn write_terminal(w: &mut XmlWriter, t: &crate::Terminal) -> Result<(), DescriptionError> {
    let mut attrs = Attrs::default();
    attrs.push("name", t.name.as_str());
    attrs.push("matchingRule", t.matching_rule.as_str());
    if !t.description.is_empty() {
        attrs.push("description", t.description.as_str());
    }
    start(w, "Terminal", &attrs.pairs())?;
    for m in &t.members {
        empty(
            w,
            "TerminalMemberVariable",
            &[
                ("variableName", &m.variable_name),
                ("memberName", &m.member_name),
                ("variableKind", "signal"),
            ],
        )?;
    }
    end(w, "Terminal")
}

#[cfg(test)]
mod tests {
    use crate::tests::{real, sample};
    use crate::{Causality, DescriptionError, Terminal, Variability};
    use quick_xml::events::Event;
    use quick_xml::Reader;

    /// The element names directly inside the first `parent`, in document order.
    fn children(xml: &str, parent: &str) -> Vec<String> {
        let mut reader = Reader::from_str(xml);
        let mut depth_in_parent: Option<usize> = None;
        let mut names = Vec::new();
        loop {
            match reader.read_event().expect("well-formed XML") {
                Event::Start(e) => {
                    let name = String::from_utf8_lossy(e.name().as_ref()).into_owned();
                    match depth_in_parent {
                        Some(0) => {
                            names.push(name);
                            depth_in_parent = Some(1);
                        }
                        Some(d) => depth_in_parent = Some(d + 1),
                        None if name == parent => depth_in_parent = Some(0),
                        None => {}
                    }
                }
                Event::Empty(e) if depth_in_parent == Some(0) => {
                    names.push(String::from_utf8_lossy(e.name().as_ref()).into_owned());
                }
                Event::End(_) => match depth_in_parent {
                    Some(0) => return names,
                    Some(d) => depth_in_parent = Some(d - 1),
                    None => {}
                },
                Event::Eof => return names,
                _ => {}
            }
        }
    }

    /// Whether `names` is in the order `schema` lists them, each name repeated or skipped.
    fn in_schema_order(names: &[String], schema: &[&str]) -> bool {
        let positions: Option<Vec<usize>> = names.iter().map(|n| schema.iter().position(|s| s == n)).collect();
        positions.is_some_and(|p| p.windows(2).all(|w| w[0] <= w[1]))
    }

    #[test]
    fn elements_follow_the_fmi3_xsd_order() {
        let xml = sample().to_xml_fmi3().expect("valid description");
        // The sequence of fmi3ModelDescription and of its ModelStructure.
        let top = [
            "ModelExchange",
            "CoSimulation",
            "ScheduledExecution",
            "UnitDefinitions",
            "TypeDefinitions",
            "LogCategories",
            "DefaultExperiment",
            "ModelVariables",
            "ModelStructure",
            "Annotations",
        ];
        let structure = [
            "Output",
            "ContinuousStateDerivative",
            "ClockedState",
            "InitialUnknown",
            "EventIndicator",
        ];
        let root = children(&xml, "fmiModelDescription");
        assert_eq!(
            root,
            [
                "CoSimulation",
                "UnitDefinitions",
                "LogCategories",
                "DefaultExperiment",
                "ModelVariables",
                "ModelStructure"
            ],
            "{xml}"
        );
        assert!(in_schema_order(&root, &top));
        let unknowns = children(&xml, "ModelStructure");
        assert_eq!(unknowns.len(), 6, "{xml}");
        assert!(in_schema_order(&unknowns, &structure), "{unknowns:?}");
        assert_eq!(
            children(&xml, "ModelVariables"),
            ["Float64", "Float64", "Float64", "Float64", "Int32", "Boolean", "Float64"]
        );
        assert_eq!(children(&xml, "Unit"), ["BaseUnit", "DisplayUnit"]);
        // Not a fixed step: the internal steps are parameters.
        assert!(!xml.contains("fixedInternalStepSize"), "{xml}");
        assert!(!xml.contains("generationDateAndTime"), "{xml}");
        assert!(
            xml.contains(r#"<fmiModelDescription fmiVersion="3.0" modelName="Sample" instantiationToken="{"#),
            "{xml}"
        );
        assert!(xml.contains(r#"variableNamingConvention="structured">"#), "{xml}");
    }

    #[test]
    fn variables_carry_their_attributes_and_time_comes_first() {
        let xml = sample().to_xml_fmi3().unwrap();
        for line in [
            r#"<Float64 name="time" valueReference="0" description="Simulation time" causality="independent" variability="continuous"/>"#,
            r#"<Float64 name="u[1]" valueReference="1" causality="input" variability="continuous" unit="m" displayUnit="mm" start="0"/>"#,
            r#"<Float64 name="y" valueReference="3" causality="output" variability="continuous" unit="m" displayUnit="mm"/>"#,
            r#"<Int32 name="mode" valueReference="4" description="0 off, 1 on" causality="parameter" variability="fixed" min="0" max="1" start="1"/>"#,
            r#"<Boolean name="y.saturated" valueReference="5" causality="output" variability="discrete"/>"#,
            r#"<Category name="logStatusWarning" description="Messages with status fmi3Warning"/>"#,
        ] {
            assert!(xml.contains(line), "{line} missing in\n{xml}");
        }
        assert!(xml.find("name=\"time\"") < xml.find("name=\"u[1]\""));
    }

    #[test]
    fn dependencies_are_value_references_and_always_explicit() {
        let xml = sample().to_xml_fmi3().unwrap();
        for line in [
            r#"<Output valueReference="3" dependencies=""/>"#,
            r#"<Output valueReference="5" dependencies=""/>"#,
            r#"<Output valueReference="6" dependencies="1" dependenciesKind="dependent"/>"#,
            r#"<InitialUnknown valueReference="3" dependencies=""/>"#,
            r#"<InitialUnknown valueReference="5" dependencies="2" dependenciesKind="dependent"/>"#,
            r#"<InitialUnknown valueReference="6" dependencies="1 2" dependenciesKind="dependent dependent"/>"#,
        ] {
            assert!(xml.contains(line), "{line} missing in\n{xml}");
        }
        // The parameter and the input are knowns, not unknowns.
        assert!(!xml.contains(r#"<InitialUnknown valueReference="1""#));
        assert!(!xml.contains(r#"<InitialUnknown valueReference="2""#));
    }

    #[test]
    fn token_is_stable_and_changes_with_any_variable() {
        let a = sample();
        let token = a.instantiation_token().unwrap();
        assert_eq!(token, sample().instantiation_token().unwrap());
        assert_eq!(token.len(), 38);
        assert!(token.starts_with('{') && token.ends_with('}'));
        let groups: Vec<usize> = token[1..37].split('-').map(str::len).collect();
        assert_eq!(groups, [8, 4, 4, 4, 12]);
        assert_ne!(token, a.guid().unwrap(), "the FMI 2.0 and 3.0 documents differ");
        assert!(a
            .to_xml_fmi3()
            .unwrap()
            .contains(&format!(r#"instantiationToken="{token}""#)));

        let changes: [fn(&mut crate::ModelDescription); 4] = [
            |d| d.variables[1].value_reference = 7,
            |d| d.variables[2].name = "z".into(),
            |d| d.variables[3].description = "0 off, 1 on, 2 auto".into(),
            |d| {
                d.variables
                    .push(real("w", 8, Causality::Output, Variability::Discrete, None))
            },
        ];
        for change in changes {
            let mut b = sample();
            change(&mut b);
            assert_ne!(b.instantiation_token().unwrap(), token);
        }
        // Terminals live in their own file, which the token does not cover.
        let mut b = sample();
        b.terminals.clear();
        assert_eq!(b.instantiation_token().unwrap(), token);
    }

    #[test]
    fn fmi3_rules_refuse_a_second_time_and_terminals_that_name_no_signal() {
        let mut d = sample();
        d.variables[2].name = "time".into();
        assert!(d.check().is_ok(), "a legal FMI 2.0 name");
        assert!(matches!(d.check_fmi3(), Err(DescriptionError::InvalidVariable { .. })));

        let terminal = |members: &[&str]| Terminal::plug("t", "", members.iter().copied());
        for (members, what) in [
            (&["u[1]", "nope"][..], "unknown variable"),
            (&["u[1]", "p.gain"][..], "a parameter is no signal"),
            (&[][..], "no members"),
        ] {
            let mut d = sample();
            d.terminals = vec![terminal(members)];
            assert!(
                matches!(d.check_fmi3(), Err(DescriptionError::InvalidTerminal { .. })),
                "{what}"
            );
            assert!(d.check().is_ok(), "terminals are FMI 3.0 only: {what}");
        }
        let mut d = sample();
        d.terminals[0].members[1].member_name = "u[1]".into();
        assert!(
            d.check_fmi3().is_err(),
            "plug members are matched by a unique member name"
        );
        let mut d = sample();
        d.terminals.push(d.terminals[0].clone());
        assert!(d.check_fmi3().is_err(), "terminal name used twice");
    }

    #[test]
    fn terminals_and_icons_lists_each_member_as_a_signal() {
        let xml = sample().to_terminals_and_icons_xml().unwrap();
        let expected = r#"<?xml version="1.0" encoding="UTF-8"?>
<fmiTerminalsAndIcons fmiVersion="3.0">
  <Terminals>
    <Terminal name="signals" matchingRule="plug" description="test terminal">
      <TerminalMemberVariable variableName="u[1]" memberName="u[1]" variableKind="signal"/>
      <TerminalMemberVariable variableName="y" memberName="y" variableKind="signal"/>
    </Terminal>
  </Terminals>
</fmiTerminalsAndIcons>"#;
        assert_eq!(xml, expected);
        let mut d = sample();
        d.terminals.clear();
        let xml = d.to_terminals_and_icons_xml().unwrap();
        assert!(!xml.contains("<Terminals"), "no empty Terminals element: {xml}");
    }
}
