//! The `describe` binary that packaging calls: FMI 2.0 by default, FMI 3.0 with `--fmi 3`.

use std::path::{Path, PathBuf};
use std::process::Command;

const BINARY: &str = env!("CARGO_BIN_EXE_HeavyVehicle7Dof-describe");

fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("fmu-plant-describe-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    dir
}

fn read(dir: &Path, file: &str) -> String {
    std::fs::read_to_string(dir.join(file)).unwrap_or_else(|e| panic!("{file}: {e}"))
}

#[test]
fn writes_fmi2_by_default_and_fmi3_on_request() {
    let md = fmi_runtime::describe::<fmu_plant::PlantFmu>();
    let two = scratch("2");
    assert!(Command::new(BINARY).arg(&two).status().unwrap().success());
    assert_eq!(read(&two, "modelDescription.xml"), md.to_xml().unwrap());
    assert!(read(&two, "documentation/index.html").contains("FMI 2.0 Co-Simulation"));
    assert!(!two.join("terminalsAndIcons").exists(), "FMI 2.0 has no terminals");

    let three = scratch("3");
    assert!(Command::new(BINARY)
        .arg(&three)
        .args(["--fmi", "3"])
        .status()
        .unwrap()
        .success());
    assert_eq!(read(&three, "modelDescription.xml"), md.to_xml_fmi3().unwrap());
    assert!(read(&three, "documentation/index.html").contains("FMI 3.0 Co-Simulation"));
    assert_eq!(
        read(&three, "terminalsAndIcons/terminalsAndIcons.xml"),
        md.to_terminals_and_icons_xml().unwrap()
    );
    for dir in [two, three] {
        std::fs::remove_dir_all(dir).unwrap();
    }
}

#[test]
fn bad_arguments_print_one_usage_line_and_exit_2() {
    let dir = scratch("bad");
    for args in [
        vec![],
        vec!["--fmi", "3"],
        vec![dir.to_str().unwrap(), "--fmi"],
        vec![dir.to_str().unwrap(), "--fmi", "4"],
        vec![dir.to_str().unwrap(), "--fmu", "3"],
        vec![dir.to_str().unwrap(), "other-dir"],
    ] {
        let out = Command::new(BINARY).args(&args).output().unwrap();
        assert_eq!(out.status.code(), Some(2), "{args:?}");
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert_eq!(stderr.lines().count(), 1, "{args:?}: {stderr}");
        assert!(
            stderr.contains("usage: HeavyVehicle7Dof-describe <output-dir> [--fmi 2|3]"),
            "{stderr}"
        );
    }
    assert!(!dir.exists(), "nothing is written on bad arguments");
}

/// The constants build.rs compiled in are those of the XML the describe binary writes, so a
/// binary and the description packaged with it always agree.
#[test]
fn build_time_tokens_are_those_of_the_written_descriptions() {
    let md = fmi_runtime::describe::<fmu_plant::PlantFmu>();
    assert_eq!(fmu_plant::tokens::GUID, md.guid().unwrap());
    assert_eq!(
        fmu_plant::tokens::INSTANTIATION_TOKEN,
        md.instantiation_token().unwrap()
    );
    let xml = md.to_xml().unwrap();
    assert!(xml.contains(&format!("guid=\"{}\"", fmu_plant::tokens::GUID)));
    let xml3 = md.to_xml_fmi3().unwrap();
    assert!(xml3.contains(&format!(
        "instantiationToken=\"{}\"",
        fmu_plant::tokens::INSTANTIATION_TOKEN
    )));
}
