//! `documentation/index.html`: every variable with its unit, causality, start value and meaning.

use crate::xml::format_real;
use crate::{FmiVersion, ModelDescription, VariableType, TIME_VALUE_REFERENCE};

fn escape(text: &str) -> String {
    text.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
}

/// A self-contained HTML page describing the FMI 2.0 model. `overview` is trusted HTML
/// written by the FMU's authors (the model's equations and assumptions).
pub fn to_html(md: &ModelDescription, overview: &str) -> String {
    to_html_for(md, overview, FmiVersion::Fmi2)
}

/// The page of [`to_html`] for the given version: its type names, its token (GUID or
/// instantiation token) and, in FMI 3.0, the independent variable `time`.
pub fn to_html_for(md: &ModelDescription, overview: &str, version: FmiVersion) -> String {
    let mut rows = String::new();
    if version == FmiVersion::Fmi3 {
        rows.push_str(&format!(
            "<tr><td><code>time</code></td><td>{TIME_VALUE_REFERENCE}</td><td>Float64</td><td>independent</td><td>continuous</td><td></td><td></td><td>Simulation time</td></tr>\n"
        ));
    }
    for v in &md.variables {
        let type_name = v.value_type.type_name_in(version);
        let (unit, start, range) = match &v.value_type {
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
                (unit, start.map(format_real).unwrap_or_default(), range)
            }
            VariableType::Integer { min, max, start } => {
                let range = match (min, max) {
                    (Some(a), Some(b)) => format!("[{a}, {b}]"),
                    _ => String::new(),
                };
                (String::new(), start.map(|s| s.to_string()).unwrap_or_default(), range)
            }
            VariableType::Boolean { start } => (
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
    let (token_name, token) = match version {
        FmiVersion::Fmi2 => ("GUID", md.guid()),
        FmiVersion::Fmi3 => ("instantiation token", md.instantiation_token()),
    };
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
<p>FMI {version} Co-Simulation, model identifier <code>{identifier}</code>, {token_name} <code>{guid}</code>.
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
        version = version.as_str(),
        token_name = token_name,
        guid = escape(&token.unwrap_or_default()),
        start = format_real(de.start_time),
        stop = format_real(de.stop_time),
        step = format_real(de.step_size),
        overview = overview,
        rows = rows,
    )
}

#[cfg(test)]
mod tests {
    use super::{to_html, to_html_for};
    use crate::tests::sample;
    use crate::FmiVersion;

    #[test]
    fn each_version_names_itself_its_token_and_its_type_names() {
        let md = sample();
        let v2 = to_html(&md, "");
        assert!(v2.contains("FMI 2.0 Co-Simulation") && v2.contains(&md.guid().unwrap()));
        assert!(v2.contains("<td>Integer</td>") && !v2.contains("<code>time</code>"));
        let v3 = to_html_for(&md, "", FmiVersion::Fmi3);
        assert!(v3.contains("FMI 3.0 Co-Simulation"), "{v3}");
        assert!(v3.contains(&format!(
            "instantiation token <code>{}</code>",
            md.instantiation_token().unwrap()
        )));
        assert!(v3.contains("<td>Int32</td>") && v3.contains("<td>Float64</td>") && !v3.contains("<td>Real</td>"));
        assert!(v3.contains("<tr><td><code>time</code></td><td>0</td>"), "{v3}");
    }
}
