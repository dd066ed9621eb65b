//! The linearised plant against matrices assembled from the parameters, and
//! its modes.

mod common;

use common::{flat_params, kinematics, linear_mkc, NO_FORCE, NO_ROAD};
use nalgebra::{DMatrix, SymmetricEigen};
use std::f64::consts::PI;
use vehicle_model::{Plant, PlantParams, RoadPoint};

fn linear_params() -> PlantParams {
    let mut p = flat_params(0.0);
    for s in &mut p.vehicle.stations {
        s.cb = 0.0;
        s.cc = 0.0;
    }
    p
}

/// Central-difference Jacobian of the model's own right-hand side at the
/// equilibrium: states (14 columns), forces (4), road heights (4).
fn numerical_jacobian(plant: &Plant) -> (DMatrix<f64>, DMatrix<f64>, DMatrix<f64>) {
    let d = 1e-6;
    let f = |x: &[f64; 14], u: &[f64; 4], r: &[RoadPoint; 4]| plant.derivatives(0.0, x, u, r);
    let mut ja = DMatrix::zeros(14, 14);
    for j in 0..14 {
        let mut xp = [0.0; 14];
        let mut xm = [0.0; 14];
        xp[j] = d;
        xm[j] = -d;
        let (fp, fm) = (f(&xp, &NO_FORCE, &NO_ROAD), f(&xm, &NO_FORCE, &NO_ROAD));
        for i in 0..14 {
            ja[(i, j)] = (fp[i] - fm[i]) / (2.0 * d);
        }
    }
    let x0 = [0.0; 14];
    let mut jb = DMatrix::zeros(14, 4);
    let mut jr = DMatrix::zeros(14, 4);
    for j in 0..4 {
        let (mut up, mut um) = (NO_FORCE, NO_FORCE);
        up[j] = 1.0;
        um[j] = -1.0;
        let (fp, fm) = (f(&x0, &up, &NO_ROAD), f(&x0, &um, &NO_ROAD));
        let (mut rp, mut rm) = (NO_ROAD, NO_ROAD);
        rp[j].z = d;
        rm[j].z = -d;
        let (gp, gm) = (f(&x0, &NO_FORCE, &rp), f(&x0, &NO_FORCE, &rm));
        for i in 0..14 {
            jb[(i, j)] = (fp[i] - fm[i]) / 2.0;
            jr[(i, j)] = (gp[i] - gm[i]) / (2.0 * d);
        }
    }
    (ja, jb, jr)
}

fn assert_close(name: &str, got: &DMatrix<f64>, want: &DMatrix<f64>) {
    let scale = want.amax();
    for i in 0..want.nrows() {
        for j in 0..want.ncols() {
            let (g, w) = (got[(i, j)], want[(i, j)]);
            assert!(
                (g - w).abs() <= 1e-6 * w.abs() + 1e-12 * scale,
                "{name}[{i},{j}]: model {g} vs assembled {w}"
            );
        }
    }
}

#[test]
fn jacobian_equals_assembled_linear_model() {
    let p = linear_params();
    let plant = Plant::new(p.clone()).expect("valid");
    let (ja, jb, jr) = numerical_jacobian(&plant);

    let (m, k, c) = linear_mkc(&p);
    let minv = m.clone().try_inverse().expect("diagonal mass");
    let mut a = DMatrix::zeros(14, 14);
    a.view_mut((0, 7), (7, 7)).copy_from(&DMatrix::identity(7, 7));
    a.view_mut((7, 0), (7, 7)).copy_from(&(-&minv * &k));
    a.view_mut((7, 7), (7, 7)).copy_from(&(-&minv * &c));
    assert_close("A", &ja, &a);

    // Actuator i pushes the body up and its wheel down: generalized force T_i'.
    let t = kinematics(&p);
    let mut b = DMatrix::zeros(14, 4);
    b.view_mut((7, 0), (7, 4)).copy_from(&(&minv * t.transpose()));
    assert_close("B", &jb, &b);

    let mut r = DMatrix::zeros(14, 4);
    for (i, s) in p.vehicle.stations.iter().enumerate() {
        r[(10 + i, i)] = s.kw / s.mu;
    }
    assert_close("road", &jr, &r);
}

#[test]
fn modes_in_the_expected_bands() {
    let p = linear_params();
    let plant = Plant::new(p.clone()).expect("valid");
    let (ja, _, _) = numerical_jacobian(&plant);

    // Damped system: seven stable oscillatory pairs.
    let eig = ja.complex_eigenvalues();
    let mut freqs: Vec<f64> = eig
        .iter()
        .inspect(|l| assert!(l.re < 0.0, "unstable eigenvalue {l}"))
        .filter(|l| l.im > 0.0)
        .map(|l| l.norm() / (2.0 * PI))
        .collect();
    freqs.sort_by(f64::total_cmp);
    println!("|lambda|/2pi of the linearised model, Hz: {freqs:.3?}");
    assert_eq!(freqs.len(), 7, "seven underdamped pairs");
    assert!(freqs[..3].iter().all(|f| (1.1..=1.5).contains(f)), "{freqs:?}");
    assert!(freqs[3..].iter().all(|f| (7.0..=10.0).contains(f)), "{freqs:?}");

    // Undamped modes, named by where their kinetic energy sits: K v = w^2 M v
    // in mass-weighted coordinates u = M^(1/2) v, energy share of dof j = u_j^2.
    let (m, k, _) = linear_mkc(&p);
    let mh = m.map_diagonal(|x| 1.0 / x.sqrt());
    let mh = DMatrix::from_diagonal(&mh);
    let sym = &mh * k * &mh;
    let se = SymmetricEigen::new(sym);
    let mut body = [None::<f64>; 3];
    let mut hop = Vec::new();
    for (n, w2) in se.eigenvalues.iter().enumerate() {
        let u = se.eigenvectors.column(n);
        let f = w2.sqrt() / (2.0 * PI);
        let share: Vec<f64> = u.iter().map(|x| x * x).collect();
        let body_share: f64 = share[..3].iter().sum();
        if body_share > 0.5 {
            let dof = (0..3)
                .max_by(|&i, &j| share[i].total_cmp(&share[j]))
                .expect("three dofs");
            assert!(share[dof] > 0.5, "mixed body mode at {f} Hz: {share:?}");
            assert!(body[dof].is_none(), "two modes dominated by dof {dof}");
            body[dof] = Some(f);
        } else {
            hop.push(f);
        }
    }
    let [heave, pitch, roll] = body.map(|f| f.expect("each body dof has a mode"));
    hop.sort_by(f64::total_cmp);
    println!("undamped: heave {heave:.3} Hz, pitch {pitch:.3} Hz, roll {roll:.3} Hz, wheel hop {hop:.3?} Hz");
    for f in [heave, pitch, roll] {
        assert!((1.1..=1.5).contains(&f), "body mode {f} Hz");
    }
    assert_eq!(hop.len(), 4);
    for f in hop {
        assert!((7.0..=10.0).contains(&f), "wheel hop {f} Hz");
    }
}
