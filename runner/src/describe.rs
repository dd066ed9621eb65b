//! `cosim-run describe PATH`: what an FMU or an SSP system shows to a master, as one JSON
//! object, so that the study reads FMUs and systems through one parser (this one).

use std::fmt::Write as _;
use std::path::Path;

use crate::archive::Limits;
use crate::error::Result;
use crate::fmu::Fmu;
use crate::mdinfo;
use crate::network;
use crate::output::{json_opt, json_string};
use crate::ssp;

struct Row {
    name: String,
    /// For a system's connector: whether an FMU variable is behind it.
    connected: Option<bool>,
    causality: String,
    variability: String,
    ty: String,
    unit: Option<String>,
    start: Option<String>,
    min: Option<f64>,
    max: Option<f64>,
}

fn opt_string(s: &Option<String>) -> String {
    s.as_deref().map_or_else(|| "null".to_owned(), json_string)
}

fn rows_json(rows: &[Row]) -> String {
    let items: Vec<String> = rows
        .iter()
        .map(|r| {
            format!(
                "    {{\"name\": {}, \"causality\": {}, \"variability\": {}, \"type\": {}, \"unit\": {}, \"start\": {}, \"min\": {}, \"max\": {}{}}}",
                json_string(&r.name),
                json_string(&r.causality),
                json_string(&r.variability),
                json_string(&r.ty),
                opt_string(&r.unit),
                opt_string(&r.start),
                json_opt(r.min),
                json_opt(r.max),
                r.connected.map(|c| format!(", \"connected\": {c}")).unwrap_or_default()
            )
        })
        .collect();
    if items.is_empty() {
        "[]".to_owned()
    } else {
        format!("[\n{}\n  ]", items.join(",\n"))
    }
}

fn fmu_rows(fmu: &Fmu, md: &mdinfo::MdInfo) -> Vec<Row> {
    fmu.variables()
        .iter()
        .map(|v| {
            let info = md.var(&v.name);
            Row {
                connected: None,
                name: v.name.clone(),
                causality: v.causality.to_string(),
                variability: v.variability.to_string(),
                ty: v.type_name.clone(),
                unit: info.and_then(|i| i.unit.clone()),
                start: info.and_then(|i| i.start.clone()),
                min: info.and_then(|i| i.min),
                max: info.and_then(|i| i.max),
            }
        })
        .collect()
}

fn experiment(start: Option<f64>, stop: Option<f64>, step: Option<f64>) -> String {
    format!(
        "{{\"startTime\": {}, \"stopTime\": {}, \"stepSize\": {}}}",
        json_opt(start),
        json_opt(stop),
        json_opt(step)
    )
}

/// The JSON document for `path` (see /work/notes and `cosim-run --help`).
pub fn describe(path: &Path, limits: &Limits) -> Result<String> {
    let shown = path.to_string_lossy();
    let mut s = String::from("{\n");
    if ssp::is_system(path) {
        let system = ssp::load(path, limits)?;
        let rows: Vec<Row> = network::describe_system(&system)?
            .into_iter()
            .map(|c| Row {
                connected: Some(c.connected),
                variability: match (c.kind, c.ty) {
                    ("parameter" | "calculatedParameter", _) => "fixed",
                    (_, "Real") => "continuous",
                    _ => "discrete",
                }
                .to_owned(),
                name: c.name,
                causality: c.kind.to_owned(),
                ty: c.ty.to_owned(),
                unit: c.unit,
                start: c.start,
                min: c.min,
                max: c.max,
            })
            .collect();
        let step = system
            .components
            .iter()
            .filter_map(|c| c.fmu.default_step())
            .min_by(f64::total_cmp);
        let components: Vec<String> = system
            .components
            .iter()
            .map(|c| {
                format!(
                    "    {{\"name\": {}, \"path\": {}, \"source\": {}, \"modelIdentifier\": {}, \"fmiVersion\": \"{}\", \"generationTool\": {}}}",
                    json_string(c.path.rsplit('.').next().unwrap_or(&c.path)),
                    json_string(&c.path),
                    json_string(&c.source),
                    json_string(c.fmu.model_identifier()),
                    c.fmu.fmi_version().as_str(),
                    json_string(&c.fmu.info().generation_tool)
                )
            })
            .collect();
        let _ = writeln!(s, "  \"kind\": \"ssp\",");
        let _ = writeln!(s, "  \"path\": {},", json_string(&shown));
        let _ = writeln!(s, "  \"name\": {},", json_string(system.name()));
        let _ = writeln!(s, "  \"fmiVersion\": null,");
        let _ = writeln!(s, "  \"generationTool\": {},", json_string(&system.ssd.generation_tool));
        let _ = writeln!(s, "  \"pythonFmu\": {},", system.is_python());
        let _ = writeln!(
            s,
            "  \"defaultExperiment\": {},",
            experiment(system.ssd.start_time, system.ssd.stop_time, step)
        );
        let _ = writeln!(s, "  \"variables\": {},", rows_json(&rows));
        let _ = writeln!(s, "  \"components\": [\n{}\n  ]", components.join(",\n"));
    } else {
        let fmu = Fmu::load_with(path, limits)?;
        let md = fmu.info();
        let _ = writeln!(s, "  \"kind\": \"fmu\",");
        let _ = writeln!(s, "  \"path\": {},", json_string(&shown));
        let _ = writeln!(s, "  \"name\": {},", json_string(fmu.model_identifier()));
        let _ = writeln!(s, "  \"fmiVersion\": \"{}\",", fmu.fmi_version().as_str());
        let _ = writeln!(s, "  \"generationTool\": {},", json_string(&md.generation_tool));
        let _ = writeln!(s, "  \"pythonFmu\": {},", md.is_python_fmu());
        let _ = writeln!(
            s,
            "  \"defaultExperiment\": {},",
            experiment(None, fmu.default_stop_time(), fmu.default_step())
        );
        let _ = writeln!(s, "  \"variables\": {},", rows_json(&fmu_rows(&fmu, md)));
        let _ = writeln!(s, "  \"components\": []");
    }
    s.push_str("}\n");
    Ok(s)
}
