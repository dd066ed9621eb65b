//! Double-double arithmetic (about 106 bits) for the accuracy tests of the
//! elementary functions: a yardstick built from IEEE operations only, so it
//! measures the same everywhere and needs no libm.

/// Double-double: `hi + lo` with `|lo| <= ulp(hi) / 2`, about 106 bits.
#[derive(Clone, Copy)]
pub(crate) struct Dd {
    pub(crate) hi: f64,
    pub(crate) lo: f64,
}

pub(crate) fn two_sum(a: f64, b: f64) -> Dd {
    let s = a + b;
    let bb = s - a;
    Dd {
        hi: s,
        lo: (a - (s - bb)) + (b - bb),
    }
}

/// Dekker's split: exact without an FMA, which the reference must not
/// depend on either.
pub(crate) fn split(a: f64) -> (f64, f64) {
    let c = 134_217_729.0 * a; // 2^27 + 1
    let hi = c - (c - a);
    (hi, a - hi)
}

pub(crate) fn two_prod(a: f64, b: f64) -> Dd {
    let p = a * b;
    let (ah, al) = split(a);
    let (bh, bl) = split(b);
    Dd {
        hi: p,
        lo: ((ah * bh - p) + ah * bl + al * bh) + al * bl,
    }
}

pub(crate) fn add(a: Dd, b: Dd) -> Dd {
    let s = two_sum(a.hi, b.hi);
    let t = two_sum(a.lo, b.lo);
    let u = two_sum(s.hi, s.lo + t.hi);
    two_sum(u.hi, u.lo + t.lo)
}

pub(crate) fn mul(a: Dd, b: Dd) -> Dd {
    let p = two_prod(a.hi, b.hi);
    two_sum(p.hi, p.lo + (a.hi * b.lo + a.lo * b.hi))
}

/// `a / b` for a small integer `b`: the quotient's rounding error is
/// recovered with an exact product, since `1 / b` would cost 1e-16.
pub(crate) fn div_f(a: Dd, b: f64) -> Dd {
    let q = a.hi / b;
    let p = two_prod(q, b);
    let r = ((a.hi - p.hi) - p.lo + a.lo) / b;
    two_sum(q, r)
}

impl From<f64> for Dd {
    fn from(hi: f64) -> Self {
        Dd { hi, lo: 0.0 }
    }
}

/// Distance of `y` from the exact value `hi + lo`, in ulp of `hi` (fractional:
/// a correctly rounded `y` is at most 0.5 away). `hi` must be normal.
pub(crate) fn ulp_error(y: f64, exact: Dd) -> f64 {
    let ulp = f64::from_bits(exact.hi.to_bits() & 0x7ff0_0000_0000_0000) * f64::EPSILON;
    ((y - exact.hi) - exact.lo).abs() / ulp
}
