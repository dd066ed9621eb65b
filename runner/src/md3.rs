//! What the runner needs from an FMI 3.0 modelDescription.xml, read with quick-xml.
//!
//! rust-fmi's FMI 3.0 schema (fmi-schema 0.8) refuses attributes it does not model and
//! it models neither `unit` nor `displayUnit` on `<Float64>` (nor `<Enumeration>`
//! variables), so it cannot read the description of almost any real FMI 3.0 FMU, ours
//! included. The runner therefore reads the few things it uses itself (the header, the
//! Co-Simulation model identifier, the default experiment and every variable's name,
//! value reference, type, causality and variability) and leaves everything else alone.

use quick_xml::events::{BytesStart, Event};
use quick_xml::Reader;

use crate::types::{Causality, VarType, Variability};

/// A variable as the runner sees it.
#[derive(Clone, Debug, PartialEq)]
pub struct Variable3 {
    pub name: String,
    pub vr: u32,
    /// The element name: `Float64`, `Int32`, `Boolean`, ...
    pub element: &'static str,
    pub causality: Causality,
    pub variability: Variability,
    /// Whether the variable has `<Dimension>` children (an array).
    pub array: bool,
}

impl Variable3 {
    /// How the runner exchanges the variable: Float64, Int32 and Boolean scalars map onto
    /// the FMI 2.0 families Real, Integer and Boolean; everything else is not exchanged.
    pub fn var_type(&self) -> VarType {
        match (self.element, self.array) {
            (_, true) => VarType::Other,
            ("Float64", _) => VarType::Real,
            ("Int32", _) => VarType::Integer,
            ("Boolean", _) => VarType::Boolean,
            ("String", _) => VarType::String,
            _ => VarType::Other,
        }
    }
}

/// The parts of an FMI 3.0 model description the runner uses.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Description3 {
    pub fmi_version: String,
    pub model_name: String,
    pub instantiation_token: String,
    /// `modelIdentifier` of `<CoSimulation>`, None without that element.
    pub co_simulation: Option<String>,
    pub stop_time: Option<f64>,
    pub step_size: Option<f64>,
    pub variables: Vec<Variable3>,
}

/// The variable elements of FMI 3.0 (`Enumeration` included, which fmi-schema lacks).
const TYPES: [&str; 15] = [
    "Float32",
    "Float64",
    "Int8",
    "UInt8",
    "Int16",
    "UInt16",
    "Int32",
    "UInt32",
    "Int64",
    "UInt64",
    "Boolean",
    "String",
    "Binary",
    "Clock",
    "Enumeration",
];

/// The attributes of an element, unescaped (shared with [`crate::mdinfo`]).
pub(crate) fn attributes(e: &BytesStart) -> Result<Vec<(String, String)>, String> {
    e.attributes()
        .map(|a| {
            let a = a.map_err(|err| err.to_string())?;
            let key = String::from_utf8_lossy(a.key.as_ref()).into_owned();
            let value = a.unescape_value().map_err(|err| err.to_string())?.into_owned();
            Ok((key, value))
        })
        .collect()
}

pub(crate) fn get<'a>(attrs: &'a [(String, String)], key: &str) -> Option<&'a str> {
    attrs.iter().find(|(k, _)| k == key).map(|(_, v)| v.as_str())
}

fn number(attrs: &[(String, String)], key: &str, element: &str) -> Result<Option<f64>, String> {
    get(attrs, key)
        .map(|v| {
            v.trim()
                .parse::<f64>()
                .map_err(|_| format!("<{element}> {key}=\"{v}\" is not a number"))
        })
        .transpose()
}

fn causality(text: Option<&str>, name: &str) -> Result<Causality, String> {
    Ok(match text {
        None | Some("local") => Causality::Local,
        Some("parameter") => Causality::Parameter,
        Some("calculatedParameter") => Causality::CalculatedParameter,
        Some("structuralParameter") => Causality::StructuralParameter,
        Some("input") => Causality::Input,
        Some("output") => Causality::Output,
        Some("independent") => Causality::Independent,
        Some(other) => return Err(format!("variable '{name}' has an unknown causality \"{other}\"")),
    })
}

fn variability(text: Option<&str>, element: &str, name: &str) -> Result<Variability, String> {
    Ok(match text {
        // FMI 3.0: continuous for Float32 and Float64, discrete for every other type.
        None if element.starts_with("Float") => Variability::Continuous,
        None => Variability::Discrete,
        Some("constant") => Variability::Constant,
        Some("fixed") => Variability::Fixed,
        Some("tunable") => Variability::Tunable,
        Some("discrete") => Variability::Discrete,
        Some("continuous") => Variability::Continuous,
        Some(other) => return Err(format!("variable '{name}' has an unknown variability \"{other}\"")),
    })
}

