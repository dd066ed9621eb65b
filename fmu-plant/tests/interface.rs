//! The plant's model description: read back by an independent parser, and carrying the
//! fixed interface of interface.md.

use fmi_runtime::model_description::Causality;
use fmu_plant::PlantFmu;

#[test]
fn the_xml_reads_back_with_fmi_schema_as_the_table_wrote_it() {
    let problems = fmi_runtime::readback::check::<PlantFmu>();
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
fn no_output_depends_on_an_input_at_the_same_instant() {
    let md = fmi_runtime::describe::<PlantFmu>();
    for v in md.variables.iter().filter(|v| v.causality == Causality::Output) {
        assert!(v.dependencies.is_empty(), "{}", v.name);
    }
}
