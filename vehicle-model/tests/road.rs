//! The built-in road: spectrum, correlation, determinism.

mod common;

use common::{welch, NO_FORCE, NO_ROAD};
use std::f64::consts::TAU;
use vehicle_model::{Plant, PlantParams, RoadGenerator, RoadParams};

/// Samples the front tracks on the road grid for `seconds` (grid values:
/// the generator snaps a grid time to its grid point exactly).
fn front_tracks(p: &RoadParams, seconds: f64) -> (Vec<f64>, Vec<f64>) {
    let mut g = RoadGenerator::new(p, [4.8, 4.8], 0.0).expect("valid");
    let n = (seconds / p.sample_step).round() as usize;
    let mut right = Vec::with_capacity(n);
    let mut left = Vec::with_capacity(n);
    for k in 0..n {
        let r = g.sample(k as f64 * p.sample_step);
        right.push(r[0].z);
        left.push(r[1].z);
    }
    (right, left)
}

fn corr(a: &[f64], b: &[f64]) -> f64 {
    let n = a.len() as f64;
    let (ma, mb) = (a.iter().sum::<f64>() / n, b.iter().sum::<f64>() / n);
    let (mut sab, mut saa, mut sbb) = (0.0, 0.0, 0.0);
    for (x, y) in a.iter().zip(b) {
        sab += (x - ma) * (y - mb);
        saa += (x - ma) * (x - ma);
        sbb += (y - mb) * (y - mb);
    }
    sab / (saa * sbb).sqrt()
}

/// Block means of `d` samples, and the power response of that decimator.
fn decimate(x: &[f64], d: usize) -> Vec<f64> {
    x.chunks_exact(d).map(|c| c.iter().sum::<f64>() / d as f64).collect()
}

fn boxcar_gain(f: f64, fs: f64, d: usize) -> f64 {
    let a = std::f64::consts::PI * f / fs;
    if a == 0.0 {
        return 1.0;
    }
    let h = (d as f64 * a).sin() / (d as f64 * a.sin());
    h * h
}

#[test]
fn spectrum_rms_and_correlation() {
    let p = RoadParams::default();
    let v = p.speed;
    let ds = p.sample_step;
    let seconds = 8192.0;
    let (right, left) = front_tracks(&p, seconds);

    // --- white noise recovered from the exact discretisation ---
    // Z[k+1] = e Z[k] + (1 - e)/A * B * w[k], with w ~ N(0, S_w/ds) held.
    let a = TAU * p.nc * v;
    let b = TAU * p.n0 * (p.gq * v).sqrt();
    let e = (-a * ds).exp();
    let hold = (1.0 - e) / a * b;
    let noise = |z: &[f64]| -> Vec<f64> { z.windows(2).map(|w| (w[1] - e * w[0]) / hold).collect() };
    let (wr, wl) = (noise(&right), noise(&left));
    let var = |w: &[f64]| w.iter().map(|x| x * x).sum::<f64>() / w.len() as f64;
    let expected_var = p.noise_intensity / ds;
    let rho_noise = corr(&wl, &wr);
    let rho_tracks = corr(&left, &right);
    println!(
        "noise variance right/left {:.2}/{:.2} (S_w/dt = {expected_var}); correlation of the white noises {rho_noise:.4}, of the filtered tracks {rho_tracks:.4}",
        var(&wr),
        var(&wl)
    );
    for w in [&wr, &wl] {
        assert!((var(w) / expected_var - 1.0).abs() < 0.01, "1/dt scaling of the noise");
    }
    // The spec's rho is on the white noises; the tracks share the filter, so
    // they have the same coefficient, but an 8192 s record of a 2.6 s time
    // constant process pins it only to about +-0.016 (1 sigma).
    assert!((rho_noise - 0.6).abs() <= 0.03, "{rho_noise}");
    assert!((rho_tracks - 0.6).abs() <= 0.1, "{rho_tracks}");

    // --- RMS: S_w B^2 / (2 A) = 3.66e-3 m^2, about 6 cm ---
    let theory_var = p.noise_intensity * b * b / (2.0 * a);
    for z in [&right, &left] {
        let rms = var(z).sqrt();
        println!("track rms {rms:.4} m (theory {:.4} m)", theory_var.sqrt());
        assert!((rms / theory_var.sqrt() - 1.0).abs() < 0.15);
    }

    // --- spatial PSD against Gq n0^2 / (n^2 + nc^2), 0.05..1 1/m ---
    let dec = 8;
    let fs = 1.0 / (ds * dec as f64);
    let seg = 1 << 14;
    let iso = |n: f64| p.gq * p.n0 * p.n0 / (n * n + p.nc * p.nc);
    let mut worst: (f64, f64) = (f64::INFINITY, f64::NEG_INFINITY);
    for z in [&right, &left] {
        let (f, psd) = welch(&decimate(z, dec), fs, seg);
        // Ten log-spaced bands; in each, mean estimate / mean theory.
        let bands = 10;
        for k in 0..bands {
            let lo = 0.05 * 20f64.powf(k as f64 / bands as f64);
            let hi = 0.05 * 20f64.powf((k + 1) as f64 / bands as f64);
            let (mut est, mut th, mut cnt) = (0.0, 0.0, 0);
            for (fi, pi) in f.iter().zip(&psd) {
                let n = fi / v;
                if n >= lo && n < hi {
                    // Temporal one-sided PSD (m^2/Hz) -> spatial: G(n) = G(f) v.
                    est += pi * v / boxcar_gain(*fi, 1.0 / ds, dec);
                    th += iso(n);
                    cnt += 1;
                }
            }
            assert!(cnt >= 8, "band {lo}..{hi} has {cnt} bins");
            let ratio = est / th;
            println!("n = {lo:.3}..{hi:.3} 1/m: PSD ratio {ratio:.3} ({cnt} bins)");
            worst = (worst.0.min(ratio), worst.1.max(ratio));
            assert!((ratio - 1.0).abs() <= 0.10, "band {lo:.3}..{hi:.3}: ratio {ratio}");
        }
    }
    println!("PSD ratio range {:.3}..{:.3}", worst.0, worst.1);
}

