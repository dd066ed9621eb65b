//! Passivity: with no road, no force and no load the stored energy of the
//! damped plant never increases.

mod common;

use common::{flat_params, NO_FORCE, NO_ROAD};
use vehicle_model::{Plant, PlantParams};

const X0: [f64; 14] = [
    0.05, 0.01, -0.015, 0.01, -0.02, 0.015, 0.005, 0.2, -0.05, 0.1, 0.3, -0.2, 0.1, 0.0,
];

/// Runs 5 s in steps of `h` and returns (E0, E_end, the largest increase of
/// E over one step relative to E0).
fn run(p: PlantParams, h: f64) -> (f64, f64, f64) {
    let mut plant = Plant::new(p).expect("valid");
    plant.set_state(X0);
    let e0 = plant.stored_energy();
    let mut prev = e0;
    let mut worst = f64::NEG_INFINITY;
    let n = (5.0 / h).round() as usize;
    for _ in 0..n {
        plant.step(h, &NO_FORCE, &NO_ROAD).expect("step");
        let e = plant.stored_energy();
        worst = worst.max((e - prev) / e0);
        prev = e;
    }
    (e0, prev, worst)
}

fn small_step(mut p: PlantParams) -> PlantParams {
    p.solver.step = 1e-4;
    p
}

// Tolerance: RK4's stability polynomial satisfies |R(i w h)| < 1 for
// w h < 2.8, so on the linear conservative part it can only remove energy;
// an increase can come only from round-off (~1e-16 relative per operation)
// and the O((w h)^5) local error of the nonlinear and non-proportionally
// damped terms, (2 pi 10 Hz * 1e-4 s)^5 = 1e-11 of E per step. 1e-10 of E0
// per step bounds both with margin and is far below the ~1e-4 of E0 the
// dampers remove per 1 ms step here.
const TOL: f64 = 1e-10;

#[test]
fn energy_never_increases_linear_dampers() {
    let mut p = small_step(flat_params(0.0));
    for s in &mut p.vehicle.stations {
        s.cb = 0.0;
        s.cc = 0.0;
    }
    let (e0, e_end, worst) = run(p, 1e-4);
    println!("linear dampers: E0 = {e0:.3} J, E(5 s) = {e_end:.3e} J, worst step increase {worst:.3e} E0");
    assert!(worst <= TOL, "energy rose by {worst} E0 in one step");
    assert!(e_end < 1e-3 * e0, "the dampers dissipate");
}

#[test]
fn energy_never_increases_nonlinear_dampers() {
    // The full law: cubic spring, asymmetric |v| and sqrt(|v|) damping; with
    // |cb| <= ca and cc >= 0 the damper power stays >= 0.
    let p = small_step(flat_params(0.0));
    let (e0, e_end, worst) = run(p, 1e-4);
    println!("nonlinear dampers: E0 = {e0:.3} J, E(5 s) = {e_end:.3e} J, worst step increase {worst:.3e} E0");
    assert!(worst <= TOL, "energy rose by {worst} E0 in one step");
    assert!(e_end < 1e-3 * e0);
}

#[test]
fn undamped_energy_is_conserved() {
    // Without dampers RK4 at 0.1 ms keeps the energy to high accuracy (and
    // may only lose it): a check that stored_energy is the right integral.
    let mut p = small_step(flat_params(0.0));
    for s in &mut p.vehicle.stations {
        s.ca = 0.0;
        s.cb = 0.0;
        s.cc = 0.0;
        s.cw = 0.0;
    }
    let (e0, e_end, worst) = run(p, 1e-3);
    println!("undamped: E0 = {e0:.3} J, E(5 s) = {e_end:.6} J, worst step increase {worst:.3e} E0");
    assert!(worst <= TOL);
    assert!((e_end - e0).abs() <= 1e-6 * e0, "drift {}", (e_end - e0) / e0);
}
