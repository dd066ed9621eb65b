//! Unit tests of the control laws, the parameters and the step contract.

// Index loops over matrix rows and columns read like the equations.
#![allow(clippy::needless_range_loop)]

mod common;

use cfabc_control::*;
use common::rigid::RigidBody;

fn params(mode: Mode) -> ControllerParams {
    ControllerParams {
        mode,
        ..ControllerParams::default()
    }
}

fn invalid_name(p: &ControllerParams) -> String {
    match p.validate() {
        Err(ControlError::InvalidParameter { name, .. }) => name,
        other => panic!("expected InvalidParameter, got {other:?}"),
    }
}

/// A deterministic, non-trivial measurement.
fn meas_at(t: f64) -> Measurements {
    Measurements {
        z: 0.01 * (1.3 * t).sin(),
        vz: 0.013 * (1.3 * t).cos(),
        pitch: 0.002 * (0.7 * t).sin(),
        pitch_rate: 0.0014 * (0.7 * t).cos(),
        roll: -0.003 * (2.1 * t).sin(),
        roll_rate: -0.0063 * (2.1 * t).cos(),
        deflection: [0.01, -0.004, 0.006, 0.002],
        reference: [[0.0; 3]; 3],
    }
}

#[test]
fn mode_conversions() {
    for (i, m) in [Mode::Passive, Mode::Cbc, Mode::Cfabc, Mode::CfabcLeso]
        .into_iter()
        .enumerate()
    {
        assert_eq!(Mode::try_from(i as i32), Ok(m));
        assert_eq!(m as i32, i as i32);
    }
    for (i, m) in [ReferenceMode::Zero, ReferenceMode::Terrain, ReferenceMode::External]
        .into_iter()
        .enumerate()
    {
        assert_eq!(ReferenceMode::try_from(i as i32), Ok(m));
    }
    assert!(matches!(
        Mode::try_from(4),
        Err(ControlError::InvalidChoice {
            name: "mode",
            value: 4,
            ..
        })
    ));
    assert!(matches!(
        ReferenceMode::try_from(-1),
        Err(ControlError::InvalidChoice {
            name: "reference.mode",
            ..
        })
    ));
}

#[test]
fn defaults_are_the_parameter_table() {
    let p = ControllerParams::default();
    p.validate().unwrap();
    assert_eq!(p.nominal.mass, 24000.0);
    assert_eq!(p.nominal.iy, 1.5e5);
    assert_eq!(p.nominal.ix, 2.4e4);
    assert_eq!(p.nominal.lx, [2.8, 2.8, -2.0, -2.0]);
    assert_eq!(p.nominal.ly, [-1.0, 1.0, -1.0, 1.0]);
    assert_eq!(p.nominal.ka, [4.5e5, 4.5e5, 6e5, 6e5]);
    assert_eq!(p.nominal.ca, [2.4e4, 2.4e4, 3.2e4, 3.2e4]);
    let u_max = [2e5, 2e5, 1e5];
    let scales = [(0.08, 0.4), (0.02, 0.15), (0.02, 0.15)];
    for (c, g) in p.channels.iter().enumerate() {
        assert_eq!((g.k1, g.kb1, g.k2, g.kb2), (3.0, 6.0, 0.02, 0.02));
        assert_eq!((g.a1, g.a2, g.wn, g.zeta), (2.0, 5.0, 60.0, 0.9));
        assert_eq!((g.zw, g.xi, g.gamma, g.chi), (5.0, 2.0, 0.01, 0.001));
        assert_eq!((g.psi1, g.psi2, g.cbc_k1, g.cbc_kb1), (40.0, 0.5, 3.0, 6.0));
        assert_eq!(g.u_max, u_max[c]);
        assert_eq!((g.rbf_scale_x, g.rbf_scale_v), scales[c]);
    }
    assert_eq!(
        p.rbf,
        RbfLayout {
            nodes_per_axis: 5,
            span: 1.0,
            width: 1.0
        }
    );
    assert_eq!(p.leso_bandwidth, 100.0);
    assert_eq!(p.actuator_rating, 80e3);
    assert_eq!(p.reference_cutoff, 0.3);
    assert!(!p.cancel_nominal);
    assert_eq!(p.mode, Mode::Cfabc);
    assert_eq!(p.reference_mode, ReferenceMode::Terrain);
}

