//! Pure pieces of the control laws, exposed so that they can be tested on
//! their own.

/// `sig(y) = sign(y) |y|^(1/3)`, the odd cube root of the finite-time terms.
///
/// The learning law evaluates it for every RBF weight at every RK4 stage, hundreds of
/// times per communication step, and the platform libm's `f64::cbrt` took a third of the
/// coupled run. This version is an exponent-bit first guess refined by two Halley steps
/// and one Newton step: under 1 ulp from the exact root (0.95 at worst on the test grids),
/// about 1.6 times faster in the controller step, and built from IEEE arithmetic only,
/// with no call into the platform libm even for the special values, so it gives the same
/// bits on every platform.
#[inline]
pub fn sig(y: f64) -> f64 {
    let x = y.abs();
    if (f64::MIN_POSITIVE..f64::INFINITY).contains(&x) {
        return cbrt_normal(x).copysign(y);
    }
    // Zero (the weights start there), infinities and NaN are their own cube roots, sign
    // included.
    if x == 0.0 || !x.is_finite() {
        return y;
    }
    // Subnormal: 2^54 x is normal and both scalings by powers of two are exact, so the
    // root is as accurate as for normal numbers.
    (cbrt_normal(x * TWO_54) * TWO_M18).copysign(y)
}

const TWO_54: f64 = 18_014_398_509_481_984.0;
const TWO_M18: f64 = 1.0 / 262_144.0;

/// Cube root of a positive normal `x`.
#[inline(always)]
fn cbrt_normal(x: f64) -> f64 {
    // Dividing the biased exponent by three (with a bias correction) lands within a few
    // per cent of the root.
    let mut r = f64::from_bits(x.to_bits() / 3 + 0x2a9f_7893_782d_a1ce);
    for _ in 0..2 {
        let r3 = r * r * r;
        r *= (r3 + 2.0 * x) / (2.0 * r3 + x);
    }
    r - (r * r * r - x) / (3.0 * r * r)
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
    use crate::dd::{add, mul, two_prod, Dd};

    /// Distance of `r` from the exact cube root of `x > 0`, in ulp of `r`. The
    /// residual `r^3 - x` in double-double, over the slope `3 r^2`, is that distance to
    /// about 1e-16 of itself, plenty for a fractional ulp count.
    fn cube_root_error(mut x: f64, mut r: f64) -> f64 {
        // Scale into the middle of the range so that no product below over- or
        // underflows; the powers of two 2^(3k) and 2^k keep the relation exact.
        while x < 1e-150 {
            x *= 2f64.powi(150);
            r *= 2f64.powi(50);
        }
        while x > 1e150 {
            x *= 2f64.powi(-150);
            r *= 2f64.powi(-50);
        }
        let residual = add(mul(two_prod(r, r), Dd::from(r)), Dd::from(-x));
        let dist = (residual.hi + residual.lo) / (3.0 * r * r);
        let ulp = f64::from_bits(r.to_bits() & 0x7ff0_0000_0000_0000) * f64::EPSILON;
        dist.abs() / ulp
    }

    fn sig_error(y: f64) -> f64 {
        cube_root_error(y.abs(), sig(y).abs())
    }

    /// Largest error over `x, x * step, ...` below `end` (at least one ulp apart, for
    /// the subnormals), both signs and two other mantissas per point.
    fn worst_over(mut x: f64, end: f64, step: f64) -> (f64, f64) {
        let mut worst = (0.0, 0.0);
        while x < end {
            for y in [x, -x, x * 1.618_033_988_749_895, -x * std::f64::consts::E] {
                let e = sig_error(y);
                if e > worst.0 {
                    worst = (e, y);
                }
            }
            x = (x * step).max(f64::from_bits(x.to_bits() + 1));
        }
        worst
    }

    #[test]
    fn the_yardstick_sees_one_ulp() {
        assert_eq!(cube_root_error(8.0, 2.0), 0.0);
        let e = cube_root_error(8.0, f64::from_bits(2.0f64.to_bits() + 1));
        assert!((e - 1.0).abs() < 1e-9, "{e}");
        let e = cube_root_error(8e-300, f64::from_bits(2e-100f64.to_bits() - 3));
        assert!((e - 3.0).abs() <= 0.5, "{e}");
    }

    #[test]
    fn within_one_ulp_of_the_exact_cube_root() {
        // 600 decades of normal numbers, then the subnormals, which take the scaled path.
        let (normal, at) = worst_over(1e-300, 1e300, 1.013);
        println!("sig: max error {normal:.3} ulp (at {at:e}) over normal numbers");
        assert!(normal <= 1.0, "{normal} ulp at {at:e}");
        let (sub, at) = worst_over(5e-324, f64::MIN_POSITIVE, 1.013);
        println!("sig: max error {sub:.3} ulp (at {at:e}) over subnormals");
        assert!(sub <= 1.0, "{sub} ulp at {at:e}");
        // The range the learning law lives in, densely: weights and errors of 1e-9 to 1e3.
        let (dense, at) = worst_over(1e-9, 1e3, 1.000_01);
        println!("sig: max error {dense:.3} ulp (at {at:e}) on [1e-9, 1e3]");
        assert!(dense <= 1.0, "{dense} ulp at {at:e}");
    }

    #[test]
    fn edge_cases() {
        assert_eq!(sig(0.0).to_bits(), 0.0f64.to_bits());
        assert_eq!(sig(-0.0).to_bits(), (-0.0f64).to_bits());
        assert_eq!(sig(8.0), 2.0);
        assert_eq!(sig(-27.0), -3.0);
        assert_eq!(sig(f64::INFINITY), f64::INFINITY);
        assert_eq!(sig(f64::NEG_INFINITY), f64::NEG_INFINITY);
        assert!(sig(f64::NAN).is_nan());
        // The subnormal 2^-1071 has the power of two 2^-357 as its root.
        assert_eq!(sig(f64::from_bits(8)), f64::from_bits((1023 - 357) << 52));
        assert_eq!(sig(-f64::from_bits(8)), -f64::from_bits((1023 - 357) << 52));
    }
}
