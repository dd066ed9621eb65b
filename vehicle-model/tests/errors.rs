//! Bad inputs and blow-ups are typed errors and leave the plant untouched.

mod common;

use common::{NO_FORCE, NO_ROAD};
use vehicle_model::{Plant, PlantError, PlantParams, RoadPoint, RoadSource};

fn running_plant() -> Plant {
    let mut p = Plant::new(PlantParams::default()).expect("valid");
    for _ in 0..900 {
        p.step(1e-3, &[2e4, 2e4, 2.7e4, 2.7e4], &NO_ROAD).expect("step");
    }
    p
}

#[test]
fn nan_force_names_the_actuator_and_changes_nothing() {
    let mut plant = running_plant();
    let before = plant.clone();
    let err = plant
        .step(1e-3, &[0.0, 0.0, f64::NAN, 0.0], &NO_ROAD)
        .expect_err("NaN force");
    match &err {
        PlantError::NonFiniteInput { name, value, time } => {
            assert_eq!(name, "actuator[3].force");
            assert!(value.is_nan());
            assert_eq!(*time, before.time());
        }
        other => panic!("{other:?}"),
    }
    assert!(err.to_string().contains("actuator[3].force"));
    assert_eq!(plant, before);
    let err = plant
        .step(1e-3, &[f64::INFINITY, 0.0, 0.0, 0.0], &NO_ROAD)
        .expect_err("inf force");
    assert!(matches!(err, PlantError::NonFiniteInput { ref name, .. } if name == "actuator[1].force"));
    assert_eq!(plant, before);
}

#[test]
/// Refused before any integration (a step of 1e9 s would otherwise run for hours), with
/// the plant unchanged; no timing is asserted, so the test cannot flake on a loaded machine.
fn bad_step_sizes_fail_fast() {
    let mut plant = running_plant();
    let before = plant.clone();
    for h in [0.0, -1.0, f64::NAN, 1e9, f64::INFINITY, -0.0, 2e4] {
        let err = plant.step(h, &NO_FORCE, &NO_ROAD).expect_err("bad h");
        match err {
            PlantError::InvalidStep { h: got, time, .. } => {
                assert!(got.to_bits() == h.to_bits());
                assert_eq!(time, before.time());
            }
            other => panic!("h = {h}: {other:?}"),
        }
        assert_eq!(plant, before);
    }
    // An h below the clock's resolution is refused rather than silently lost.
    plant.set_start_time(1e17);
    assert!(matches!(
        plant.step(1e-3, &NO_FORCE, &NO_ROAD),
        Err(PlantError::InvalidStep { .. })
    ));
}

#[test]
fn divergence_names_the_state_and_rolls_back() {
    let mut plant = running_plant();
    let before = plant.clone();
    // 1e13 N throws the body and wheels kilometres within the step.
    let err = plant.step(0.05, &[1e13; 4], &NO_ROAD).expect_err("blow-up");
    match &err {
        PlantError::Diverged { state, value, time } => {
            assert_eq!(state, "body.z");
            assert!(value.abs() > 10.0);
            // Caught in the first 1 ms substep, not at the end of the step.
            assert!(*time > before.time() && *time <= before.time() + 1e-3 + 1e-12);
        }
        other => panic!("{other:?}"),
    }
    // Unchanged, road generator included: the retry equals a plant that
    // never saw the failure.
    assert_eq!(plant, before);
    let mut reference = before.clone();
    for _ in 0..300 {
        plant.step(1e-3, &NO_FORCE, &NO_ROAD).expect("step");
        reference.step(1e-3, &NO_FORCE, &NO_ROAD).expect("step");
    }
    assert_eq!(plant, reference);
}

#[test]
fn nan_state_is_reported_by_name() {
    let mut plant = Plant::new(PlantParams::default()).expect("valid");
    let mut s = [0.0; 14];
    s[12] = f64::NAN;
    plant.set_state(s);
    let before = plant.clone();
    let err = plant.step(1e-3, &NO_FORCE, &NO_ROAD).expect_err("NaN state");
    assert!(
        matches!(err, PlantError::Diverged { ref state, time, .. } if state == "wheel[3].vz" && time == 0.0),
        "{err:?}"
    );
    assert_eq!(plant.state()[12].to_bits(), before.state()[12].to_bits());
    assert_eq!(plant.time(), before.time());
}

#[test]
fn non_finite_external_road_is_named() {
    let mut p = PlantParams::default();
    p.road.source = RoadSource::External;
    let mut plant = Plant::new(p).expect("valid");
    let mut road = NO_ROAD;
    road[1] = RoadPoint { z: f64::NAN, vz: 0.0 };
    let err = plant.step(1e-3, &NO_FORCE, &road).expect_err("NaN road");
    assert!(matches!(err, PlantError::NonFiniteInput { ref name, .. } if name == "roadInput[2].z"));
    road[1] = RoadPoint {
        z: 0.0,
        vz: f64::NEG_INFINITY,
    };
    let err = plant.step(1e-3, &NO_FORCE, &road).expect_err("inf rate");
    assert!(matches!(err, PlantError::NonFiniteInput { ref name, .. } if name == "roadInput[2].vz"));
    assert_eq!(plant.time(), 0.0);
}

#[test]
fn invalid_parameters_are_refused_by_new() {
    let mut p = PlantParams::default();
    p.vehicle.stations[1].cb = -3.0e4; // |cb| > ca = 2.4e4
    match Plant::new(p) {
        Err(PlantError::InvalidParameter { name, value, .. }) => {
            assert_eq!(name, "suspension[2].cb");
            assert_eq!(value, -3.0e4);
        }
        other => panic!("{other:?}"),
    }
    let mut p = PlantParams::default();
    p.road.noise_intensity = -0.5;
    assert!(
        matches!(Plant::new(p), Err(PlantError::InvalidParameter { ref name, .. }) if name == "road.noiseIntensity")
    );
}

#[test]
fn external_road_is_applied_and_reported() {
    let mut p = PlantParams::default();
    p.road.source = RoadSource::External;
    p.load.ratio = 0.0;
    let mut plant = Plant::new(p).expect("valid");
    // A 1 cm step under every wheel lifts the whole vehicle by 1 cm.
    let road = [RoadPoint { z: 0.01, vz: 0.0 }; 4];
    plant.set_external_road(&road).expect("finite");
    assert_eq!(plant.outputs().road, road);
    for _ in 0..1500 {
        plant.step(1e-2, &NO_FORCE, &road).expect("step");
    }
    let o = plant.outputs();
    assert_eq!(o.road, road);
    assert!((o.body_z - 0.01).abs() < 1e-6);
    for i in 0..4 {
        assert!((o.wheel_z[i] - 0.01).abs() < 1e-6);
        assert!(o.deflection[i].abs() < 1e-6);
    }
}

#[test]
fn step_ends_exactly_at_t_plus_h() {
    let mut plant = Plant::new(PlantParams::default()).expect("valid");
    let mut t = 0.0;
    for h in [1e-3, 0.37e-3, 2.5e-3, 1e-7, 0.1234567] {
        plant.step(h, &NO_FORCE, &NO_ROAD).expect("step");
        t += h;
        assert_eq!(plant.time(), t);
    }
}