#[test]
fn validation_names_the_parameter() {
    let base = ControllerParams::default();

    let mut p = base.clone();
    p.nominal.mass = -1.0;
    assert_eq!(invalid_name(&p), "nominal.mass");
    let mut p = base.clone();
    p.nominal.iy = 0.0;
    assert_eq!(invalid_name(&p), "nominal.Iy");
    let mut p = base.clone();
    p.nominal.ix = f64::INFINITY;
    assert_eq!(invalid_name(&p), "nominal.Ix");
    let mut p = base.clone();
    p.nominal.ka[2] = -5.0;
    assert_eq!(invalid_name(&p), "nominal.ka[3]");
    let mut p = base.clone();
    p.nominal.ly[3] = f64::NAN;
    assert_eq!(invalid_name(&p), "nominal.ly[4]");

    let mut p = base.clone();
    p.nominal.lx = [1.0; 4];
    assert_eq!(invalid_name(&p), "nominal.lx");
    let mut p = base.clone();
    p.nominal.ly = [0.5; 4];
    assert_eq!(invalid_name(&p), "nominal.ly");
    // Collinear stations: y = x.
    let mut p = base.clone();
    p.nominal.lx = [1.0, 2.0, 3.0, 4.0];
    p.nominal.ly = [1.0, 2.0, 3.0, 4.0];
    assert_eq!(invalid_name(&p), "nominal.ly");

    let mut p = base.clone();
    p.channels[1].kb1 = -1.0;
    assert_eq!(invalid_name(&p), "pitch.kb1");
    let mut p = base.clone();
    p.channels[2].u_max = 0.0;
    assert_eq!(invalid_name(&p), "roll.uMax");
    let mut p = base.clone();
    p.channels[0].cbc_kb1 = f64::NAN;
    assert_eq!(invalid_name(&p), "heave.cbcKb1");
    let mut p = base.clone();
    p.channels[0].rbf_scale_v = 0.0;
    assert_eq!(invalid_name(&p), "heave.rbfScaleV");
    let mut p = base.clone();
    p.channels[0].wn = 0.0;
    assert_eq!(invalid_name(&p), "heave.wn");

    let mut p = base.clone();
    p.rbf.nodes_per_axis = 0;
    assert_eq!(invalid_name(&p), "rbf.nodesPerAxis");
    let mut p = base.clone();
    p.rbf.nodes_per_axis = 1000;
    assert_eq!(invalid_name(&p), "rbf.nodesPerAxis");
    let mut p = base.clone();
    p.rbf.width = 0.0;
    assert_eq!(invalid_name(&p), "rbf.width");
    let mut p = base.clone();
    p.leso_bandwidth = -100.0;
    assert_eq!(invalid_name(&p), "leso.bandwidth");
    let mut p = base.clone();
    p.reference_cutoff = 0.0;
    assert_eq!(invalid_name(&p), "reference.cutoff");
    let mut p = base.clone();
    p.actuator_rating = f64::NAN;
    assert_eq!(invalid_name(&p), "actuator.rating");
    let mut p = base.clone();
    p.step = 0.0;
    assert_eq!(invalid_name(&p), "controller.step");
    let mut p = base.clone();
    p.step = 0.05; // 5 x the LESO time constant
    assert_eq!(invalid_name(&p), "controller.step");

    // The clip switches off with a non-positive or infinite rating.
    for rating in [0.0, -1.0, f64::INFINITY] {
        let p = ControllerParams {
            actuator_rating: rating,
            ..base.clone()
        };
        p.validate().unwrap();
        assert!(!p.rating_enabled());
    }
    assert!(base.rating_enabled());

    let err = Controller::new(ControllerParams {
        step: -1.0,
        ..base.clone()
    })
    .unwrap_err();
    let text = err.to_string();
    assert!(text.contains("controller.step") && text.contains("-1"), "{text}");
}

#[test]
fn allocation_is_a_right_inverse() {
    let geometries = [
        ([2.8, 2.8, -2.0, -2.0], [-1.0, 1.0, -1.0, 1.0]),
        ([3.1, 2.9, -1.7, -2.2], [-1.05, 0.95, -0.9, 1.1]),
    ];
    for (lx, ly) in geometries {
        let mut p = ControllerParams::default();
        p.nominal.lx = lx;
        p.nominal.ly = ly;
        let ctl = Controller::new(p).unwrap();
        let m = ctl.m_matrix();
        let pinv = ctl.pinv_m();
        for i in 0..4 {
            assert_eq!(m[0][i], 1.0);
            assert_eq!(m[1][i], -lx[i]);
            assert_eq!(m[2][i], ly[i]);
        }
        for r in 0..3 {
            for c in 0..3 {
                let v: f64 = (0..4).map(|i| m[r][i] * pinv[i][c]).sum();
                let expect = if r == c { 1.0 } else { 0.0 };
                assert!((v - expect).abs() < 1e-12, "M pinv(M)[{r}][{c}] = {v}");
            }
        }
    }
}

