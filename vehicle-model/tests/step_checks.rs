//! The step's checks take fast paths (one combined test for the inputs and the bounds, the
//! state's check skipped when the plant's own last substep checked it, the outputs written in
//! place): these tests hold them to the refusals and values the plain checks gave.

mod common;

use common::{NO_FORCE, NO_ROAD};
use vehicle_model::{Plant, PlantError, PlantOutputs, PlantParams, RoadPoint, RoadSource};

fn external() -> Plant {
    let mut p = PlantParams::default();
    p.road.source = RoadSource::External;
    Plant::new(p).expect("valid")
}

fn name_of(e: &PlantError) -> &str {
    match e {
        PlantError::NonFiniteInput { name, .. } => name,
        PlantError::Diverged { state, .. } => state,
        other => panic!("{other:?}"),
    }
}

#[test]
fn the_first_non_finite_input_is_named_forces_then_stations() {
    let mut plant = external();
    let before = plant.clone();
    let road = |i: usize, z: f64, vz: f64| {
        let mut r = NO_ROAD;
        r[i] = RoadPoint { z, vz };
        r
    };
    let cases: [([f64; 4], [RoadPoint; 4], &str); 7] = [
        (
            [0.0, f64::NAN, f64::INFINITY, 0.0],
            road(0, f64::NAN, 0.0),
            "actuator[2].force",
        ),
        (
            [0.0, 0.0, 0.0, f64::NEG_INFINITY],
            road(0, f64::NAN, 0.0),
            "actuator[4].force",
        ),
        (NO_FORCE, road(0, 0.0, f64::NAN), "roadInput[1].vz"),
        (NO_FORCE, road(2, f64::INFINITY, f64::NAN), "roadInput[3].z"),
        (NO_FORCE, road(3, 0.0, f64::INFINITY), "roadInput[4].vz"),
        // Finite extremes pass: x * 0 is 0 for every finite x.
        ([f64::MAX, -f64::MAX, f64::MIN_POSITIVE, 5e-324], road(1, 0.0, 0.0), ""),
        (NO_FORCE, road(1, f64::MAX, -f64::MAX), ""),
    ];
    for (forces, road, expected) in cases {
        let mut p = plant.clone();
        match p.step(1e-3, &forces, &road) {
            // The finite extremes throw the plant out of its bounds: a state error, never an
            // input one.
            Err(e) if expected.is_empty() => assert!(matches!(e, PlantError::Diverged { .. }), "{e:?}"),
            Err(e) => assert_eq!(name_of(&e), expected, "{forces:?} {road:?}"),
            Ok(()) => assert!(expected.is_empty()),
        }
        if !expected.is_empty() {
            assert_eq!(p, before);
        }
    }
    // The built-in road ignores the road inputs, finite or not.
    let mut builtin = Plant::new(PlantParams::default()).expect("valid");
    builtin
        .step(
            1e-3,
            &NO_FORCE,
            &[RoadPoint {
                z: f64::NAN,
                vz: f64::INFINITY,
            }; 4],
        )
        .expect("road inputs unused");
    plant.step(1e-3, &NO_FORCE, &NO_ROAD).expect("finite");
}

#[test]
fn a_state_from_outside_is_checked_even_after_good_steps() {
    for (k, name) in [(0, "body.z"), (2, "body.roll"), (13, "wheel[4].vz")] {
        let mut plant = Plant::new(PlantParams::default()).expect("valid");
        for _ in 0..10 {
            plant.step(1e-3, &NO_FORCE, &NO_ROAD).expect("step");
        }
        let mut s = plant.state();
        s[k] = f64::NAN;
        plant.set_state(s);
        let t = plant.time();
        let err = plant.step(1e-3, &NO_FORCE, &NO_ROAD).expect_err("NaN state");
        assert_eq!(name_of(&err), name);
        // Refused before the step, at its start, with the state unchanged.
        assert!(matches!(err, PlantError::Diverged { time, .. } if time == t));
        assert_eq!(plant.time(), t);
        assert!(plant.state()[k].is_nan());
    }
    // Out of bounds rather than NaN, and a deflection out of bounds with every state within.
    let mut plant = Plant::new(PlantParams::default()).expect("valid");
    plant.step(1e-3, &NO_FORCE, &NO_ROAD).expect("step");
    let mut s = [0.0; 14];
    // Heave 9.9 m and pitch 0.99 rad are within their bounds; the rear deflection
    // 9.9 + 2.0 * 0.99 m is not.
    s[0] = 9.9;
    s[1] = 0.99;
    plant.set_state(s);
    let err = plant.step(1e-3, &NO_FORCE, &NO_ROAD).expect_err("deflection");
    assert_eq!(name_of(&err), "suspension[3].deflection");
}

#[test]
fn a_plant_read_back_checks_its_state() {
    let mut plant = Plant::new(PlantParams::default()).expect("valid");
    plant.step(1e-3, &NO_FORCE, &NO_ROAD).expect("step");
    let mut s = plant.state();
    s[5] = 11.0;
    plant.set_state(s);
    let bytes = postcard::to_allocvec(&plant).expect("serialize");
    let mut back: Plant = postcard::from_bytes(&bytes).expect("deserialize");
    assert_eq!(back, plant);
    let err = back.step(1e-3, &NO_FORCE, &NO_ROAD).expect_err("out of bounds");
    assert_eq!(name_of(&err), "wheel[3].z");
}

#[test]
fn outputs_into_overwrites_every_field() {
    let mut plant = Plant::new(PlantParams::default()).expect("valid");
    for _ in 0..200 {
        plant.step(1e-3, &[1e3, -2e3, 3e3, -4e3], &NO_ROAD).expect("step");
    }
    let fresh = plant.outputs();
    let n = f64::NAN;
    let mut stale = PlantOutputs {
        body_z: n,
        body_vz: n,
        body_az: n,
        pitch: n,
        pitch_rate: n,
        pitch_acc: n,
        roll: n,
        roll_rate: n,
        roll_acc: n,
        deflection: [n; 4],
        deflection_rate: [n; 4],
        suspension_force: [n; 4],
        wheel_z: [n; 4],
        wheel_vz: [n; 4],
        tire_force: [n; 4],
        road: [RoadPoint { z: n, vz: n }; 4],
    };
    plant.outputs_into(&mut stale);
    // Bit for bit (NaN would compare unequal, so a field left stale fails too).
    assert_eq!(format!("{stale:?}"), format!("{fresh:?}"));
    assert_eq!(stale, fresh);
}
