//! Generalized commands <-> actuator forces (paper eq. 8 and 25).

/// `M` of equations.md section 2: rows heave, pitch, roll; columns FR, FL,
/// RR, RL.
pub(crate) fn m_matrix(lx: &[f64; 4], ly: &[f64; 4]) -> [[f64; 4]; 3] {
    let mut m = [[0.0; 4]; 3];
    for i in 0..4 {
        m[0][i] = 1.0;
        m[1][i] = -lx[i];
        m[2][i] = ly[i];
    }
    m
}

pub(crate) fn mmt_and_det(lx: &[f64; 4], ly: &[f64; 4]) -> ([[f64; 3]; 3], f64) {
    let m = m_matrix(lx, ly);
    let mut a = [[0.0; 3]; 3];
    for r in 0..3 {
        for c in 0..3 {
            a[r][c] = (0..4).map(|i| m[r][i] * m[c][i]).sum();
        }
    }
    let det = a[0][0] * (a[1][1] * a[2][2] - a[1][2] * a[2][1]) - a[0][1] * (a[1][0] * a[2][2] - a[1][2] * a[2][0])
        + a[0][2] * (a[1][0] * a[2][1] - a[1][1] * a[2][0]);
    (a, det)
}

/// `pinv(M) = M'(M M')^-1`; `None` when `M M'` cannot be inverted.
pub(crate) fn pinv(lx: &[f64; 4], ly: &[f64; 4]) -> Option<[[f64; 3]; 4]> {
    let m = m_matrix(lx, ly);
    let (a, _) = mmt_and_det(lx, ly);
    let a = nalgebra::Matrix3::from_fn(|r, c| a[r][c]);
    // Cholesky is the right tool for the symmetric positive-definite M M'
    // and reports failure instead of returning garbage.
    let inv = a.cholesky()?.inverse();
    let mut p = [[0.0; 3]; 4];
    for (i, row) in p.iter_mut().enumerate() {
        for (c, out) in row.iter_mut().enumerate() {
            *out = (0..3).map(|k| m[k][i] * inv[(k, c)]).sum();
        }
    }
    Some(p)
}