#[test]
fn cbc_derivative_matches_finite_difference() {
    let (k1, kb1) = (6.0, 12.0);
    let x = |t: f64| 0.05 * (3.0 * t).sin() + 0.01 * t * t;
    let v = |t: f64| 0.15 * (3.0 * t).cos() + 0.02 * t;
    let xd = |t: f64| [0.02 * (2.0 * t).cos(), -0.04 * (2.0 * t).sin(), -0.08 * (2.0 * t).cos()];
    let alpha = |t: f64| {
        let r = xd(t);
        cbc_virtual_control(k1, x(t), v(t), r[0], r[1], r[2])
    };
    let dt = 1e-5;
    for k in 0..50 {
        let t = 0.1 * k as f64;
        let fd = (alpha(t + dt).alpha - alpha(t - dt).alpha) / (2.0 * dt);
        let an = alpha(t).alpha_dot;
        assert!((fd - an).abs() < 1e-8, "t = {t}: fd {fd} vs analytic {an}");
    }
    // The command built on it: U = (1/beta)(-F - kb1 s - e + alpha').
    let beta = 1.0 / 24000.0;
    let r = xd(0.3);
    let cmd = cbc_command(k1, kb1, beta, 0.5, x(0.3), v(0.3), r);
    let a = alpha(0.3);
    let e = x(0.3) - r[0];
    let s = v(0.3) - a.alpha;
    assert_eq!(cmd.e, e);
    assert_eq!(cmd.s, s);
    assert!((cmd.u - (-0.5 - kb1 * s - e + a.alpha_dot) / beta).abs() < 1e-9);
}

#[test]
fn sig_and_saturation() {
    assert_eq!(sig(8.0), 2.0);
    assert_eq!(sig(-27.0), -3.0);
    assert_eq!(sig(0.0), 0.0);
    assert!((sig(1e-6) - 1e-2).abs() < 1e-15);
    assert_eq!(saturate(5.0, 2.0), (2.0, true));
    assert_eq!(saturate(-5.0, 2.0), (-2.0, true));
    assert_eq!(saturate(1.5, 2.0), (1.5, false));
    assert_eq!(saturate(2.0, 2.0), (2.0, false));
}

#[test]
fn rbf_grid_and_separable_basis() {
    let ctl = Controller::new(ControllerParams::default()).unwrap();
    assert_eq!(ctl.rbf_axis_centres(), &[-1.0, -0.5, 0.0, 0.5, 1.0]);
    let mut h = [0.0; 25];
    assert!(ctl.rbf_basis(0, 0.0, 0.0, &mut h));
    assert_eq!(h[12], 1.0); // centre (0, 0)
    assert!((h[0] - (-2.0f64).exp()).abs() < 1e-15); // centre (-1, -1)
    assert!(!ctl.rbf_basis(3, 0.0, 0.0, &mut h));
    assert!(!ctl.rbf_basis(0, 0.0, 0.0, &mut h[..24]));
    // Scaling: x = 0.04 m is X = 0.5 in heave, node (0.5, 0) is j = 3*5+2.
    assert!(ctl.rbf_basis(0, 0.04, 0.0, &mut h));
    assert!((h[17] - 1.0).abs() < 1e-15);

    // The separable evaluation inside the step agrees with the direct one.
    let mut ctl = Controller::new(params(Mode::Cfabc)).unwrap();
    let h_step = 1e-3;
    for k in 0..300 {
        ctl.step(k as f64 * h_step, h_step, &meas_at(k as f64 * h_step))
            .unwrap();
    }
    let before = ctl.clone();
    let m = meas_at(0.3);
    ctl.step(0.3, h_step, &m).unwrap();
    let q = [(m.z, m.vz), (m.pitch, m.pitch_rate), (m.roll, m.roll_rate)];
    for (c, (x, v)) in q.into_iter().enumerate() {
        assert!(before.rbf_basis(c, x, v, &mut h));
        let w = before.weights(c).unwrap();
        assert!(w.iter().any(|w| *w != 0.0));
        let direct: f64 = w.iter().zip(&h).map(|(w, h)| w * h).sum();
        let got = ctl.outputs().channels[c].network;
        assert!((direct - got).abs() <= 1e-12 * direct.abs().max(1e-12));
    }
}

