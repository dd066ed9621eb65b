//! The solver substeps under a master's rounded clock: a communication step
//! that is a whole number of solver steps takes exactly that many (plus the
//! splits at road kinks, which do not depend on the clock's rounding), from
//! t = 0 to 3e7 s, and the plant ends exactly on the master's t + h.

mod common;

use common::{flat_params, NO_FORCE, NO_ROAD};
use vehicle_model::{Plant, PlantParams};

/// Steps a plant from `t0` the way the FMI runtime does: the master's clock is
/// `t0 + k h` (or `t += h`), and the plant is asked for the span from its own
/// clock to the master's `t + h`. Returns the substeps over `steps` steps.
fn substeps_under_a_master(params: PlantParams, h: f64, t0: f64, accumulate: bool, steps: usize) -> u64 {
    let mut plant = Plant::new(params).expect("valid");
    plant.set_start_time(t0);
    let forces = [1e3, -2e3, 1.5e3, 0.0];
    let mut master = t0;
    let mut total = 0;
    for k in 0..steps {
        let end = master + h;
        total += plant.counted_step(end - plant.time(), &forces, &NO_ROAD).expect("step");
        assert_eq!(plant.time(), end, "the plant must end on the master's t + h");
        master = if accumulate {
            master + h
        } else {
            t0 + (k + 1) as f64 * h
        };
    }
    total
}

#[test]
fn whole_solver_steps_take_exactly_that_many_substeps() {
    // From 2^20 s on, a few ulp of t pass 1e-6 of a 0.1 ms solver step: the
    // grid index recomputed from the rounded clock then found the same grid
    // point again and the step ended in one long substep (3 instead of 10).
    let n = 20_000;
    for t0 in [0.0, 8.0, 1e3, 1e6, 1.3e6, 3e7] {
        for accumulate in [false, true] {
            let flat = substeps_under_a_master(flat_params(0.4), 1e-3, t0, accumulate, n);
            assert_eq!(flat, n as u64, "flat road, t0 = {t0}, accumulate = {accumulate}");
            let five = substeps_under_a_master(flat_params(0.4), 5e-3, t0, accumulate, n / 5);
            assert_eq!(five, n as u64, "5 ms steps, t0 = {t0}, accumulate = {accumulate}");
            // A finer solver step: ten per 1 ms step.
            let mut fine = flat_params(0.4);
            fine.solver.step = 1e-4;
            let got = substeps_under_a_master(fine, 1e-3, t0, accumulate, n / 10);
            assert_eq!(
                got, n as u64,
                "0.1 ms solver step, t0 = {t0}, accumulate = {accumulate}"
            );
        }
    }
}

#[test]
fn road_kinks_split_steps_the_same_way_at_any_time() {
    // The built-in road's grid is relative to the start time. At the default
    // 20 km/h the rear axle's delay (wheelbase / speed = 0.864 s) is a whole
    // number of 1 ms road samples, so its kinks sit on the step boundaries and
    // split nothing; at 7 m/s it is 685.7 samples, so once the rear wheels
    // reach the generated road (0.6857 s in, during step 686) every step is
    // split once at the same place within it, wherever the clock stands.
    // Rounding must neither add nor drop a split.
    let n = 5_000;
    let mut slow = PlantParams::default();
    slow.road.speed = 7.0;
    let reference = substeps_under_a_master(slow.clone(), 1e-3, 0.0, true, n);
    assert_eq!(reference, 2 * n as u64 - 685, "one split per step after the first 685");
    for t0 in [0.0, 8.0, 1e3, 1e6] {
        for accumulate in [false, true] {
            let got = substeps_under_a_master(PlantParams::default(), 1e-3, t0, accumulate, n);
            assert_eq!(got, n as u64, "20 km/h, t0 = {t0}, accumulate = {accumulate}");
            let got = substeps_under_a_master(slow.clone(), 1e-3, t0, accumulate, n);
            assert_eq!(got, reference, "7 m/s, t0 = {t0}, accumulate = {accumulate}");
        }
    }
}

#[test]
fn a_short_step_is_one_substep_and_lands_exactly() {
    let mut plant = Plant::new(flat_params(0.4)).expect("valid");
    for k in 1..=100 {
        let end = k as f64 * 0.37e-3;
        assert_eq!(plant.counted_step(end - plant.time(), &NO_FORCE, &NO_ROAD), Ok(1));
        assert_eq!(plant.time(), end);
    }
    let end = plant.time() + 2.37e-3;
    assert_eq!(plant.counted_step(2.37e-3, &NO_FORCE, &NO_ROAD), Ok(3));
    assert_eq!(plant.time(), end);
}
