//! CSV time series, JSON metrics and the one-screen summary.

use std::fmt::Write as _;
use std::io::{self, Write};

use crate::fmu::VarType;
use crate::sim::{RunResult, ROLES};

/// Appends a Real so that parsing it back gives the same bits: Rust's `{}` and
/// `{:e}` both print the shortest round-trip digits; the exponent form keeps
/// tiny and huge values short. Appending to a reused buffer keeps the CSV
/// writer free of per-value allocations (a 20 s run has 1.7 million values).
pub fn push_real(out: &mut String, x: f64) {
    let a = x.abs();
    let _ = if x == 0.0 || (1e-5..1e16).contains(&a) {
        write!(out, "{x}")
    } else if x.is_nan() {
        write!(out, "nan")
    } else if x.is_infinite() {
        write!(out, "{}", if x > 0.0 { "inf" } else { "-inf" })
    } else {
        write!(out, "{x:e}")
    };
}

/// [`push_real`] into a new string.
pub fn real(x: f64) -> String {
    let mut s = String::new();
    push_real(&mut s, x);
    s
}

/// Writes `time` and the selected columns, one row per recorded instant.
pub fn write_csv(result: &RunResult, out: &mut impl Write) -> io::Result<()> {
    let cols: Vec<_> = result.selected_columns().collect();
    let mut line = String::from("time");
    for c in &cols {
        line.push(',');
        line.push_str(&csv_field(&c.name));
    }
    line.push('\n');
    out.write_all(line.as_bytes())?;
    for (k, t) in result.time.iter().enumerate() {
        line.clear();
        push_real(&mut line, *t);
        for c in &cols {
            line.push(',');
            let v = c.values[k];
            match c.ty {
                // Integer and Boolean samples are exact in f64; print them as integers.
                VarType::Integer | VarType::Enumeration | VarType::Boolean => {
                    let _ = write!(line, "{}", v as i64);
                }
                _ => push_real(&mut line, v),
            }
        }
        line.push('\n');
        out.write_all(line.as_bytes())?;
    }
    out.flush()
}

/// Structured names can hold commas or quotes inside quoted identifiers.
fn csv_field(s: &str) -> String {
    if s.contains([',', '"', '\n']) {
        format!("\"{}\"", s.replace('"', "\"\""))
    } else {
        s.to_owned()
    }
}

pub fn json_string(s: &str) -> String {
    let mut out = String::with_capacity(s.len() + 2);
    out.push('"');
    for ch in s.chars() {
        match ch {
            '"' => out.push_str("\\\""),
            '\\' => out.push_str("\\\\"),
            '\n' => out.push_str("\\n"),
            '\r' => out.push_str("\\r"),
            '\t' => out.push_str("\\t"),
            c if (c as u32) < 0x20 => {
                let _ = write!(out, "\\u{:04x}", c as u32);
            }
            c => out.push(c),
        }
    }
    out.push('"');
    out
}

/// JSON has no NaN or infinity: those become null.
fn json_number(x: f64) -> String {
    if x.is_finite() {
        real(x)
    } else {
        "null".to_owned()
    }
}

pub fn json_opt(x: Option<f64>) -> String {
    x.map_or_else(|| "null".to_owned(), json_number)
}

fn json_object(pairs: &[(String, f64)]) -> String {
    let body: Vec<String> = pairs
        .iter()
        .map(|(k, v)| format!("{}: {}", json_string(k), json_number(*v)))
        .collect();
    format!("{{{}}}", body.join(", "))
}