#[test]
fn wheel_plane_matches_the_spec_formulas() {
    let ctl = Controller::new(ControllerParams::default()).unwrap();
    let m = meas_at(0.7);
    let (a, b, w) = (2.8, 2.0, 1.0);
    let lx = [2.8, 2.8, -2.0, -2.0];
    let ly = [-1.0, 1.0, -1.0, 1.0];
    let zu: Vec<f64> = (0..4)
        .map(|i| m.z - lx[i] * m.pitch + ly[i] * m.roll - m.deflection[i])
        .collect();
    let front = 0.5 * (zu[0] + zu[1]);
    let rear = 0.5 * (zu[2] + zu[3]);
    let left = 0.5 * (zu[1] + zu[3]);
    let right = 0.5 * (zu[0] + zu[2]);
    let expect = [
        (b * front + a * rear) / (a + b),
        -(front - rear) / (a + b),
        (left - right) / (2.0 * w),
    ];
    let got = ctl.wheel_plane(&m);
    for c in 0..3 {
        assert!((got[c] - expect[c]).abs() < 1e-15, "{c}: {got:?} vs {expect:?}");
    }
}

#[test]
fn nominal_part_and_beta() {
    let ctl = Controller::new(ControllerParams::default()).unwrap();
    assert_eq!(ctl.beta(0), 1.0 / 24000.0);
    assert_eq!(ctl.beta(1), 1.0 / 1.5e5);
    assert_eq!(ctl.beta(2), 1.0 / 2.4e4);
    assert!(ctl.beta(3).is_nan());
    let f = ctl.nominal_f(0, 0.01, 0.1);
    assert!((f - -(2.1e6 * 0.01 + 1.12e5 * 0.1) / 24000.0).abs() < 1e-12);
    let kp = 2.0 * 2.8 * 2.8 * 4.5e5 + 2.0 * 2.0 * 2.0 * 6e5;
    let cp = 2.0 * 2.8 * 2.8 * 2.4e4 + 2.0 * 2.0 * 2.0 * 3.2e4;
    assert!((ctl.nominal_f(1, 0.01, 0.1) - -(kp * 0.01 + cp * 0.1) / 1.5e5).abs() < 1e-12);
    assert!((ctl.nominal_f(2, 0.01, 0.1) - -(2.1e6 * 0.01 + 1.12e5 * 0.1) / 2.4e4).abs() < 1e-12);
    // F is f_q only when cancelNominal is set.
    assert_eq!(ctl.control_f(0, 0.01, 0.1), 0.0);
    let ctl2 = Controller::new(ControllerParams {
        cancel_nominal: true,
        ..ControllerParams::default()
    })
    .unwrap();
    assert_eq!(ctl2.control_f(0, 0.01, 0.1), f);
    assert!(ctl.nominal_f(3, 0.0, 0.0).is_nan());
}