#[test]
fn rms_scales_with_road_class() {
    // Gq enters as sqrt(Gq): four times Gq doubles the road.
    let p1 = RoadParams::default();
    let p4 = RoadParams {
        gq: 4.0 * p1.gq,
        ..p1.clone()
    };
    let (r1, _) = front_tracks(&p1, 60.0);
    let (r4, _) = front_tracks(&p4, 60.0);
    for (a, b) in r1.iter().zip(&r4) {
        assert!((2.0 * a - b).abs() <= 1e-12 * b.abs().max(1e-3));
    }
}

/// Runs the plant on the built-in road with communication step `h` and
/// returns the road outputs at the multiples of 0.37 s.
fn road_at_common_times(h: f64, steps_per_mark: usize, marks: usize) -> Vec<[vehicle_model::RoadPoint; 4]> {
    let mut plant = Plant::new(PlantParams::default()).expect("valid");
    let mut out = Vec::new();
    for _ in 0..marks {
        for _ in 0..steps_per_mark {
            plant.step(h, &NO_FORCE, &NO_ROAD).expect("step");
        }
        out.push(plant.outputs().road);
    }
    out
}

#[test]
fn same_seed_same_road_for_any_communication_step() {
    let a = road_at_common_times(1e-3, 370, 6);
    let b = road_at_common_times(0.37e-3, 1000, 6);
    // Bit-identical, rear stations included (they start at 0.864 s).
    assert_eq!(a, b);
    assert!(a[5][2].z != 0.0 && a[5][3].z != 0.0);
    // And equal to the generator queried on its own.
    let mut g = RoadGenerator::new(&RoadParams::default(), [4.8, 4.8], 0.0).expect("valid");
    for (m, r) in a.iter().enumerate() {
        let t = (m + 1) as f64 * 0.37;
        let direct = g.sample(t);
        for i in 0..4 {
            assert_eq!(direct[i].z, r[i].z, "t = {t}, station {i}");
        }
    }
}

#[test]
fn solver_step_does_not_change_the_road() {
    let mut p = PlantParams::default();
    let mut fine = Plant::new(p.clone()).expect("valid");
    p.solver.step = 2.5e-3;
    let mut coarse = Plant::new(p).expect("valid");
    for _ in 0..100 {
        fine.step(1e-2, &NO_FORCE, &NO_ROAD).expect("step");
        coarse.step(1e-2, &NO_FORCE, &NO_ROAD).expect("step");
        assert_eq!(fine.outputs().road, coarse.outputs().road);
    }
    // The substeps also end at the road grid points, so the 2.5 ms solver
    // step integrates 1 ms or shorter pieces and stays close to the 1 ms one
    // (not equal: the 2.5 ms boundaries add splits).
    let (f, c) = (fine.state(), coarse.state());
    for k in 0..14 {
        let tol = if k < 7 { 1e-6 } else { 1e-4 };
        assert!((f[k] - c[k]).abs() < tol, "state {k}: {} vs {}", f[k], c[k]);
    }
}

#[test]
fn start_time_shifts_the_grid() {
    let mut a = Plant::new(PlantParams::default()).expect("valid");
    let mut b = Plant::new(PlantParams::default()).expect("valid");
    b.set_start_time(100.0);
    assert_eq!(b.time(), 100.0);
    for _ in 0..500 {
        a.step(1e-3, &NO_FORCE, &NO_ROAD).expect("step");
        b.step(1e-3, &NO_FORCE, &NO_ROAD).expect("step");
    }
    let (ra, rb) = (a.outputs().road, b.outputs().road);
    for i in 0..2 {
        assert!((ra[i].z - rb[i].z).abs() < 1e-12);
    }
}

#[test]
fn serialized_plant_continues_identically() {
    let mut a = Plant::new(PlantParams::default()).expect("valid");
    for _ in 0..1234 {
        a.step(1e-3, &[1e3, -2e3, 5e2, 0.0], &NO_ROAD).expect("step");
    }
    let bytes = postcard::to_allocvec(&a).expect("serialize");
    let mut b: Plant = postcard::from_bytes(&bytes).expect("deserialize");
    assert_eq!(a, b);
    for _ in 0..1000 {
        a.step(1e-3, &NO_FORCE, &NO_ROAD).expect("step");
        b.step(1e-3, &NO_FORCE, &NO_ROAD).expect("step");
    }
    assert_eq!(a.state(), b.state());
    assert_eq!(a.outputs(), b.outputs());
}
