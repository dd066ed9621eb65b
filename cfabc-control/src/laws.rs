//! Pure pieces of the control laws, exposed so that they can be tested on
//! their own.

/// `sig(y) = sign(y) |y|^(1/3)`, the odd cube root of the finite-time terms.
///
/// The learning law evaluates it for every RBF weight at every RK4 stage, hundreds of
/// times per communication step, and the correctly rounded `f64::cbrt` that Rust links
/// into a cdylib took a third of the coupled run. This version is an exponent-bit first
/// guess refined by two Halley steps and one Newton step: within 2 ulp of `cbrt`, about
/// 1.6 times faster in the controller step, and built from IEEE arithmetic only, so it
/// gives the same bits on every platform.
#[inline]
pub fn sig(y: f64) -> f64 {
    let x = y.abs();
    // Zero, subnormals, infinities and NaN: the bit trick needs a normal number, and
    // these are rare enough for the library routine.
    if !(f64::MIN_POSITIVE..f64::INFINITY).contains(&x) {
        return y.cbrt();
    }
    // Dividing the biased exponent by three (with a bias correction) lands within a few
    // per cent of the root.
    let mut r = f64::from_bits(x.to_bits() / 3 + 0x2a9f_7893_782d_a1ce);
    for _ in 0..2 {
        let r3 = r * r * r;
        r *= (r3 + 2.0 * x) / (2.0 * r3 + x);
    }
    r -= (r * r * r - x) / (3.0 * r * r);
    r.copysign(y)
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

#[cfg(test)]
mod sig_tests {
    use super::sig;

    fn ulps(a: f64, b: f64) -> u64 {
        (a.to_bits() as i64 - b.to_bits() as i64).unsigned_abs()
    }

    #[test]
    fn matches_the_library_cube_root_within_two_ulp() {
        // A deterministic sweep over 600 decades of magnitude, both signs.
        let mut worst = 0;
        let mut x = 1e-300_f64;
        while x < 1e300 {
            for y in [x, -x, x * 1.618_033_988_749_895, -x * std::f64::consts::E] {
                worst = worst.max(ulps(sig(y), y.cbrt()));
            }
            x *= 1.013;
        }
        assert!(worst <= 2, "worst error {worst} ulp");
    }

    #[test]
    fn edge_cases_follow_cbrt() {
        assert_eq!(sig(0.0).to_bits(), 0.0f64.to_bits());
        assert_eq!(sig(-0.0).to_bits(), (-0.0f64).to_bits());
        assert_eq!(sig(8.0), 2.0);
        assert_eq!(sig(-27.0), -3.0);
        assert_eq!(sig(f64::INFINITY), f64::INFINITY);
        assert!(sig(f64::NAN).is_nan());
        assert_eq!(sig(1e-310), 1e-310f64.cbrt());
    }
}
