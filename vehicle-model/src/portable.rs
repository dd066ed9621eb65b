//! `ln` and `exp_m1` built from IEEE +, -, *, / and bit manipulation only.
//!
//! The road must be bit-identical on every platform for a given seed. The
//! platform libm's `ln`/`exp` are not guaranteed to round identically (glibc,
//! musl, msvcrt and Apple's libm differ in the last bit on some arguments),
//! whereas the basic operations are correctly rounded everywhere and Rust
//! never contracts them into FMAs. Accuracy is a few ulp, which is plenty.

const LN2_HI: f64 = 6.931_471_803_691_238e-1;
const LN2_LO: f64 = 1.908_214_929_270_587_7e-10;
const LN2: f64 = std::f64::consts::LN_2;
const SQRT2: f64 = std::f64::consts::SQRT_2;

/// Natural logarithm.
pub fn ln(x: f64) -> f64 {
    if x.is_nan() || x < 0.0 {
        return f64::NAN;
    }
    if x == 0.0 {
        return f64::NEG_INFINITY;
    }
    if x.is_infinite() {
        return f64::INFINITY;
    }
    let mut bits = x.to_bits();
    let mut e = ((bits >> 52) & 0x7ff) as i64;
    if e == 0 {
        // Subnormal: scale into the normal range exactly.
        bits = (x * f64::from_bits(0x4350_0000_0000_0000)).to_bits(); // 2^54
        e = ((bits >> 52) & 0x7ff) as i64 - 54;
    }
    e -= 1023;
    let mut m = f64::from_bits((bits & 0x000f_ffff_ffff_ffff) | 0x3ff0_0000_0000_0000);
    if m > SQRT2 {
        m *= 0.5;
        e += 1;
    }
    // ln(m) = 2*atanh(f) = 2 f sum_k f^2k/(2k+1), |f| <= 0.1716, so eleven
    // terms reach 2e-17. Estrin's scheme keeps the dependency chain short:
    // this runs once per road sample.
    let f = (m - 1.0) / (m + 1.0);
    let y = f * f;
    let y2 = y * y;
    let y4 = y2 * y2;
    let y8 = y4 * y4;
    let q0 = 1.0 + y * (1.0 / 3.0);
    let q1 = 1.0 / 5.0 + y * (1.0 / 7.0);
    let q2 = 1.0 / 9.0 + y * (1.0 / 11.0);
    let q3 = 1.0 / 13.0 + y * (1.0 / 15.0);
    let q4 = 1.0 / 17.0 + y * (1.0 / 19.0);
    let q5 = 1.0 / 21.0;
    let r0 = q0 + q1 * y2;
    let r1 = q2 + q3 * y2;
    let r2 = q4 + q5 * y2;
    let ln_m = 2.0 * f * ((r0 + r1 * y4) + r2 * y8);
    let ef = e as f64;
    ef * LN2_HI + (ef * LN2_LO + ln_m)
}

/// `x.floor()` without the libm call that baseline x86-64 (no SSE4.1)
/// makes for it; exact for every f64 (beyond 2^52 every value is integral).
#[inline(always)]
pub fn floor(x: f64) -> f64 {
    if x.abs() < 4.5e15 {
        let i = x as i64 as f64;
        if i > x {
            i - 1.0
        } else {
            i
        }
    } else {
        x
    }
}

/// Taylor series of e^r - 1 for |r| <= ln(2)/2 (17 terms reach 1e-21).
fn exp_m1_small(r: f64) -> f64 {
    let mut acc = 1.0;
    for n in (2..=17).rev() {
        acc = 1.0 + acc * r / n as f64;
    }
    acc * r
}

/// e^x - 1, accurate for small |x| where 1 - e^x would cancel.
pub fn exp_m1(x: f64) -> f64 {
    if x.is_nan() {
        return x;
    }
    if x > 709.0 {
        return f64::INFINITY;
    }
    if x < -40.0 {
        // e^-40 = 4e-18 is below half an ulp of 1.
        return -1.0;
    }
    if x.abs() <= 0.5 * LN2 {
        return exp_m1_small(x);
    }
    let k = (x / LN2).round();
    let r = (x - k * LN2_HI) - k * LN2_LO;
    // k lies in [-58, 1023] here, so 2^k is a normal number.
    let scale = f64::from_bits(((k as i64 + 1023) as u64) << 52);
    scale * (1.0 + exp_m1_small(r)) - 1.0
}

#[cfg(test)]
mod tests {
    use super::*;

    fn close(a: f64, b: f64, rel: f64) -> bool {
        (a - b).abs() <= rel * b.abs().max(f64::MIN_POSITIVE)
    }

    #[test]
    fn ln_matches_std() {
        let mut x = 1e-300_f64;
        while x < 1e300 {
            for y in [x, x * 1.37, x * (SQRT2 - 1e-9), x * (SQRT2 + 1e-9), x * 1.9] {
                assert!(close(ln(y), y.ln(), 4e-16) || (ln(y) - y.ln()).abs() < 1e-15, "{y}");
            }
            x *= 3.7;
        }
        assert_eq!(ln(1.0), 0.0);
        assert!(close(ln(5e-324), (5e-324_f64).ln(), 1e-15));
        assert!(ln(-1.0).is_nan());
        assert_eq!(ln(0.0), f64::NEG_INFINITY);
    }

    #[test]
    fn floor_matches_std() {
        for x in [
            0.0,
            -0.0,
            0.5,
            -0.5,
            1.0,
            -1.0,
            2.999_999_999,
            -2.000_000_001,
            4.4e15 + 0.5,
            -4.4e15 - 0.5,
            1e300,
            -1e300,
            f64::INFINITY,
            f64::NEG_INFINITY,
            1e-320,
            -1e-320,
        ] {
            assert_eq!(floor(x), x.floor(), "{x}");
        }
        assert!(floor(f64::NAN).is_nan());
    }

    #[test]
    fn exp_m1_matches_std() {
        let mut x = -45.0;
        while x < 700.0 {
            assert!(close(exp_m1(x), x.exp_m1(), 1e-15), "{x}");
            x += 0.0137;
        }
        for x in [1e-10, -1e-10, 3.8e-4, -3.8e-4, 0.3, -0.3, 0.35, -0.35] {
            assert!(close(exp_m1(x), x.exp_m1(), 4e-16), "{x}");
        }
        assert_eq!(exp_m1(0.0), 0.0);
    }
}