/// The metrics document. Keys: see the crate documentation.
pub fn metrics_json(result: &RunResult, paths: [&str; 2]) -> String {
    let m = &result.metrics;
    let wall = result.sim_seconds;
    let rtf = if wall > 0.0 { result.stop_time / wall } else { f64::NAN };
    let connections: Vec<String> = result
        .connections
        .iter()
        .map(|c| {
            format!(
                "{{\"name\": {}, \"from\": \"{}\", \"to\": \"{}\"}}",
                json_string(&c.name),
                ROLES[c.from],
                ROLES[c.to]
            )
        })
        .collect();
    let mut s = String::from("{\n");
    let mut field = |key: &str, value: String| {
        let _ = writeln!(s, "  {}: {value},", json_string(key));
    };
    field("plant", json_string(paths[0]));
    field("controller", json_string(paths[1]));
    field("plant_model", json_string(&result.model_identifiers[0]));
    field("controller_model", json_string(&result.model_identifiers[1]));
    field("stop_time", real(result.stop_time));
    field("step", real(result.step));
    field("steps", result.steps.to_string());
    field("connections", format!("[{}]", connections.join(", ")));
    field("rms", json_object(&m.rms));
    field("max_abs_deflection", json_object(&m.max_abs_deflection));
    field("max_abs_deflection_all", json_opt(m.max_deflection()));
    field("peak_abs_actuator_force", json_object(&m.peak_abs_actuator_force));
    field("peak_abs_actuator_force_all", json_opt(m.peak_force()));
    field("mean_heave_error_last_5s", json_opt(m.mean_heave_error));
    field("heave_error_window", real(m.heave_window));
    field(
        "heave_reference",
        m.heave_reference
            .as_deref()
            .map_or_else(|| "null".to_owned(), json_string),
    );
    field("wall_time", json_number(wall));
    let _ = writeln!(s, "  \"real_time_factor\": {}", json_number(rtf));
    s.push_str("}\n");
    s
}

/// A short human-readable report for stdout.
pub fn summary(result: &RunResult) -> String {
    let m = &result.metrics;
    let mut s = String::new();
    // One SSP system alone has no second model and no pair connections.
    let what = match result.model_identifiers[1].as_str() {
        "" => format!("{}: ", result.model_identifiers[0]),
        second => format!("{} + {second}: ", result.model_identifiers[0]),
    };
    let links = match result.model_identifiers[1].as_str() {
        "" => String::new(),
        _ => format!(", {} connections", result.connections.len()),
    };
    let _ = writeln!(
        s,
        "{what}{} s at {} s ({} steps{links}) in {:.3} s wall ({:.0}x real time)",
        real(result.stop_time),
        real(result.step),
        result.steps,
        result.sim_seconds,
        result.stop_time / result.sim_seconds.max(1e-12)
    );
    for (name, v) in &m.rms {
        let _ = writeln!(s, "  RMS {name:<34} {v:.6}");
    }
    if let Some(v) = m.max_deflection() {
        let _ = writeln!(s, "  max |suspension[i].deflection|        {v:.6} m");
    }
    if let Some(v) = m.peak_force() {
        let _ = writeln!(s, "  peak |actuator[i].force|              {v:.1} N");
    }
    if let Some(v) = m.mean_heave_error {
        let against = m.heave_reference.as_deref().unwrap_or("0");
        let _ = writeln!(
            s,
            "  mean body.z - {against} over the last {} s: {:.3} mm",
            real(m.heave_window),
            v * 1e3
        );
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reals_round_trip() {
        for x in [
            0.0,
            -0.0,
            1.0,
            0.1,
            1.0 / 3.0,
            -2.5e-7,
            6.02e23,
            1e-300,
            f64::MIN_POSITIVE,
            19.999000000000002,
        ] {
            let text = real(x);
            assert_eq!(
                text.parse::<f64>().ok().map(f64::to_bits),
                Some(x.to_bits()),
                "{x} -> {text}"
            );
        }
        assert_eq!(real(0.001), "0.001");
        assert_eq!(real(f64::NAN), "nan");
    }

    #[test]
    fn json_escapes() {
        assert_eq!(json_string("a\"b\\c\n"), "\"a\\\"b\\\\c\\n\"");
        assert_eq!(json_number(f64::NAN), "null");
    }
}
