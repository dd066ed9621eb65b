//! Elementary functions that give the same bits on every target.
//!
//! The FMUs must produce identical results on x86_64 Linux, x86_64 Windows
//! (mingw) and aarch64 Linux. `f64::exp` calls the platform libm (glibc,
//! mingw's msvcrt-based one, ...), and those round differently in the last bit
//! on some arguments, which the RK4 loop then carries into every state. The
//! `libm` crate is a pure-Rust port of musl's (here FreeBSD's `e_exp.c`, error
//! below 1 ulp) built from IEEE basic operations and bit manipulation only, so
//! it rounds the same everywhere; Rust never contracts those into FMAs.

/// `e^x`, below 1 ulp of the exact value, bit-identical on every target.
#[inline]
pub(crate) fn exp(x: f64) -> f64 {
    libm::exp(x)
}

#[cfg(test)]
mod tests {
    use super::exp;
    use crate::dd::{add, div_f, mul, two_prod, ulp_error, Dd};

    /// ln 2 to about 160 bits, as three doubles.
    const LN2: [f64; 3] = [
        std::f64::consts::LN_2,
        2.319_046_813_846_299_6e-17,
        5.707_708_438_416_212e-34,
    ];

    /// `e^x` in double-double for `-746 < x < 710`: `x = k ln2 + r` with
    /// the reduction in double-double, `|r| <= 0.35`, then `e^(r/256)` by 16
    /// Taylor terms (error below 1e-40) and eight squarings. Relative error
    /// around 1e-30, far below the half ulp (1.1e-16) being measured.
    fn exp_dd(x: f64) -> (Dd, i32) {
        let k = (x / LN2[0]).round();
        let r = add(
            add(Dd::from(x), two_prod(-k, LN2[0])),
            add(
                two_prod(-k, LN2[1]),
                Dd {
                    hi: -k * LN2[2],
                    lo: 0.0,
                },
            ),
        );
        let r = Dd {
            hi: r.hi / 256.0,
            lo: r.lo / 256.0,
        };
        let one = Dd::from(1.0);
        let mut sum = one;
        for n in (1..=16).rev() {
            sum = add(one, div_f(mul(sum, r), n as f64));
        }
        for _ in 0..8 {
            sum = mul(sum, sum);
        }
        (sum, k as i32)
    }

    /// Error of `exp(x)` in ulp of the exact value.
    fn exp_error(x: f64) -> f64 {
        let (e, k) = exp_dd(x);
        // Powers of two from their bits: exact, and no libm in the yardstick.
        let scale = f64::from_bits(((k + 1023) as u64) << 52);
        ulp_error(exp(x) / scale, e) // the division is exact while exp(x) is normal
    }

    #[test]
    fn reference_is_exact_enough() {
        // e = 2.718281828459045235360287471352662497757..., so its low part
        // past the double E is 1.44564689172925013655e-16.
        let (e1, k) = exp_dd(1.0);
        assert_eq!(k, 1);
        let e1 = mul(e1, Dd::from(2.0));
        assert_eq!(e1.hi, std::f64::consts::E);
        assert!((e1.lo - 1.445_646_891_729_250_1e-16).abs() < 1e-29, "{:e}", e1.lo);
        // e^-20 = 2.061153622438557827965940380155...e-9, whose double is
        // 2.061153622438558e-9 with 4.19755767595054e-26 left over below it.
        let (e20, k) = exp_dd(-20.0);
        let scale = f64::from_bits(((k + 1023) as u64) << 52);
        assert_eq!(e20.hi * scale, 2.061_153_622_438_558e-9);
        assert!(
            (e20.lo * scale + 4.197_557_675_950_54e-26).abs() < 1e-38,
            "{:e}",
            e20.lo * scale
        );
    }

    #[test]
    fn exp_is_within_one_ulp_over_the_basis_arguments() {
        // The basis evaluates e^(-d^2 / b^2) with d the distance of a
        // normalised measurement to a centre in widths: arguments in
        // [-64, 0] cover d up to 8 widths, beyond which the basis is below
        // 1e-27 and irrelevant; 2^20 points, then a coarse sweep down to
        // where the result leaves the normal numbers.
        let n = 1 << 20;
        let mut worst = (0.0, 0.0);
        for i in 0..=n {
            let x = -64.0 * i as f64 / n as f64;
            let e = exp_error(x);
            if e > worst.0 {
                worst = (e, x);
            }
        }
        println!("exp: max error {:.3} ulp at x = {} on [-64, 0]", worst.0, worst.1);
        // For comparison only: the platform's, which this module replaces.
        let platform = (0..=n)
            .map(|i| -64.0 * i as f64 / n as f64)
            .map(|x| {
                let (e, k) = exp_dd(x);
                ulp_error(x.exp() / f64::from_bits(((k + 1023) as u64) << 52), e)
            })
            .fold(0.0, f64::max);
        println!("(f64::exp of this platform: max error {platform:.3} ulp on the same grid)");
        assert!(worst.0 <= 1.0, "{:.3} ulp at {}", worst.0, worst.1);
        let mut x = -64.0;
        while x > -708.0 {
            let e = exp_error(x);
            assert!(e <= 1.0, "{e:.3} ulp at {x}");
            x -= 0.001_37;
        }
    }

    #[test]
    fn exp_edge_cases() {
        assert_eq!(exp(0.0), 1.0);
        assert_eq!(exp(-0.0), 1.0);
        assert_eq!(exp(f64::NEG_INFINITY), 0.0);
        assert_eq!(exp(-746.0), 0.0);
        assert!(exp(-740.0) > 0.0); // subnormal, not flushed
        assert_eq!(exp(f64::INFINITY), f64::INFINITY);
        assert!(exp(f64::NAN).is_nan());
    }
}
