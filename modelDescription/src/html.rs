//! `documentation/index.html`: every variable with its unit, causality, start value and meaning.

use crate::xml::format_real;
use crate::{ModelDescription, VariableType};

fn escape(text: &str) -> String {
    text.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
}

/// A self-contained HTML page describing the model. `overview` is trusted HTML written by
/// the FMU's authors (the model's equations and assumptions).
pub fn to_html(md: &ModelDescription, overview: &str) -> String {
    let mut rows = String::new();
    for v in &md.variables {
        let (type_name, unit, start, range) = match &v.value_type {
            VariableType::Real {
                unit,
                min,
                max,
                start,
                display_unit,
            } => {
                let unit = match (unit, display_unit) {
                    (Some(u), Some(d)) => format!("{u} (display {d})"),
                    (Some(u), None) => u.to_string(),
                    _ => String::new(),
                };
                let range = match (min, max) {
                    (None, None) => String::new(),
                    (a, b) => format!(
                        "[{}, {}]",
                        a.map(format_real).unwrap_or_else(|| "-inf".into()),
                        b.map(format_real).unwrap_or_else(|| "inf".into())
                    ),
                };
                ("Real", unit, start.map(format_real).unwrap_or_default(), range)
            }
            VariableType::Integer { min, max, start } => {
                let range = match (min, max) {
                    (Some(a), Some(b)) => format!("[{a}, {b}]"),
                    _ => String::new(),
                };
                (
                    "Integer",
                    String::new(),
                    start.map(|s| s.to_string()).unwrap_or_default(),
                    range,
                )
            }
            VariableType::Boolean { start } => (
                "Boolean",
                String::new(),
                start.map(|s| s.to_string()).unwrap_or_default(),
                String::new(),
            ),
        };
        rows.push_str(&format!(
            "<tr><td><code>{}</code></td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td></tr>\n",
            escape(&v.name),
            v.value_reference,
            type_name,
            v.causality.as_str(),
            v.variability.as_str(),
            escape(&unit),
            escape(&start),
            escape(format!("{} {}", v.description, range).trim()),
        ));
    }
    let de = &md.default_experiment;
    format!(
        r#"<!DOCTYPE html>
<html lang="en">
<head>
<meta charset="utf-8">
<title>{name}</title>
<style>
body {{ font-family: sans-serif; max-width: 70em; margin: 2em auto; line-height: 1.4; }}
table {{ border-collapse: collapse; font-size: 0.9em; }}
td, th {{ border: 1px solid #bbb; padding: 0.2em 0.5em; text-align: left; vertical-align: top; }}
th {{ background: #eee; }}
code {{ white-space: nowrap; }}
</style>
</head>
<body>
<h1>{name}</h1>
<p>{description}</p>
<p>FMI 2.0 Co-Simulation, model identifier <code>{identifier}</code>, GUID <code>{guid}</code>.
Default experiment: {start} s to {stop} s, communication step {step} s.</p>
{overview}
<h2>Variables</h2>
<table>
<tr><th>name</th><th>value reference</th><th>type</th><th>causality</th><th>variability</th><th>unit</th><th>start</th><th>meaning</th></tr>
{rows}</table>
</body>
</html>
"#,
        name = escape(&md.model_name),
        description = escape(&md.description),
        identifier = escape(&md.model_identifier),
        guid = escape(&md.guid().unwrap_or_default()),
        start = format_real(de.start_time),
        stop = format_real(de.stop_time),
        step = format_real(de.step_size),
        overview = overview,
        rows = rows,
    )
}
