//! Helpers shared by the integration tests. Everything here is derived from
//! the parameters directly, never from the model code under test.
#![allow(dead_code)]

use nalgebra::DMatrix;
use vehicle_model::{PlantParams, RoadPoint, RoadSource};

pub const NO_ROAD: [RoadPoint; 4] = [RoadPoint { z: 0.0, vz: 0.0 }; 4];
pub const NO_FORCE: [f64; 4] = [0.0; 4];

/// Defaults with an external (zero) road and the given load ratio.
pub fn flat_params(ratio: f64) -> PlantParams {
    let mut p = PlantParams::default();
    p.road.source = RoadSource::External;
    p.load.ratio = ratio;
    p
}

/// Kinematic matrix T (4 x 7): dy = T q with q = [z, phi, theta, zu1..zu4].
pub fn kinematics(p: &PlantParams) -> DMatrix<f64> {
    let mut t = DMatrix::zeros(4, 7);
    for (i, s) in p.vehicle.stations.iter().enumerate() {
        t[(i, 0)] = 1.0;
        t[(i, 1)] = -s.lx;
        t[(i, 2)] = s.ly;
        t[(i, 3 + i)] = -1.0;
    }
    t
}

/// Linear mass, stiffness and damping matrices (7 x 7) of the nominal plant:
/// M q'' + C q' + K q = 0, from virtual work on dy = T q and the tyres.
pub fn linear_mkc(p: &PlantParams) -> (DMatrix<f64>, DMatrix<f64>, DMatrix<f64>) {
    let v = &p.vehicle;
    let t = kinematics(p);
    let ka = DMatrix::from_diagonal(&nalgebra::DVector::from_iterator(4, v.stations.iter().map(|s| s.ka)));
    let ca = DMatrix::from_diagonal(&nalgebra::DVector::from_iterator(4, v.stations.iter().map(|s| s.ca)));
    let mut k = t.transpose() * ka * &t;
    let mut c = t.transpose() * ca * &t;
    let mut m = DMatrix::zeros(7, 7);
    m[(0, 0)] = v.mass;
    m[(1, 1)] = v.iy;
    m[(2, 2)] = v.ix;
    for (i, s) in v.stations.iter().enumerate() {
        m[(3 + i, 3 + i)] = s.mu;
        k[(3 + i, 3 + i)] += s.kw;
        c[(3 + i, 3 + i)] += s.cw;
    }
    (m, k, c)
}

/// In-place iterative radix-2 FFT (length a power of two).
pub fn fft(re: &mut [f64], im: &mut [f64]) {
    let n = re.len();
    assert!(n.is_power_of_two() && im.len() == n);
    let mut j = 0;
    for i in 1..n {
        let mut bit = n >> 1;
        while j & bit != 0 {
            j ^= bit;
            bit >>= 1;
        }
        j |= bit;
        if i < j {
            re.swap(i, j);
            im.swap(i, j);
        }
    }
    let mut len = 2;
    while len <= n {
        let ang = -2.0 * std::f64::consts::PI / len as f64;
        for start in (0..n).step_by(len) {
            for k in 0..len / 2 {
                let (s, c) = (ang * k as f64).sin_cos();
                let a = start + k;
                let b = a + len / 2;
                let tr = re[b] * c - im[b] * s;
                let ti = re[b] * s + im[b] * c;
                re[b] = re[a] - tr;
                im[b] = im[a] - ti;
                re[a] += tr;
                im[a] += ti;
            }
        }
        len <<= 1;
    }
}

/// One-sided Welch PSD (Hann window, 50 % overlap) of `x` sampled at `fs`.
/// Returns (frequencies, psd).
pub fn welch(x: &[f64], fs: f64, seg: usize) -> (Vec<f64>, Vec<f64>) {
    let win: Vec<f64> = (0..seg)
        .map(|i| 0.5 - 0.5 * (2.0 * std::f64::consts::PI * i as f64 / seg as f64).cos())
        .collect();
    let wss: f64 = win.iter().map(|w| w * w).sum();
    let mut psd = vec![0.0; seg / 2 + 1];
    let mut count = 0;
    let mut start = 0;
    let mut re = vec![0.0; seg];
    let mut im = vec![0.0; seg];
    while start + seg <= x.len() {
        let chunk = &x[start..start + seg];
        let mean = chunk.iter().sum::<f64>() / seg as f64;
        for i in 0..seg {
            re[i] = (chunk[i] - mean) * win[i];
            im[i] = 0.0;
        }
        fft(&mut re, &mut im);
        for (k, p) in psd.iter_mut().enumerate() {
            let scale = if k == 0 || k == seg / 2 { 1.0 } else { 2.0 };
            *p += scale * (re[k] * re[k] + im[k] * im[k]) / (fs * wss);
        }
        count += 1;
        start += seg / 2;
    }
    for p in &mut psd {
        *p /= count as f64;
    }
    let f = (0..=seg / 2).map(|k| k as f64 * fs / seg as f64).collect();
    (f, psd)
}
