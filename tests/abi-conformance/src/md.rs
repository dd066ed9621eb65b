//! The parts of the packaged `modelDescription.xml` the tests need: GUID, model
//! identifier and the variable list (names, value references, types, causality,
//! variability, start values and ranges).

use quick_xml::events::{BytesStart, Event};
use quick_xml::Reader;
use std::collections::HashMap;

#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Kind {
    Real,
    Integer,
    Boolean,
    String,
    Enumeration,
}

#[derive(Debug, Clone)]
pub struct Variable {
    pub name: String,
    pub value_reference: u32,
    pub kind: Kind,
    pub causality: String,
    pub variability: String,
    pub start: Option<String>,
    pub min: Option<f64>,
    pub max: Option<f64>,
}

impl Variable {
    pub fn is_input(&self) -> bool {
        self.causality == "input"
    }

    pub fn is_fixed_parameter(&self) -> bool {
        self.causality == "parameter" && self.variability == "fixed"
    }

    pub fn is_output(&self) -> bool {
        self.causality == "output"
    }

    pub fn start_real(&self) -> Option<f64> {
        self.start.as_deref().and_then(|s| s.parse().ok())
    }

    pub fn start_integer(&self) -> Option<i32> {
        self.start.as_deref().and_then(|s| s.parse().ok())
    }
}

#[derive(Debug, Clone)]
pub struct ModelDescription {
    pub guid: String,
    pub model_identifier: String,
    pub variables: Vec<Variable>,
    by_name: HashMap<String, usize>,
}

fn attributes(e: &BytesStart) -> Result<HashMap<String, String>, String> {
    let mut map = HashMap::new();
    for attr in e.attributes() {
        let attr = attr.map_err(|e| format!("bad attribute: {e}"))?;
        let key = String::from_utf8_lossy(attr.key.as_ref()).into_owned();
        let value = attr.unescape_value().map_err(|e| format!("bad value of {key}: {e}"))?;
        map.insert(key, value.into_owned());
    }
    Ok(map)
}

impl ModelDescription {
    pub fn parse(xml: &str) -> Result<ModelDescription, String> {
        let mut reader = Reader::from_str(xml);
        let mut guid = None;
        let mut model_identifier = None;
        let mut variables = Vec::new();
        let mut open: Option<HashMap<String, String>> = None;
        loop {
            let event = reader.read_event().map_err(|e| format!("XML error: {e}"))?;
            let (element, is_end) = match &event {
                Event::Start(e) | Event::Empty(e) => (Some(e.clone()), false),
                Event::End(e) => {
                    if e.name().as_ref() == b"ScalarVariable" && open.is_some() {
                        return Err("ScalarVariable without a type element".into());
                    }
                    (None, true)
                }
                Event::Eof => break,
                _ => (None, false),
            };
            if is_end {
                continue;
            }
            let Some(e) = element else { continue };
            match e.name().as_ref() {
                b"fmiModelDescription" => guid = attributes(&e)?.remove("guid"),
                b"CoSimulation" => model_identifier = attributes(&e)?.remove("modelIdentifier"),
                b"ScalarVariable" => open = Some(attributes(&e)?),
                tag @ (b"Real" | b"Integer" | b"Boolean" | b"String" | b"Enumeration") => {
                    let Some(sv) = open.take() else { continue };
                    let kind = match tag {
                        b"Real" => Kind::Real,
                        b"Integer" => Kind::Integer,
                        b"Boolean" => Kind::Boolean,
                        b"String" => Kind::String,
                        _ => Kind::Enumeration,
                    };
                    let typed = attributes(&e)?;
                    let name = sv.get("name").cloned().ok_or("ScalarVariable without a name")?;
                    let value_reference = sv
                        .get("valueReference")
                        .and_then(|v| v.parse().ok())
                        .ok_or_else(|| format!("{name}: no valid valueReference"))?;
                    let default_variability = if kind == Kind::Real { "continuous" } else { "discrete" };
                    variables.push(Variable {
                        value_reference,
                        kind,
                        causality: sv.get("causality").cloned().unwrap_or_else(|| "local".into()),
                        variability: sv
                            .get("variability")
                            .cloned()
                            .unwrap_or_else(|| default_variability.into()),
                        start: typed.get("start").cloned(),
                        min: typed.get("min").and_then(|v| v.parse().ok()),
                        max: typed.get("max").and_then(|v| v.parse().ok()),
                        name,
                    });
                }
                _ => {}
            }
        }
        let by_name = variables.iter().enumerate().map(|(i, v)| (v.name.clone(), i)).collect();
        Ok(ModelDescription {
            guid: guid.ok_or("no guid attribute")?,
            model_identifier: model_identifier.ok_or("no CoSimulation element")?,
            variables,
            by_name,
        })
    }

    /// The variable called `name`; panics with the name if the FMU has none (a test
    /// that names a variable relies on the interface contract).
    pub fn variable(&self, name: &str) -> &Variable {
        match self.by_name.get(name) {
            Some(&i) => &self.variables[i],
            None => panic!(
                "{}: no variable `{name}` in modelDescription.xml",
                self.model_identifier
            ),
        }
    }

    pub fn vr(&self, name: &str) -> u32 {
        self.variable(name).value_reference
    }

    pub fn of_kind(&self, kind: Kind) -> impl Iterator<Item = &Variable> {
        self.variables.iter().filter(move |v| v.kind == kind)
    }

    pub fn value_references(&self, kind: Kind) -> Vec<u32> {
        self.of_kind(kind).map(|v| v.value_reference).collect()
    }

    /// A value reference no variable of `kind` has.
    pub fn unknown_value_reference(&self, kind: Kind) -> u32 {
        let used: Vec<u32> = self.value_references(kind);
        (900_000..).find(|vr| !used.contains(vr)).unwrap_or(u32::MAX)
    }
}