#[test]
fn step_rejects_bad_steps_and_inputs_without_changing_anything() {
    let mut ctl = Controller::new(params(Mode::Cfabc)).unwrap();
    assert_eq!(ctl.outputs(), &ControlOutputs::default());
    assert!(!ctl.is_initialized());
    let h = 1e-3;
    for k in 0..200 {
        ctl.step(k as f64 * h, h, &meas_at(k as f64 * h)).unwrap();
    }
    let snapshot = postcard::to_allocvec(&ctl).unwrap();

    for bad_h in [0.0, -1e-3, f64::NAN, f64::INFINITY] {
        let err = ctl.step(0.2, bad_h, &meas_at(0.2)).unwrap_err();
        assert!(matches!(err, ControlError::InvalidStep { .. }), "{err}");
    }
    assert!(matches!(
        ctl.step(f64::NAN, h, &meas_at(0.2)),
        Err(ControlError::InvalidStep { .. })
    ));

    let base = meas_at(0.2);
    type Spoil = Box<dyn Fn(&mut Measurements)>;
    let cases: Vec<(&str, Spoil)> = vec![
        ("body.z", Box::new(|m| m.z = f64::NAN)),
        ("body.vz", Box::new(|m| m.vz = f64::INFINITY)),
        ("body.pitch", Box::new(|m| m.pitch = f64::NAN)),
        ("body.pitchRate", Box::new(|m| m.pitch_rate = f64::NAN)),
        ("body.roll", Box::new(|m| m.roll = f64::NEG_INFINITY)),
        ("body.rollRate", Box::new(|m| m.roll_rate = f64::NAN)),
        ("suspension[1].deflection", Box::new(|m| m.deflection[0] = f64::NAN)),
        ("suspension[4].deflection", Box::new(|m| m.deflection[3] = f64::NAN)),
    ];
    for (name, spoil) in &cases {
        let mut m = base;
        spoil(&mut m);
        match ctl.step(0.2, h, &m) {
            Err(ControlError::NonFiniteInput { name: n, time, .. }) => {
                assert_eq!(&n, name);
                assert_eq!(time, 0.2);
            }
            other => panic!("{name}: {other:?}"),
        }
    }
    // An input so large that the command overflows: refused, named.
    let mut m = base;
    m.vz = 1e305;
    match ctl.step(0.2, h, &m) {
        Err(ControlError::NonFiniteState { name, time, .. }) => {
            assert_eq!(name, "heave.u");
            assert_eq!(time, 0.2);
        }
        other => panic!("{other:?}"),
    }
    // External reference inputs are only read in the external mode.
    let mut m = base;
    m.reference[1][2] = f64::NAN;
    let mut probe = ctl.clone();
    probe.step(0.2, h, &m).unwrap();

    assert_eq!(postcard::to_allocvec(&ctl).unwrap(), snapshot);

    let mut ext = Controller::new(ControllerParams {
        reference_mode: ReferenceMode::External,
        ..ControllerParams::default()
    })
    .unwrap();
    match ext.step(0.0, h, &m) {
        Err(ControlError::NonFiniteInput { name, .. }) => assert_eq!(name, "reference.pitchAcc"),
        other => panic!("{other:?}"),
    }
    assert!(!ext.is_initialized());
}

#[test]
fn last_substep_is_exact() {
    // A step shorter than controller.step is one substep of exactly h, so
    // it must equal a controller whose internal step is h.
    let h = 4e-4;
    let mut a = Controller::new(ControllerParams {
        step: 1e-3,
        ..ControllerParams::default()
    })
    .unwrap();
    let mut b = Controller::new(ControllerParams {
        step: h,
        ..ControllerParams::default()
    })
    .unwrap();
    for k in 0..500 {
        let t = k as f64 * h;
        a.step(t, h, &meas_at(t)).unwrap();
        b.step(t, h, &meas_at(t)).unwrap();
    }
    assert_eq!(a.outputs(), b.outputs());
    assert_eq!(a.weights(0), b.weights(0));

    // 2.5 internal steps converge to the finely integrated result. With the
    // non-Lipschitz sig() terms off, at the order of RK4: halving
    // controller.step cuts the error by about 16 (sig() costs some order,
    // as any fixed-step scheme would lose on a cube root through zero).
    let h = 2.5e-3;
    let run = |step: f64, smooth: bool| {
        let mut p = ControllerParams {
            step,
            ..ControllerParams::default()
        };
        if smooth {
            for g in &mut p.channels {
                g.chi = 0.0;
                g.psi2 = 0.0;
                g.k2 = 0.0;
            }
        }
        let mut ctl = Controller::new(p).unwrap();
        for k in 0..400 {
            let t = k as f64 * h;
            ctl.step(t, h, &meas_at(t)).unwrap();
        }
        ctl.outputs().channels.map(|c| c.u)
    };
    let fine = run(1e-5, false);
    let coarse = run(1e-3, false);
    for c in 0..3 {
        let d = (coarse[c] - fine[c]).abs();
        assert!(d < 1e-5 * fine[c].abs().max(1.0), "{c}: {} vs {}", coarse[c], fine[c]);
    }
    let fine = run(1e-5, true);
    let e1 = run(1e-3, true);
    let e2 = run(5e-4, true);
    for c in 0..3 {
        let d1 = (e1[c] - fine[c]).abs();
        let d2 = (e2[c] - fine[c]).abs();
        assert!(d2 * 12.0 < d1, "{c}: errors {d1} and {d2}");
    }
}

