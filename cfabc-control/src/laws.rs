//! Pure pieces of the control laws, exposed so that they can be tested on
//! their own.

/// `sig(y) = sign(y) |y|^(1/3)`, the odd cube root of the finite-time terms.
#[inline]
pub fn sig(y: f64) -> f64 {
    y.cbrt()
}

/// CBC virtual control `alpha` and its analytic time derivative.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct VirtualControl {
    pub alpha: f64,
    pub alpha_dot: f64,
}

/// Equations.md section 7: `alpha = -k1 (x - x_d) + x_d'` and, since
/// `x' = v`, `alpha' = -k1 (v - x_d') + x_d''`. The analytic derivative is
/// what lets CBC do without a command filter.
#[inline]
pub fn cbc_virtual_control(k1: f64, x: f64, v: f64, x_d: f64, x_d_dot: f64, x_d_ddot: f64) -> VirtualControl {
    VirtualControl {
        alpha: -k1 * (x - x_d) + x_d_dot,
        alpha_dot: -k1 * (v - x_d_dot) + x_d_ddot,
    }
}

/// What the CBC law of one channel asks for.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CbcCommand {
    /// Unsaturated generalized command.
    pub u: f64,
    pub e: f64,
    pub s: f64,
}

/// `U = (1/beta)(-F - kb1 s - e + alpha')` with `e = x - x_d`,
/// `s = v - alpha`. `reference` is `[x_d, x_d', x_d'']`; `big_f` is `F(x, v)`.
#[inline]
pub fn cbc_command(k1: f64, kb1: f64, beta: f64, big_f: f64, x: f64, v: f64, reference: [f64; 3]) -> CbcCommand {
    let vc = cbc_virtual_control(k1, x, v, reference[0], reference[1], reference[2]);
    let e = x - reference[0];
    let s = v - vc.alpha;
    CbcCommand {
        u: (-big_f - kb1 * s - e + vc.alpha_dot) / beta,
        e,
        s,
    }
}

/// `sign(u) min(|u|, u_max)` and whether the limit was hit.
#[inline]
pub fn saturate(u: f64, u_max: f64) -> (f64, bool) {
    if u > u_max {
        (u_max, true)
    } else if u < -u_max {
        (-u_max, true)
    } else {
        (u, false)
    }
}
