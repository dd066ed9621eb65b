//! The plant's model description: read back by an independent parser, and carrying the
//! fixed interface of interface.md.

use fmi_runtime::model_description::Causality;
use fmu_plant::{PlantFmu, ACTUATOR_TERMINAL, MEASUREMENT_TERMINAL};

#[test]
fn the_xml_reads_back_with_fmi_schema_as_the_table_wrote_it() {
    let problems = fmi_runtime::readback::check::<PlantFmu>();
    assert!(problems.is_empty(), "{problems:#?}");
}

#[test]
fn the_fmi3_xml_and_terminals_read_back_with_fmi_schema_as_the_table_wrote_them() {
    let problems = fmi_runtime::readback::check_fmi3::<PlantFmu>();
    assert!(problems.is_empty(), "{problems:#?}");
}

#[test]
fn value_references_are_unique_across_types_and_leave_zero_to_time() {
    let problems = fmi_runtime::conformance::value_reference_problems::<PlantFmu>();
    assert!(problems.is_empty(), "{problems:#?}");
}

/// The measurement bus of interface.md in its order; the controller's terminal lists the
/// same members, so a plug connection pairs each plant output with the controller input
/// of the same name.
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
fn terminals_carry_the_measurement_bus_out_and_the_actuator_forces_in() {
    let forces: Vec<String> = (1..=4).map(|i| format!("actuator[{i}].force")).collect();
    assert_eq!(
        (MEASUREMENT_TERMINAL, ACTUATOR_TERMINAL),
        ("measurements", "actuatorForces")
    );
    let problems = fmi_runtime::conformance::terminal_problems::<PlantFmu>(&[
        (MEASUREMENT_TERMINAL, measurement_bus(), Causality::Output),
        (ACTUATOR_TERMINAL, forces, Causality::Input),
    ]);
    assert!(problems.is_empty(), "{problems:#?}");
}

fn unit_and_causality(name: &str) -> (Option<&'static str>, Causality) {
    let (unit, causality, _) =
        fmi_runtime::readback::declared::<PlantFmu>(name).unwrap_or_else(|| panic!("{name} is missing"));
    (unit, causality)
}

#[test]
fn carries_the_fixed_interface() {
    for i in 1..=4 {
        assert_eq!(
            unit_and_causality(&format!("actuator[{i}].force")),
            (Some("N"), Causality::Input)
        );
        assert_eq!(
            unit_and_causality(&format!("roadInput[{i}].z")),
            (Some("m"), Causality::Input)
        );
        assert_eq!(
            unit_and_causality(&format!("roadInput[{i}].vz")),
            (Some("m/s"), Causality::Input)
        );
        for (name, unit) in [
            ("suspension[{}].deflection", "m"),
            ("suspension[{}].velocity", "m/s"),
            ("suspension[{}].force", "N"),
            ("wheel[{}].z", "m"),
            ("wheel[{}].vz", "m/s"),
            ("tire[{}].force", "N"),
            ("road[{}].z", "m"),
            ("road[{}].vz", "m/s"),
        ] {
            let name = name.replace("{}", &i.to_string());
            assert_eq!(unit_and_causality(&name), (Some(unit), Causality::Output), "{name}");
        }
    }
    for (name, unit) in [
        ("body.z", "m"),
        ("body.vz", "m/s"),
        ("body.az", "m/s2"),
        ("body.pitch", "rad"),
        ("body.pitchRate", "rad/s"),
        ("body.pitchAcc", "rad/s2"),
        ("body.roll", "rad"),
        ("body.rollRate", "rad/s"),
        ("body.rollAcc", "rad/s2"),
    ] {
        assert_eq!(unit_and_causality(name), (Some(unit), Causality::Output), "{name}");
    }
    for name in [
        "load.ratio",
        "load.time",
        "load.x",
        "load.y",
        "road.speed",
        "road.Gq",
        "road.n0",
        "road.nc",
    ] {
        assert_eq!(unit_and_causality(name).1, Causality::Parameter, "{name}");
    }
    for name in [
        "road.correlation",
        "road.noiseIntensity",
        "body.mass",
        "body.Iy",
        "body.Ix",
        "road.source",
        "road.seed",
    ] {
        assert_eq!(unit_and_causality(name).1, Causality::Parameter, "{name}");
    }
}

#[test]
fn no_measured_output_depends_on_an_input_at_the_same_instant() {
    // The controller reads the measurement bus: no algebraic loop, in either interface.
    // The accelerations, tyre forces and applied road do depend on inputs with Model
    // Exchange (in Co-Simulation they are those of the last step, which the declaration
    // allows).
    let md = fmi_runtime::describe::<PlantFmu>();
    let inputs: Vec<&str> = md
        .variables
        .iter()
        .filter(|v| v.causality == Causality::Input)
        .map(|v| v.name.as_str())
        .collect();
    for name in measurement_bus() {
        let v = md.variable(&name).unwrap_or_else(|| panic!("{name}"));
        assert!(
            v.dependencies.iter().all(|d| !inputs.contains(&d.as_str())),
            "{name}: {:?}",
            v.dependencies
        );
    }
    let az = md.variable("body.az").expect("body.az");
    assert!(az.dependencies.iter().any(|d| d == "actuator[1].force"));
}