/// Drives a controller the way the FMI runtime does: the master's clock is
/// `t0 + k h` (or `t += h`), the FMU's clock is where the last step ended, and
/// the model is asked to integrate from the FMU's clock to the master's
/// `t + h`. Returns the substeps taken over `steps` steps.
fn substeps_under_a_master(step: f64, h: f64, t0: f64, accumulate: bool, steps: usize) -> u64 {
    let mut ctl = Controller::new(ControllerParams {
        step,
        ..ControllerParams::default()
    })
    .unwrap();
    let (mut master, mut fmu_time) = (t0, t0);
    let mut total = 0;
    for k in 0..steps {
        let end = master + h;
        ctl.step(fmu_time, end - fmu_time, &meas_at(master - t0)).unwrap();
        total += ctl.last_substeps();
        fmu_time = end;
        master = if accumulate {
            master + h
        } else {
            t0 + (k + 1) as f64 * h
        };
    }
    total
}

#[test]
fn a_whole_number_of_internal_steps_takes_exactly_that_many_substeps() {
    // From t = 8 s on, rounding made about a quarter of 1 ms steps come out a
    // few ulp long, and each of those took a second substep of ~1e-15 s.
    let n = 20_000;
    for t0 in [0.0, 8.0, 1e3, 1e6] {
        for accumulate in [false, true] {
            let got = substeps_under_a_master(1e-3, 1e-3, t0, accumulate, n);
            assert_eq!(got, n as u64, "t0 = {t0}, accumulate = {accumulate}");
        }
    }
    // A multiple of the internal step: 5 substeps per step.
    for t0 in [0.0, 1e6] {
        assert_eq!(
            substeps_under_a_master(1e-3, 5e-3, t0, false, 2_000),
            10_000,
            "t0 = {t0}"
        );
    }
    // The fine internal step of the convergence test, at 1e6 s.
    assert_eq!(substeps_under_a_master(1e-5, 1e-3, 1e6, true, 200), 20_000);
}

#[test]
fn a_remainder_is_its_own_substep_and_the_step_lands_exactly() {
    // 0.37 ms: one substep of exactly h (the test above compares it with a
    // controller whose internal step is h); 2.37 ms: two full and one short.
    // A passive controller with the zero reference integrates only the LESO
    // on held inputs, so one step of 2.37 ms must equal 1 ms, 1 ms and the
    // remainder taken one by one, bit for bit: the substeps add up to h.
    let passive = || Controller::new(params(Mode::Passive)).unwrap();
    let m = meas_at(0.4);
    let mut one = passive();
    one.step(0.0, 0.37e-3, &m).unwrap();
    assert_eq!(one.last_substeps(), 1);

    let h = 2.37e-3;
    let mut whole = passive();
    whole.step(0.0, h, &m).unwrap();
    assert_eq!(whole.last_substeps(), 3);
    let mut split = passive();
    for (t, dt) in [(0.0, 1e-3), (1e-3, 1e-3), (2e-3, h - 2e-3)] {
        split.step(t, dt, &m).unwrap();
        assert_eq!(split.last_substeps(), 1);
    }
    for c in 0..3 {
        assert_eq!(whole.channel_states(c), split.channel_states(c), "channel {c}");
    }
    // And it did move: the LESO tracks the held measurement.
    assert_ne!(whole.channel_states(0).unwrap().z2, 0.0);

    // A remainder the master asked for (1e-9 s at t = 0, far above the
    // clock's rounding) is integrated, not merged.
    let mut ctl = passive();
    ctl.step(0.0, 1e-3 + 1e-9, &m).unwrap();
    assert_eq!(ctl.last_substeps(), 2);
    // Not counted before the first step, after a reset, nor saved.
    assert_eq!(passive().last_substeps(), 0);
    let restored: Controller = postcard::from_bytes(&postcard::to_allocvec(&ctl).unwrap()).unwrap();
    assert_eq!(restored.last_substeps(), 0);
    ctl.reset();
    assert_eq!(ctl.last_substeps(), 0);
}

