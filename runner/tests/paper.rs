//! The packaged FMUs coupled by the native master (the `fmi` crate), in the
//! paper's scenario: 40 % overload, ISO 8608 class E road, seed 1, 20 km/h,
//! CFABC with the terrain-following reference, 20 s at 1 ms.
//!
//! The 20 s CFABC run is done once and shared by the tests that need it; it is
//! also written to `target/native-master/paper.csv` for the Python test that
//! compares it with fmpy (`tests/python/test_native_vs_fmpy.py`).

mod common;

use std::fs::File;
use std::io::BufWriter;
use std::sync::OnceLock;

use cosim_runner::{output, sim, Fmu, RunConfig, RunResult};

const STOP: f64 = 20.0;
const STEP: f64 = 1e-3;

fn load_pair() -> [Fmu; 2] {
    let load = |name| {
        let path = common::dist(name);
        Fmu::load(&path).unwrap_or_else(|e| panic!("{e}"))
    };
    [load(common::PLANT), load(common::CONTROLLER)]
}

fn run_paper(mode: i32) -> RunResult {
    let fmus = load_pair();
    let cfg = RunConfig {
        stop_time: Some(STOP),
        step: Some(STEP),
        start_values: common::paper_start_values(mode),
        ..RunConfig::default()
    };
    sim::run([&fmus[0], &fmus[1]], &cfg).unwrap_or_else(|e| panic!("mode {mode}: {e}"))
}

/// The shared CFABC run, written to target/native-master/ on first use.
fn paper() -> &'static RunResult {
    static PAPER: OnceLock<RunResult> = OnceLock::new();
    PAPER.get_or_init(|| {
        let r = run_paper(2);
        let dir = common::target_dir("native-master");
        let csv = dir.join("paper.csv");
        let mut w = BufWriter::new(File::create(&csv).unwrap_or_else(|e| panic!("{}: {e}", csv.display())));
        output::write_csv(&r, &mut w).unwrap_or_else(|e| panic!("{}: {e}", csv.display()));
        let json = dir.join("paper.json");
        let paths = [common::dist(common::PLANT), common::dist(common::CONTROLLER)];
        let doc = output::metrics_json(&r, [&paths[0].to_string_lossy(), &paths[1].to_string_lossy()]);
        std::fs::write(&json, doc).unwrap_or_else(|e| panic!("{}: {e}", json.display()));
        r
    })
}

fn col<'a>(r: &'a RunResult, name: &str) -> &'a [f64] {
    r.column(name).unwrap_or_else(|| panic!("no column {name}"))
}

fn max_abs(x: &[f64]) -> f64 {
    x.iter().fold(0.0, |m, v| m.max(v.abs()))
}

#[test]
fn connections_follow_the_interface() {
    let r = paper();
    let to_controller: Vec<&str> = r
        .connections
        .iter()
        .filter(|c| c.from == 0)
        .map(|c| c.name.as_str())
        .collect();
    let to_plant: Vec<&str> = r
        .connections
        .iter()
        .filter(|c| c.from == 1)
        .map(|c| c.name.as_str())
        .collect();
    let mut want = vec![
        "body.z",
        "body.vz",
        "body.pitch",
        "body.pitchRate",
        "body.roll",
        "body.rollRate",
    ];
    let defl: Vec<String> = (1..=4).map(|i| format!("suspension[{i}].deflection")).collect();
    want.extend(defl.iter().map(String::as_str));
    assert_eq!(to_controller, want);
    let forces: Vec<String> = (1..=4).map(|i| format!("actuator[{i}].force")).collect();
    assert_eq!(to_plant, forces.iter().map(String::as_str).collect::<Vec<_>>());
}

#[test]
fn paper_run_is_finite_and_physically_bounded() {
    let r = paper();
    assert_eq!(r.steps, 20_000);
    assert_eq!(r.time.len(), 20_001);
    assert_eq!(r.time[20_000], 20_000.0 * STEP);
    // Every output of both FMUs is recorded by default.
    assert!(r.selected.len() >= 41 + 42, "{} outputs recorded", r.selected.len());
    for c in &r.columns {
        if let Some(k) = c.values.iter().position(|v| !v.is_finite()) {
            panic!("{} is {} at t = {} s", c.name, c.values[k], r.time[k]);
        }
    }
    // Bounds a 24 t truck on a class-E road at 20 km/h stays well inside.
    let bounds = [
        ("body.z", 0.15),
        ("body.pitch", 0.1),
        ("body.roll", 0.1),
        ("body.az", 30.0),
        ("body.pitchAcc", 20.0),
        ("body.rollAcc", 30.0),
    ];
    for (name, bound) in bounds {
        let m = max_abs(col(r, name));
        assert!(m < bound, "max |{name}| = {m} exceeds {bound}");
    }
    for i in 1..=4 {
        let name = format!("suspension[{i}].deflection");
        let m = max_abs(col(r, &name));
        assert!(m < 0.12, "max |{name}| = {m} m is beyond the 0.12 m travel");
    }
    let peak = r.metrics.peak_force().unwrap_or(f64::NAN);
    assert!(peak > 0.0 && peak <= 200e3, "peak actuator force {peak} N");
}

#[test]
fn cfabc_holds_ride_height_within_a_centimetre() {
    let m = &paper().metrics;
    assert_eq!(m.heave_reference.as_deref(), Some("heave.reference"));
    assert_eq!(m.heave_window, 5.0);
    let e = m.mean_heave_error.unwrap_or(f64::NAN);
    assert!(
        e.abs() < 0.01,
        "mean body.z - heave.reference over the last 5 s = {:.2} mm",
        e * 1e3
    );
}

#[test]
fn two_runs_are_bit_identical() {
    let a = paper();
    let b = run_paper(2);
    assert_eq!(a.columns.len(), b.columns.len());
    for (ca, cb) in a.columns.iter().zip(&b.columns) {
        assert_eq!(ca.name, cb.name);
        let differs = ca
            .values
            .iter()
            .zip(&cb.values)
            .position(|(x, y)| x.to_bits() != y.to_bits());
        if let Some(k) = differs {
            panic!(
                "{} differs at t = {} s: {:e} vs {:e}",
                ca.name, a.time[k], ca.values[k], cb.values[k]
            );
        }
    }
    assert_eq!(a.metrics, b.metrics);
}

#[test]
fn cfabc_reduces_vertical_acceleration_against_passive() {
    let cfabc = paper();
    let passive = run_paper(0);
    let rms = |r: &RunResult| r.metrics.rms_of("body.az").unwrap_or(f64::NAN);
    let (c, p) = (rms(cfabc), rms(&passive));
    assert!(c < p, "RMS body.az: CFABC {c:.4} m/s2 is not below passive {p:.4} m/s2");
    // Passive means no actuator force at all.
    assert_eq!(passive.metrics.peak_force(), Some(0.0));
}
