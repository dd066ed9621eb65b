//! Rest and static-sag checks.

mod common;

use common::{flat_params, kinematics, NO_FORCE, NO_ROAD};
use nalgebra::{DMatrix, DVector};
use vehicle_model::{Plant, PlantParams};

#[test]
fn at_rest_nothing_moves() {
    let p = flat_params(0.0);
    let mut plant = Plant::new(p).expect("valid");
    for _ in 0..10_000 {
        plant.step(1e-3, &NO_FORCE, &NO_ROAD).expect("step");
    }
    assert!((plant.time() - 10.0).abs() < 1e-9);
    for (k, x) in plant.state().iter().enumerate() {
        assert!(x.abs() <= 1e-12, "state {k} = {x}");
    }
    let o = plant.outputs();
    assert!(o.body_az.abs() <= 1e-12 && o.suspension_force.iter().all(|f| f.abs() <= 1e-9));
}

#[test]
fn at_rest_with_zero_speed_generator_road() {
    let mut p = PlantParams::default();
    p.load.ratio = 0.0;
    p.road.speed = 0.0;
    let mut plant = Plant::new(p).expect("valid");
    for _ in 0..1000 {
        plant.step(1e-2, &NO_FORCE, &NO_ROAD).expect("step");
    }
    assert!(plant.state().iter().all(|x| x.abs() <= 1e-12));
    assert!(plant.outputs().road.iter().all(|r| r.z == 0.0 && r.vz == 0.0));
}

/// Static equilibrium q = [z, phi, theta, zu1..4] of the overloaded plant by
/// Newton's method on the force balance
///   T' Fp(T q) + Kw q_wheels + dm g [1, -x_L, y_L, 0...] = 0,
/// with Fp(dy) = ka (dy + eps dy^3), assembled here from the parameters.
fn static_solution(p: &PlantParams) -> DVector<f64> {
    let v = &p.vehicle;
    let dmg = p.load.ratio * v.mass * v.g;
    let t = kinematics(p);
    let mut load = DVector::zeros(7);
    load[0] = dmg;
    load[1] = -dmg * p.load.x;
    load[2] = dmg * p.load.y;
    let mut q = DVector::zeros(7);
    for _ in 0..50 {
        let dy = &t * &q;
        let fp = DVector::from_iterator(
            4,
            (0..4).map(|i| {
                let s = &v.stations[i];
                s.ka * (dy[i] + s.eps * dy[i].powi(3))
            }),
        );
        let kt = DMatrix::from_diagonal(&DVector::from_iterator(
            4,
            (0..4).map(|i| {
                let s = &v.stations[i];
                s.ka * (1.0 + 3.0 * s.eps * dy[i] * dy[i])
            }),
        ));
        let mut r = t.transpose() * fp + &load;
        let mut jac = t.transpose() * kt * &t;
        for (i, s) in v.stations.iter().enumerate() {
            r[3 + i] += s.kw * q[3 + i];
            jac[(3 + i, 3 + i)] += s.kw;
        }
        let dq = jac.lu().solve(&r).expect("regular Jacobian");
        q -= dq;
        if r.norm() < 1e-9 {
            break;
        }
    }
    q
}

fn settle(p: PlantParams) -> Plant {
    let mut plant = Plant::new(p).expect("valid");
    for _ in 0..1500 {
        plant.step(1e-2, &NO_FORCE, &NO_ROAD).expect("step");
    }
    plant
}