#[test]
fn state_survives_clone_and_serialization() {
    let mut ctl = Controller::new(params(Mode::Cfabc)).unwrap();
    let h = 1e-3;
    for k in 0..300 {
        ctl.step(k as f64 * h, h, &meas_at(k as f64 * h)).unwrap();
    }
    let bytes = postcard::to_allocvec(&ctl).unwrap();
    let mut restored: Controller = postcard::from_bytes(&bytes).unwrap();
    let mut cloned = ctl.clone();
    for k in 300..600 {
        let t = k as f64 * h;
        ctl.step(t, h, &meas_at(t)).unwrap();
        restored.step(t, h, &meas_at(t)).unwrap();
        cloned.step(t, h, &meas_at(t)).unwrap();
    }
    assert_eq!(ctl.outputs(), restored.outputs());
    assert_eq!(ctl.outputs(), cloned.outputs());
    assert_eq!(ctl.channel_states(1), restored.channel_states(1));

    ctl.reset();
    assert!(!ctl.is_initialized());
    assert_eq!(ctl.outputs(), &ControlOutputs::default());
    assert!(ctl.weights(2).unwrap().iter().all(|w| *w == 0.0));
    let mut fresh = Controller::new(params(Mode::Cfabc)).unwrap();
    ctl.step(0.0, h, &meas_at(0.0)).unwrap();
    fresh.step(0.0, h, &meas_at(0.0)).unwrap();
    assert_eq!(ctl.outputs(), fresh.outputs());
}

#[test]
fn a_saved_state_that_does_not_fit_is_refused() {
    // Same field order as the controller's saved form.
    #[derive(serde::Serialize)]
    struct Saved {
        params: ControllerParams,
        state: Vec<f64>,
        initialized: bool,
        outputs: ControlOutputs,
    }
    let good = Controller::new(ControllerParams::default()).unwrap();
    let n = 33 + 3 * 25;
    let bytes = |state: Vec<f64>, params: ControllerParams| {
        postcard::to_allocvec(&Saved {
            params,
            state,
            initialized: true,
            outputs: ControlOutputs::default(),
        })
        .unwrap()
    };
    let ok: Controller = postcard::from_bytes(&bytes(vec![0.0; n], ControllerParams::default())).unwrap();
    assert_eq!(ok.params(), good.params());
    assert!(ok.is_initialized());
    assert!(postcard::from_bytes::<Controller>(&bytes(vec![0.0; n - 1], ControllerParams::default())).is_err());
    let mut nan = vec![0.0; n];
    nan[40] = f64::NAN;
    assert!(postcard::from_bytes::<Controller>(&bytes(nan, ControllerParams::default())).is_err());
    let bad_params = ControllerParams {
        step: -1.0,
        ..ControllerParams::default()
    };
    assert!(postcard::from_bytes::<Controller>(&bytes(vec![0.0; n], bad_params)).is_err());
}

#[test]
fn passive_outputs_nothing_but_the_leso_runs() {
    let mut ctl = Controller::new(params(Mode::Passive)).unwrap();
    let h = 1e-3;
    for k in 0..500 {
        ctl.step(k as f64 * h, h, &meas_at(k as f64 * h)).unwrap();
        assert_eq!(ctl.outputs().force, [0.0; 4]);
    }
    let o = ctl.outputs();
    assert!(o.channels.iter().all(|c| c.u == 0.0 && c.network == 0.0));
    // The LESO sees x'' of the sine: nonzero estimate.
    assert!(o.channels[0].leso.abs() > 1e-3);
    assert!(ctl.weights(0).unwrap().iter().all(|w| *w == 0.0));
}

#[test]
fn saturation_and_rating_are_reported() {
    // A 0.5 m heave error asks for far more than U_max.
    let mut m = meas_at(0.0);
    m.z = -0.5;
    m.deflection = [-0.5; 4];
    let mut ctl = Controller::new(ControllerParams {
        mode: Mode::Cbc,
        reference_mode: ReferenceMode::Zero,
        ..ControllerParams::default()
    })
    .unwrap();
    ctl.step(0.0, 1e-3, &m).unwrap();
    let o = ctl.outputs();
    assert!(o.channels[0].saturated);
    assert_eq!(o.channels[0].u_sat, 2e5);
    assert!(o.channels[0].u > 2e5);
    // 200 kN of heave is 50 kN per actuator on average: within the rating.
    assert!(o.actuator_saturated.iter().all(|s| !s));
    assert_eq!(o.force, o.force_unclipped);

    let mut ctl = Controller::new(ControllerParams {
        mode: Mode::Cbc,
        reference_mode: ReferenceMode::Zero,
        actuator_rating: 30e3,
        ..ControllerParams::default()
    })
    .unwrap();
    ctl.step(0.0, 1e-3, &m).unwrap();
    let o = ctl.outputs();
    for i in 0..4 {
        assert!(o.force[i].abs() <= 30e3);
        assert_eq!(o.actuator_saturated[i], o.force_unclipped[i].abs() > 30e3);
    }
    assert!(o.actuator_saturated.iter().any(|s| *s));
    let applied = ctl.applied_generalized();
    assert!(applied[0] < o.channels[0].u_sat);
}

