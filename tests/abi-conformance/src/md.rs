//! The parts of the packaged `modelDescription.xml` the tests need: GUID (FMI 2.0) or
//! instantiation token (FMI 3.0), model identifier and the variable list (names, value
//! references, types, causality, variability, start values and ranges). FMI 3.0's
//! `Float64` and `Int32` are read as [`Kind::Real`] and [`Kind::Integer`].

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
    /// `fmiVersion`: "2.0" or "3.0".
    pub fmi_version: String,
    /// The GUID (FMI 2.0) or the instantiationToken (FMI 3.0).
    pub guid: String,
    pub model_identifier: String,
    /// Whether the description offers Model Exchange beside Co-Simulation.
    pub model_exchange: bool,
    /// Whether the Co-Simulation interface declares providesDirectionalDerivative(s).
    pub directional_derivatives: bool,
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

/// A variable from the attributes of its declaration (`ScalarVariable` in FMI 2.0, the
/// typed element in FMI 3.0) and of its type element (the same element in FMI 3.0).
fn variable(
    declaration: &HashMap<String, String>,
    typed: &HashMap<String, String>,
    kind: Kind,
) -> Result<Variable, String> {
    let name = declaration.get("name").cloned().ok_or("a variable without a name")?;
    let value_reference = declaration
        .get("valueReference")
        .and_then(|v| v.parse().ok())
        .ok_or_else(|| format!("{name}: no valid valueReference"))?;
    let default_variability = if kind == Kind::Real { "continuous" } else { "discrete" };
    Ok(Variable {
        value_reference,
        kind,
        causality: declaration.get("causality").cloned().unwrap_or_else(|| "local".into()),
        variability: declaration
            .get("variability")
            .cloned()
            .unwrap_or_else(|| default_variability.into()),
        start: typed.get("start").cloned(),
        min: typed.get("min").and_then(|v| v.parse().ok()),
        max: typed.get("max").and_then(|v| v.parse().ok()),
        name,
    })
}

impl ModelDescription {
    pub fn parse(xml: &str) -> Result<ModelDescription, String> {
        let mut reader = Reader::from_str(xml);
        let mut fmi_version = None;
        let mut guid = None;
        let mut model_identifier = None;
        let mut model_exchange = false;
        let mut directional_derivatives = false;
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
            let fmi3 = fmi_version.as_deref() == Some("3.0");
            match e.name().as_ref() {
                b"fmiModelDescription" => {
                    let mut a = attributes(&e)?;
                    fmi_version = a.remove("fmiVersion");
                    let token = if fmi_version.as_deref() == Some("3.0") {
                        "instantiationToken"
                    } else {
                        "guid"
                    };
                    guid = a.remove(token);
                }
                b"CoSimulation" => {
                    let mut a = attributes(&e)?;
                    model_identifier = a.remove("modelIdentifier");
                    let flag = a
                        .remove("providesDirectionalDerivative")
                        .or_else(|| a.remove("providesDirectionalDerivatives"));
                    directional_derivatives = flag.as_deref() == Some("true");
                }
                b"ModelExchange" => model_exchange = true,
                b"ScalarVariable" if !fmi3 => open = Some(attributes(&e)?),
                tag @ (b"Real" | b"Integer" | b"Boolean" | b"String" | b"Enumeration") if !fmi3 => {
                    let Some(sv) = open.take() else { continue };
                    let kind = match tag {
                        b"Real" => Kind::Real,
                        b"Integer" => Kind::Integer,
                        b"Boolean" => Kind::Boolean,
                        b"String" => Kind::String,
                        _ => Kind::Enumeration,
                    };
                    variables.push(variable(&sv, &attributes(&e)?, kind)?);
                }
                // FMI 3.0: one element per variable, named after its type, directly in
                // ModelVariables (type definitions are `<Float64Type>` and so on).
                tag @ (b"Float64" | b"Int32" | b"Boolean" | b"String" | b"Enumeration") if fmi3 => {
                    let kind = match tag {
                        b"Float64" => Kind::Real,
                        b"Int32" => Kind::Integer,
                        b"Boolean" => Kind::Boolean,
                        b"String" => Kind::String,
                        _ => Kind::Enumeration,
                    };
                    let a = attributes(&e)?;
                    variables.push(variable(&a, &a, kind)?);
                }
                tag @ (b"Float32" | b"Int8" | b"UInt8" | b"Int16" | b"UInt16" | b"UInt32" | b"Int64" | b"UInt64"
                | b"Binary" | b"Clock")
                    if fmi3 =>
                {
                    return Err(format!(
                        "variable of type {} (the tests know Float64, Int32, Boolean, String and Enumeration)",
                        String::from_utf8_lossy(tag)
                    ));
                }
                _ => {}
            }
        }
        let by_name = variables.iter().enumerate().map(|(i, v)| (v.name.clone(), i)).collect();
        Ok(ModelDescription {
            fmi_version: fmi_version.ok_or("no fmiVersion attribute")?,
            guid: guid.ok_or("no guid / instantiationToken attribute")?,
            model_identifier: model_identifier.ok_or("no CoSimulation element")?,
            model_exchange,
            directional_derivatives,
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