fn variable(element: &'static str, attrs: &[(String, String)]) -> Result<Variable3, String> {
    let name = get(attrs, "name").ok_or_else(|| format!("a <{element}> variable has no name"))?;
    let vr_text = get(attrs, "valueReference").ok_or_else(|| format!("variable '{name}' has no valueReference"))?;
    let vr = vr_text
        .trim()
        .parse::<u32>()
        .map_err(|_| format!("variable '{name}' has an invalid valueReference \"{vr_text}\""))?;
    Ok(Variable3 {
        name: name.to_owned(),
        vr,
        element,
        causality: causality(get(attrs, "causality"), name)?,
        variability: variability(get(attrs, "variability"), element, name)?,
        array: false,
    })
}

/// Reads an FMI 3.0 modelDescription.xml; the error text says what is wrong.
pub fn parse(xml: &str) -> Result<Description3, String> {
    let mut reader = Reader::from_str(xml);
    let mut md = Description3::default();
    // The element names from the root to the current element.
    let mut path: Vec<String> = Vec::new();
    let mut root_seen = false;
    loop {
        let event = reader
            .read_event()
            .map_err(|e| format!("XML error at byte {}: {e}", reader.buffer_position()))?;
        let (e, empty) = match &event {
            Event::Start(e) => (e, false),
            Event::Empty(e) => (e, true),
            Event::End(_) => {
                path.pop();
                continue;
            }
            Event::Eof => break,
            _ => continue,
        };
        let tag = String::from_utf8_lossy(e.local_name().as_ref()).into_owned();
        let parent = path.last().map(String::as_str);
        match (path.len(), parent, tag.as_str()) {
            (0, _, "fmiModelDescription") => {
                let attrs = attributes(e)?;
                root_seen = true;
                md.fmi_version = get(&attrs, "fmiVersion").unwrap_or_default().to_owned();
                md.model_name = get(&attrs, "modelName").unwrap_or_default().to_owned();
                md.instantiation_token = get(&attrs, "instantiationToken")
                    .ok_or("<fmiModelDescription> has no instantiationToken")?
                    .to_owned();
            }
            (0, _, other) => return Err(format!("the root element is <{other}>, not <fmiModelDescription>")),
            (1, _, "CoSimulation") => {
                let attrs = attributes(e)?;
                let id = get(&attrs, "modelIdentifier").ok_or("<CoSimulation> has no modelIdentifier")?;
                md.co_simulation = Some(id.to_owned());
            }
            (1, _, "DefaultExperiment") => {
                let attrs = attributes(e)?;
                md.stop_time = number(&attrs, "stopTime", "DefaultExperiment")?;
                md.step_size = number(&attrs, "stepSize", "DefaultExperiment")?;
            }
            (2, Some("ModelVariables"), t) => {
                let element = TYPES
                    .iter()
                    .find(|&&k| k == t)
                    .ok_or_else(|| format!("<ModelVariables> holds an unknown element <{t}>"))?;
                md.variables.push(variable(element, &attributes(e)?)?);
            }
            (3, _, "Dimension") if path.get(1).is_some_and(|p| p == "ModelVariables") => {
                if let Some(v) = md.variables.last_mut() {
                    v.array = true;
                }
            }
            _ => {}
        }
        if !empty {
            path.push(tag);
        }
    }
    if !root_seen {
        return Err("no <fmiModelDescription> element".into());
    }
    Ok(md)
}

/// The smallest FMI 3.0 description rust-fmi's importer accepts, carrying what its
/// `fmi3InstantiateCoSimulation` call uses: the instantiation token and the model
/// identifier (the variables come from [`parse`]).
pub fn minimal_xml(md: &Description3, model_identifier: &str) -> String {
    format!(
        "<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n<fmiModelDescription fmiVersion=\"{}\" modelName=\"{}\" \
         instantiationToken=\"{}\"><CoSimulation modelIdentifier=\"{}\"/></fmiModelDescription>",
        escape(&md.fmi_version),
        escape(&md.model_name),
        escape(&md.instantiation_token),
        escape(model_identifier)
    )
}

fn escape(text: &str) -> String {
    quick_xml::escape::escape(text).into_owned()
}