#[test]
fn overload_sag_matches_static_solution() {
    let p = flat_params(0.4);
    let q = static_solution(&p);
    let t = kinematics(&p);
    let dy = &t * &q;
    let (a, b) = (p.vehicle.stations[0].lx, -p.vehicle.stations[2].lx);
    let susp_cg = -(b * dy[0] + a * dy[2]) / (a + b);
    let tyre_cg = -(b * q[3] + a * q[5]) / (a + b);
    println!(
        "static: z = {:.4} m (suspension {:.4} m, tyre {:.4} m at the CG), pitch = {:.3e} rad, \
         sag front/rear {:.4}/{:.4} m, tyre front/rear {:.4}/{:.4} m",
        q[0], susp_cg, tyre_cg, q[1], -dy[0], -dy[2], -q[3], -q[5]
    );
    // The spec's headline numbers, as a sanity check of the test itself.
    assert!((susp_cg - 0.041).abs() < 0.002, "suspension sag {susp_cg}");
    assert!(tyre_cg > 0.012 && tyre_cg < 0.016, "tyre {tyre_cg}");

    let plant = settle(p);
    let s = plant.state();
    let o = plant.outputs();
    println!("model:  z = {:.4} m, pitch = {:.3e} rad", s[0], s[1]);
    for k in [0, 1, 3, 4, 5, 6] {
        assert!(
            (s[k] - q[k]).abs() <= 0.01 * q[k].abs(),
            "state {k}: model {} vs static {}",
            s[k],
            q[k]
        );
    }
    assert!(s[2].abs() < 1e-9, "no roll for a centred load");
    for i in 0..4 {
        assert!((o.deflection[i] - dy[i]).abs() <= 0.01 * dy[i].abs());
    }
    let dmg = 0.4 * 24000.0 * 9.81;
    let ft: f64 = o.tire_force.iter().sum();
    // The tyres carry the extra weight: the dynamic tyre forces (positive
    // = more load) add up to +dm g.
    assert!((ft - dmg).abs() <= 0.01 * dmg, "tyre forces {ft}");
}

#[test]
fn offset_load_sag_matches_static_solution() {
    let mut p = flat_params(0.25);
    p.load.x = 0.8;
    p.load.y = -0.3;
    p.load.time = 0.5;
    let q = static_solution(&p);
    let plant = settle(p);
    let s = plant.state();
    for k in 0..7 {
        assert!(
            (s[k] - q[k]).abs() <= 0.01 * q[k].abs(),
            "state {k}: model {} vs static {}",
            s[k],
            q[k]
        );
    }
    // A front, right-hand load pitches the nose down (phi > 0) and lowers
    // the right side, i.e. raises the left (theta > 0).
    assert!(s[1] > 0.0 && s[2] > 0.0);
}

#[test]
fn load_acts_from_load_time_on() {
    let mut p = flat_params(0.4);
    p.load.time = 0.2555;
    let mut plant = Plant::new(p).expect("valid");
    // 0.1 s steps straddle the load time; the substep split puts the jump at
    // exactly 0.2555 s.
    plant.step(0.1, &NO_FORCE, &NO_ROAD).expect("step");
    plant.step(0.1, &NO_FORCE, &NO_ROAD).expect("step");
    assert!(plant.state().iter().all(|x| *x == 0.0));
    assert_eq!(plant.outputs().body_az, 0.0);
    plant.step(0.0555, &NO_FORCE, &NO_ROAD).expect("step");
    assert!(plant.state().iter().all(|x| x.abs() < 1e-15));
    let az = plant.outputs().body_az;
    // At the load time: -dm g / ((1 + r) m) = -0.4 g / 1.4.
    assert!((az + 0.4 * 9.81 / 1.4).abs() < 1e-9, "{az}");
    plant.step(0.1, &NO_FORCE, &NO_ROAD).expect("step");
    assert!(plant.state()[0] < 0.0);
}

#[test]
fn nominal_static_loads_balance_the_weight() {
    let p = PlantParams::default();
    let plant = Plant::new(p.clone()).expect("valid");
    let w = plant.static_load_per_station();
    let v = &p.vehicle;
    let mus: f64 = v.stations.iter().map(|s| s.mu).sum();
    let total: f64 = w.iter().sum();
    assert!((total - (v.mass + mus) * v.g).abs() < 1e-6);
    // Sprung part: no pitch or roll moment about the CG.
    let sprung: Vec<f64> = w.iter().zip(&v.stations).map(|(w, s)| w - s.mu * v.g).collect();
    let pitch: f64 = sprung.iter().zip(&v.stations).map(|(f, s)| f * s.lx).sum();
    let roll: f64 = sprung.iter().zip(&v.stations).map(|(f, s)| f * s.ly).sum();
    assert!(pitch.abs() < 1e-6 && roll.abs() < 1e-6);
    // Symmetric truck: m g b / (2 (a + b)) = 49050 N per front sprung corner.
    assert!((sprung[0] - 49050.0).abs() < 1e-6 && (sprung[2] - 68670.0).abs() < 1e-6);
}
