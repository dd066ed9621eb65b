//! The controller's model description: read back by an independent parser, and carrying
//! the fixed interface of interface.md.

use fmi_runtime::model_description::Causality;
use fmu_controller::{ControllerFmu, ACTUATOR_TERMINAL, MEASUREMENT_TERMINAL};

#[test]
fn the_xml_reads_back_with_fmi_schema_as_the_table_wrote_it() {
    let problems = fmi_runtime::readback::check::<ControllerFmu>();
    assert!(problems.is_empty(), "{problems:#?}");
}

#[test]
fn the_fmi3_xml_and_terminals_read_back_with_fmi_schema_as_the_table_wrote_them() {
    let problems = fmi_runtime::readback::check_fmi3::<ControllerFmu>();
    assert!(problems.is_empty(), "{problems:#?}");
}

#[test]
fn value_references_are_unique_across_types_and_leave_zero_to_time() {
    let problems = fmi_runtime::conformance::value_reference_problems::<ControllerFmu>();
    assert!(problems.is_empty(), "{problems:#?}");
}

/// The measurement bus of interface.md in its order; the plant's terminal lists the same
/// members, so a plug connection pairs each plant output with the input of the same name.
fn measurement_bus() -> Vec<String> {
    let body = [
        "body.z",
        "body.vz",
        "body.pitch",
        "body.pitchRate",
        "body.roll",
        "body.rollRate",
    ];
    let deflections = (1..=4).map(|i| format!("suspension[{i}].deflection"));
    body.iter().map(|s| s.to_string()).chain(deflections).collect()
}

#[test]
fn terminals_carry_the_measurement_bus_in_and_the_actuator_forces_out() {
    let forces: Vec<String> = (1..=4).map(|i| format!("actuator[{i}].force")).collect();
    assert_eq!(
        (MEASUREMENT_TERMINAL, ACTUATOR_TERMINAL),
        ("measurements", "actuatorForces")
    );
    let problems = fmi_runtime::conformance::terminal_problems::<ControllerFmu>(&[
        (MEASUREMENT_TERMINAL, measurement_bus(), Causality::Input),
        (ACTUATOR_TERMINAL, forces, Causality::Output),
    ]);
    assert!(problems.is_empty(), "{problems:#?}");
}

fn find(name: &str) -> (Option<&'static str>, Causality, &'static str) {
    fmi_runtime::readback::declared::<ControllerFmu>(name).unwrap_or_else(|| panic!("{name} is missing"))
}

#[test]
fn carries_the_fixed_interface() {
    for i in 1..=4 {
        assert_eq!(
            find(&format!("actuator[{i}].force")),
            (Some("N"), Causality::Output, "Real")
        );
        assert_eq!(
            find(&format!("suspension[{i}].deflection")),
            (Some("m"), Causality::Input, "Real")
        );
    }
    for (name, unit) in [
        ("body.z", "m"),
        ("body.vz", "m/s"),
        ("body.pitch", "rad"),
        ("body.pitchRate", "rad/s"),
        ("body.roll", "rad"),
        ("body.rollRate", "rad/s"),
        ("reference.z", "m"),
        ("reference.vz", "m/s"),
        ("reference.az", "m/s2"),
        ("reference.pitch", "rad"),
        ("reference.rollAcc", "rad/s2"),
    ] {
        assert_eq!(find(name), (Some(unit), Causality::Input, "Real"), "{name}");
    }
    // Mode-like parameters are Integer (some masters ignore Enumeration variables).
    for name in ["mode", "reference.mode"] {
        assert_eq!(find(name), (None, Causality::Parameter, "Integer"), "{name}");
    }
    assert_eq!(find("cancelNominal"), (None, Causality::Parameter, "Boolean"));
    assert_eq!(find("reference.cutoff"), (Some("Hz"), Causality::Parameter, "Real"));
}

#[test]
fn outputs_are_sampled_data_so_no_master_sees_an_algebraic_loop() {
    let md = fmi_runtime::describe::<ControllerFmu>();
    let outputs: Vec<_> = md
        .variables
        .iter()
        .filter(|v| v.causality == Causality::Output)
        .collect();
    assert!(outputs.len() > 30);
    for v in outputs {
        assert!(v.dependencies.is_empty(), "{}", v.name);
    }
}