#[test]
fn rigid_body_overload_every_mode() {
    // Channel form with a known disturbance: the overload on a rigid body.
    let mut sag = [0.0; 4];
    for (k, mode) in [Mode::Passive, Mode::Cbc, Mode::Cfabc, Mode::CfabcLeso]
        .into_iter()
        .enumerate()
    {
        let mut ctl = Controller::new(params(mode)).unwrap();
        let mut body = RigidBody::paper();
        let h = 1e-3;
        for n in 0..10_000 {
            ctl.step(n as f64 * h, h, &body.measurements()).unwrap();
            body.step(h, &ctl.outputs().force);
        }
        sag[k] = body.q[0];
        let o = ctl.outputs();
        // The LESO estimate converges to the true lumped disturbance.
        let u_app = ctl.applied_generalized();
        let truth = ctl.true_lumped_disturbance(0, body.q[0], body.v[0], body.acc[0], u_app[0]);
        assert!(
            (o.channels[0].leso - truth).abs() < 0.02,
            "{mode:?}: {} vs {truth}",
            o.channels[0].leso
        );
        if matches!(mode, Mode::Cfabc | Mode::CfabcLeso) {
            assert!((o.channels[0].network - truth).abs() < 0.3, "{mode:?}");
        }
    }
    // Passive: 0.4 m g / sum ka = 4.48 cm; CBC k1 kb1 + 1 = 19 m/s2 per m of
    // extra stiffness: 94 kN / 2.556 MN/m = 3.7 cm.
    assert!((sag[0] + 0.0448).abs() < 5e-4, "{sag:?}");
    assert!((sag[1] + 0.0369).abs() < 5e-4, "{sag:?}");
    assert!(sag[2].abs() < 3e-3 && sag[3].abs() < 1e-3, "{sag:?}");
}

#[test]
fn terrain_reference_is_minus_3_db_at_the_cutoff() {
    // Body still, wheels moving: the wheel-plane heave is -deflection.
    for (freq, gain) in [(0.3, std::f64::consts::FRAC_1_SQRT_2), (0.01, 1.0)] {
        let mut ctl = Controller::new(params(Mode::Passive)).unwrap();
        let h = 1e-3;
        let a = 0.05;
        let w = 2.0 * std::f64::consts::PI * freq;
        let periods = if freq < 0.1 { 1.0 } else { 10.0 };
        let steps = ((periods + 5.0) / freq / h) as usize;
        let mut peak: f64 = 0.0;
        for k in 0..steps {
            let t = k as f64 * h;
            let m = Measurements {
                deflection: [-a * (w * t).sin(); 4],
                ..Measurements::default()
            };
            ctl.step(t, h, &m).unwrap();
            if t > 5.0 / freq {
                peak = peak.max(ctl.outputs().channels[0].reference.abs());
            }
        }
        assert!((peak / a - gain).abs() < 0.005, "{freq} Hz: gain {}", peak / a);
    }
}

#[test]
fn external_reference_passes_through() {
    let mut ctl = Controller::new(ControllerParams {
        mode: Mode::Cbc,
        reference_mode: ReferenceMode::External,
        ..ControllerParams::default()
    })
    .unwrap();
    let m = Measurements {
        reference: [[0.01, 0.02, 0.3], [0.001, 0.002, 0.03], [-0.002, 0.0, 0.0]],
        ..Measurements::default()
    };
    ctl.step(0.0, 1e-3, &m).unwrap();
    let o = *ctl.outputs();
    for c in 0..3 {
        assert_eq!(o.channels[c].reference, m.reference[c][0]);
        assert_eq!(o.channels[c].reference_rate, m.reference[c][1]);
        let g = &ctl.params().channels[c];
        let expect = cbc_command(g.cbc_k1, g.cbc_kb1, ctl.beta(c), 0.0, 0.0, 0.0, m.reference[c]);
        assert_eq!(o.channels[c].u, expect.u);
    }
    // The command reaches the actuators through pinv(M).
    let applied = ctl.applied_generalized();
    for c in 0..3 {
        assert!((applied[c] - o.channels[c].u_sat).abs() < 1e-9 * o.channels[c].u_sat.abs().max(1.0));
    }
}
