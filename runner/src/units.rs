//! Units as FMI 2.0 / 3.0 and SSP 1.0 define them: SI exponents, with
//! `SI value = factor * value + offset`.

/// The order of the exponents in [`Unit::exponents`], as the `<BaseUnit>` attributes.
pub const BASE_NAMES: [&str; 8] = ["kg", "m", "s", "A", "K", "mol", "cd", "rad"];

#[derive(Clone, Debug, PartialEq)]
pub struct Unit {
    pub name: String,
    pub exponents: [i32; 8],
    pub factor: f64,
    pub offset: f64,
}

impl Unit {
    /// The dimension as text, e.g. `kg.m.s-2`, or `1` for a number.
    pub fn dimension(&self) -> String {
        let parts: Vec<String> = BASE_NAMES
            .iter()
            .zip(self.exponents)
            .filter(|(_, e)| *e != 0)
            .map(|(n, e)| if e == 1 { (*n).to_owned() } else { format!("{n}{e}") })
            .collect();
        if parts.is_empty() {
            "1".to_owned()
        } else {
            parts.join(".")
        }
    }
}

/// `target = factor * source + offset`: the affine map from `from` to `to`
/// (`v_to = (factor_from * v + offset_from - offset_to) / factor_to`), or an error text
/// when the dimensions differ.
pub fn conversion(from: &Unit, to: &Unit) -> Result<(f64, f64), String> {
    if from.exponents != to.exponents {
        return Err(format!(
            "units of different dimensions: '{}' is {}, '{}' is {}",
            from.name,
            from.dimension(),
            to.name,
            to.dimension()
        ));
    }
    Ok((from.factor / to.factor, (from.offset - to.offset) / to.factor))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn unit(name: &str, exponents: [i32; 8], factor: f64, offset: f64) -> Unit {
        Unit {
            name: name.into(),
            exponents,
            factor,
            offset,
        }
    }

    #[test]
    fn millimetres_to_metres_and_celsius_to_fahrenheit() {
        let m = unit("m", [0, 1, 0, 0, 0, 0, 0, 0], 1.0, 0.0);
        let mm = unit("mm", [0, 1, 0, 0, 0, 0, 0, 0], 1e-3, 0.0);
        assert_eq!(conversion(&mm, &m), Ok((1e-3, 0.0)));
        let c = unit("degC", [0, 0, 0, 0, 1, 0, 0, 0], 1.0, 273.15);
        let f = unit("degF", [0, 0, 0, 0, 1, 0, 0, 0], 5.0 / 9.0, 273.15 - 32.0 * 5.0 / 9.0);
        let (a, b) = conversion(&c, &f).expect("same dimension");
        assert!((a * 100.0 + b - 212.0).abs() < 1e-9);
    }

    #[test]
    fn different_dimensions_are_named() {
        let n = unit("N", [1, 1, -2, 0, 0, 0, 0, 0], 1.0, 0.0);
        let m = unit("m", [0, 1, 0, 0, 0, 0, 0, 0], 1.0, 0.0);
        let e = conversion(&n, &m).expect_err("differ");
        assert!(e.contains("'N' is kg.m.s-2") && e.contains("'m' is m"), "{e}");
    }
}