#[cfg(test)]
mod tests {
    use super::*;

    const XML: &str = r#"<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="3.0" modelName="M &amp; N" instantiationToken="{abc}">
  <CoSimulation modelIdentifier="M" hasEventMode="false"/>
  <UnitDefinitions><Unit name="m"><BaseUnit m="1"/></Unit></UnitDefinitions>
  <DefaultExperiment startTime="0" stopTime="20" stepSize="0.001"/>
  <ModelVariables>
    <Float64 name="time" valueReference="0" causality="independent" variability="continuous"/>
    <Float64 name="x" valueReference="1" causality="output" unit="m" displayUnit="mm"/>
    <Int32 name="mode" valueReference="7" causality="parameter" variability="fixed" start="2"/>
    <Boolean name="on" valueReference="8" causality="output"/>
    <Float64 name="v" valueReference="9" causality="input"><Dimension start="3"/></Float64>
    <Enumeration name="e" valueReference="10" declaredType="E" causality="parameter" variability="tunable"/>
    <Float64 name="y" valueReference="11"/>
  </ModelVariables>
  <ModelStructure><Output valueReference="1"/><Output valueReference="8"/></ModelStructure>
</fmiModelDescription>"#;

    #[test]
    fn reads_what_the_runner_needs() {
        let md = parse(XML).unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(md.fmi_version, "3.0");
        assert_eq!(md.model_name, "M & N");
        assert_eq!(md.instantiation_token, "{abc}");
        assert_eq!(md.co_simulation.as_deref(), Some("M"));
        assert_eq!((md.stop_time, md.step_size), (Some(20.0), Some(0.001)));
        let summary: Vec<(&str, u32, VarType, Causality, Variability)> = md
            .variables
            .iter()
            .map(|v| (v.name.as_str(), v.vr, v.var_type(), v.causality, v.variability))
            .collect();
        assert_eq!(
            summary,
            vec![
                (
                    "time",
                    0,
                    VarType::Real,
                    Causality::Independent,
                    Variability::Continuous
                ),
                ("x", 1, VarType::Real, Causality::Output, Variability::Continuous),
                ("mode", 7, VarType::Integer, Causality::Parameter, Variability::Fixed),
                ("on", 8, VarType::Boolean, Causality::Output, Variability::Discrete),
                ("v", 9, VarType::Other, Causality::Input, Variability::Continuous),
                ("e", 10, VarType::Other, Causality::Parameter, Variability::Tunable),
                ("y", 11, VarType::Real, Causality::Local, Variability::Continuous),
            ]
        );
        assert!(md.variables[4].array);
    }

    #[test]
    fn says_what_is_wrong() {
        for (xml, want) in [
            ("<fmiModelDescription fmiVersion=\"3.0\"/>", "instantiationToken"),
            ("<foo/>", "root element"),
            (
                "<fmiModelDescription instantiationToken=\"t\"><ModelVariables><Float64 name=\"a\"/></ModelVariables></fmiModelDescription>",
                "no valueReference",
            ),
            (
                "<fmiModelDescription instantiationToken=\"t\"><ModelVariables><Float64 name=\"a\" valueReference=\"-1\"/></ModelVariables></fmiModelDescription>",
                "invalid valueReference",
            ),
            (
                "<fmiModelDescription instantiationToken=\"t\"><ModelVariables><Real name=\"a\" valueReference=\"1\"/></ModelVariables></fmiModelDescription>",
                "unknown element <Real>",
            ),
            (
                "<fmiModelDescription instantiationToken=\"t\"><DefaultExperiment stopTime=\"x\"/></fmiModelDescription>",
                "not a number",
            ),
            ("<fmiModelDescription instantiationToken=\"t\"><a></b></fmiModelDescription>", "XML error"),
        ] {
            match parse(xml) {
                Ok(md) => panic!("{xml} parsed: {md:?}"),
                Err(e) => assert!(e.contains(want), "{xml}: {e}"),
            }
        }
    }

    #[test]
    fn the_minimal_description_escapes_and_keeps_the_token() {
        let md = parse(XML).unwrap_or_else(|e| panic!("{e}"));
        let xml = minimal_xml(&md, "M");
        assert!(xml.contains("modelName=\"M &amp; N\""), "{xml}");
        assert!(xml.contains("instantiationToken=\"{abc}\""), "{xml}");
        let again = parse(&xml).unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(again.instantiation_token, md.instantiation_token);
        assert_eq!(again.co_simulation.as_deref(), Some("M"));
    }
}
