//! Shared by the integration tests: where the packaged FMUs and the outputs live.

#![allow(dead_code)] // each test binary uses a different part

use std::path::{Path, PathBuf};

pub const PLANT: &str = "HeavyVehicle7Dof.fmu";
pub const CONTROLLER: &str = "CfabcController.fmu";

pub fn workspace() -> PathBuf {
    let manifest = Path::new(env!("CARGO_MANIFEST_DIR"));
    manifest
        .parent()
        .map_or_else(|| manifest.to_path_buf(), Path::to_path_buf)
}

/// The folder of the packaged FMUs: `$CFABC_DIST` when set (a packaging run kept
/// elsewhere), else `dist/` of the workspace.
pub fn dist_dir() -> PathBuf {
    std::env::var_os("CFABC_DIST").map_or_else(|| workspace().join("dist"), PathBuf::from)
}

/// A packaged FMU; fails the test with the command that builds it.
pub fn dist(name: &str) -> PathBuf {
    let path = dist_dir().join(name);
    assert!(
        path.is_file(),
        "{} is missing: build the FMUs first with `cargo run --release -p packaging` (from {})",
        path.display(),
        workspace().display()
    );
    path
}

/// A packaged FMI 3.0 FMU (`dist/fmi3/`); fails the test with the command that builds it.
pub fn dist3(name: &str) -> PathBuf {
    let path = dist_dir().join("fmi3").join(name);
    assert!(
        path.is_file(),
        "{} is missing: build the FMUs first with `cargo run --release -p packaging` (from {})",
        path.display(),
        workspace().display()
    );
    path
}

/// `<target>/<sub>`, created: the target directory is the parent of the
/// integration tests' scratch directory, wherever CARGO_TARGET_DIR puts it.
pub fn target_dir(sub: &str) -> PathBuf {
    let tmp = Path::new(env!("CARGO_TARGET_TMPDIR"));
    let dir = tmp.parent().unwrap_or(tmp).join(sub);
    std::fs::create_dir_all(&dir).unwrap_or_else(|e| panic!("cannot create {}: {e}", dir.display()));
    dir
}

/// The paper's scenario (section 4), stated explicitly although these are the
/// FMUs' defaults, so a change of default does not silently change the test.
pub fn paper_start_values(mode: i32) -> Vec<(String, String)> {
    [
        ("load.ratio", "0.4".to_owned()),
        ("road.Gq", "0.00256".to_owned()), // ISO 8608 class E, Gq(n0) = 2560e-6 m3
        ("road.seed", "1".to_owned()),
        ("road.speed", format!("{}", 20.0 / 3.6)),
        ("mode", mode.to_string()),
        ("reference.mode", "1".to_owned()), // terrain-following
    ]
    .into_iter()
    .map(|(k, v)| (k.to_owned(), v))
    .collect()
}
