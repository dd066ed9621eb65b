//! What an SSP system needs of a model description beyond the variable table of
//! [`crate::fmu`]: each variable's unit, start value and range, the unit definitions,
//! and which inputs each output depends on (FMI 2.0 and 3.0), read with quick-xml.
//!
//! fmi-schema 0.8 models neither units nor ranges on FMI 2.0 `<Real>`, and the FMI 3.0
//! reader of [`crate::md3`] keeps only what stepping needs, so this reads both standards'
//! files once more, for the checks an SSP connection needs (unit dimensions, algebraic
//! loops) and for `cosim-run describe`.

use std::collections::HashMap;

use quick_xml::events::Event;
use quick_xml::Reader;

use crate::md3::{attributes, get};
use crate::units::Unit;

/// Per-variable attributes, by variable name.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct VarInfo {
    pub unit: Option<String>,
    pub start: Option<String>,
    pub min: Option<f64>,
    pub max: Option<f64>,
    /// The value references of the variables an output depends on; None: on every input
    /// (no `dependencies` attribute), as both standards say.
    pub dependencies: Option<Vec<u32>>,
}

/// The extra information of one model description.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct MdInfo {
    pub generation_tool: String,
    pub variables: HashMap<String, VarInfo>,
    pub units: HashMap<String, Unit>,
}

impl MdInfo {
    pub fn var(&self, name: &str) -> Option<&VarInfo> {
        self.variables.get(name)
    }

    /// Whether the FMU was exported by PythonFMU (its libraries embed an interpreter).
    pub fn is_python_fmu(&self) -> bool {
        self.generation_tool.starts_with("PythonFMU")
    }
}

fn float(attrs: &[(String, String)], key: &str) -> Option<f64> {
    get(attrs, key).and_then(|v| v.trim().parse::<f64>().ok())
}

fn exponent(attrs: &[(String, String)], key: &str, unit: &str) -> std::result::Result<i32, String> {
    get(attrs, key)
        .map(|v| {
            v.trim()
                .parse::<i32>()
                .map_err(|_| format!("unit '{unit}': BaseUnit {key}=\"{v}\" is not an integer"))
        })
        .transpose()
        .map(Option::unwrap_or_default)
}

/// Reads a `<BaseUnit>` (FMI 2.0, FMI 3.0 and SSP share its attributes).
pub fn base_unit(unit: &str, attrs: &[(String, String)]) -> std::result::Result<Unit, String> {
    let mut exponents = [0i32; 8];
    for (slot, key) in exponents.iter_mut().zip(crate::units::BASE_NAMES) {
        *slot = exponent(attrs, key, unit)?;
    }
    let factor = float(attrs, "factor").unwrap_or(1.0);
    let offset = float(attrs, "offset").unwrap_or(0.0);
    if !(factor.is_finite() && factor != 0.0 && offset.is_finite()) {
        return Err(format!(
            "unit '{unit}': BaseUnit factor {factor} / offset {offset} is not usable"
        ));
    }
    Ok(Unit {
        name: unit.to_owned(),
        exponents,
        factor,
        offset,
    })
}

/// The FMI 3.0 variable elements and the FMI 2.0 type elements.
fn is_type_element(tag: &str) -> bool {
    matches!(
        tag,
        "Real"
            | "Integer"
            | "Boolean"
            | "String"
            | "Enumeration"
            | "Float32"
            | "Float64"
            | "Int8"
            | "UInt8"
            | "Int16"
            | "UInt16"
            | "Int32"
            | "UInt32"
            | "Int64"
            | "UInt64"
            | "Binary"
            | "Clock"
    )
}

/// Reads a modelDescription.xml of either standard (FMI 2.0 dependencies are
/// ScalarVariable indices, turned into value references here).
pub fn parse(xml: &str) -> std::result::Result<MdInfo, String> {
    let mut reader = Reader::from_str(xml);
    let mut info = MdInfo::default();
    let mut path: Vec<String> = Vec::new();
    // FMI 2.0: the current ScalarVariable's name; the value reference of each index.
    let mut current: Option<String> = None;
    let mut vrs: Vec<u32> = Vec::new();
    let mut names_by_vr: HashMap<u32, String> = HashMap::new();
    let mut fmi2_outputs: Vec<(usize, Option<Vec<usize>>)> = Vec::new();
    let mut fmi3_outputs: Vec<(u32, Option<Vec<u32>>)> = Vec::new();
    // Type definitions: name -> unit (FMI 2.0 SimpleType/Real, FMI 3.0 Float64Type).
    let mut type_units: HashMap<String, String> = HashMap::new();
    let mut declared: HashMap<String, String> = HashMap::new();
    let mut simple_type: Option<String> = None;
    let mut unit_name: Option<String> = None;
    let mut fmi3 = false;
    loop {
        let event = reader
            .read_event()
            .map_err(|e| format!("XML error at byte {}: {e}", reader.buffer_position()))?;
        let (e, empty) = match &event {
            Event::Start(e) => (e, false),
            Event::Empty(e) => (e, true),
            Event::End(_) => {
                if let Some(tag) = path.pop() {
                    match tag.as_str() {
                        "ScalarVariable" => current = None,
                        "SimpleType" => simple_type = None,
                        "Unit" => unit_name = None,
                        _ => {}
                    }
                }
                continue;
            }
            Event::Eof => break,
            _ => continue,
        };
        let tag = String::from_utf8_lossy(e.local_name().as_ref()).into_owned();
        let section = path.get(1).map(String::as_str);
        let attrs = attributes(e)?;
        match (path.len(), section, tag.as_str()) {
            (0, _, "fmiModelDescription") => {
                info.generation_tool = get(&attrs, "generationTool").unwrap_or_default().to_owned();
                fmi3 = get(&attrs, "fmiVersion").is_some_and(|v| v.trim().starts_with('3'));
            }
            (2, Some("UnitDefinitions"), "Unit") => unit_name = get(&attrs, "name").map(str::to_owned),
            (3, Some("UnitDefinitions"), "BaseUnit") => {
                if let Some(name) = &unit_name {
                    info.units.insert(name.clone(), base_unit(name, &attrs)?);
                }
            }
            (2, Some("TypeDefinitions"), "SimpleType") => simple_type = get(&attrs, "name").map(str::to_owned),
            (3, Some("TypeDefinitions"), "Real") => {
                if let (Some(t), Some(u)) = (&simple_type, get(&attrs, "unit")) {
                    type_units.insert(t.clone(), u.to_owned());
                }
            }
            (2, Some("TypeDefinitions"), t) if fmi3 && t.ends_with("Type") => {
                if let (Some(n), Some(u)) = (get(&attrs, "name"), get(&attrs, "unit")) {
                    type_units.insert(n.to_owned(), u.to_owned());
                }
            }
            (2, Some("ModelVariables"), "ScalarVariable") => {
                let name = get(&attrs, "name").unwrap_or_default().to_owned();
                let vr = get(&attrs, "valueReference")
                    .and_then(|v| v.trim().parse::<u32>().ok())
                    .unwrap_or(u32::MAX);
                vrs.push(vr);
                names_by_vr.insert(vr, name.clone());
                info.variables.insert(name.clone(), VarInfo::default());
                current = Some(name);
            }
            (3, Some("ModelVariables"), t) if !fmi3 && is_type_element(t) => {
                if let Some(name) = &current {
                    let v = info.variables.entry(name.clone()).or_default();
                    read_attributes(v, &attrs);
                    if let Some(d) = get(&attrs, "declaredType") {
                        declared.insert(name.clone(), d.to_owned());
                    }
                }
            }
            (2, Some("ModelVariables"), t) if fmi3 && is_type_element(t) => {
                let name = get(&attrs, "name").unwrap_or_default().to_owned();
                if let Some(vr) = get(&attrs, "valueReference").and_then(|v| v.trim().parse::<u32>().ok()) {
                    names_by_vr.insert(vr, name.clone());
                }
                let v = info.variables.entry(name.clone()).or_default();
                read_attributes(v, &attrs);
                if let Some(d) = get(&attrs, "declaredType") {
                    declared.insert(name, d.to_owned());
                }
            }
            (3, Some("ModelStructure"), "Unknown") if !fmi3 && path.get(2).is_some_and(|p| p == "Outputs") => {
                let index = get(&attrs, "index").and_then(|v| v.trim().parse::<usize>().ok());
                let deps = get(&attrs, "dependencies")
                    .map(|d| d.split_whitespace().filter_map(|x| x.parse::<usize>().ok()).collect());
                if let Some(index) = index {
                    fmi2_outputs.push((index, deps));
                }
            }
            (2, Some("ModelStructure"), "Output") if fmi3 => {
                let vr = get(&attrs, "valueReference").and_then(|v| v.trim().parse::<u32>().ok());
                let deps = get(&attrs, "dependencies")
                    .map(|d| d.split_whitespace().filter_map(|x| x.parse::<u32>().ok()).collect());
                if let Some(vr) = vr {
                    fmi3_outputs.push((vr, deps));
                }
            }
            _ => {}
        }
        if !empty {
            path.push(tag);
        }
    }
    for (name, ty) in declared {
        if let (Some(v), Some(unit)) = (info.variables.get_mut(&name), type_units.get(&ty)) {
            v.unit.get_or_insert_with(|| unit.clone());
        }
    }
    for (index, deps) in fmi2_outputs {
        let Some(name) = index
            .checked_sub(1)
            .and_then(|i| vrs.get(i))
            .and_then(|vr| names_by_vr.get(vr))
        else {
            continue;
        };
        let deps = deps.map(|d| {
            d.into_iter()
                .filter_map(|i| i.checked_sub(1).and_then(|i| vrs.get(i).copied()))
                .collect()
        });
        if let Some(v) = info.variables.get_mut(name) {
            v.dependencies = deps;
        }
    }
    for (vr, deps) in fmi3_outputs {
        if let Some(v) = names_by_vr.get(&vr).and_then(|n| info.variables.get_mut(n)) {
            v.dependencies = deps;
        }
    }
    Ok(info)
}

fn read_attributes(v: &mut VarInfo, attrs: &[(String, String)]) {
    if let Some(u) = get(attrs, "unit") {
        v.unit = Some(u.to_owned());
    }
    v.start = get(attrs, "start").map(str::to_owned);
    v.min = float(attrs, "min");
    v.max = float(attrs, "max");
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fmi2_units_ranges_and_dependencies() {
        let xml = r#"<?xml version="1.0"?>
<fmiModelDescription fmiVersion="2.0" modelName="m" guid="g" generationTool="PythonFMU 0.7">
  <UnitDefinitions>
    <Unit name="mm"><BaseUnit m="1" factor="0.001"/></Unit>
  </UnitDefinitions>
  <TypeDefinitions><SimpleType name="Len"><Real unit="mm"/></SimpleType></TypeDefinitions>
  <ModelVariables>
    <ScalarVariable name="u" valueReference="7" causality="input"><Real start="1" min="-2" max="3"/></ScalarVariable>
    <ScalarVariable name="y" valueReference="9" causality="output"><Real declaredType="Len"/></ScalarVariable>
    <ScalarVariable name="w" valueReference="11" causality="output"><Real unit="mm"/></ScalarVariable>
  </ModelVariables>
  <ModelStructure><Outputs><Unknown index="2" dependencies="1"/><Unknown index="3" dependencies=""/></Outputs></ModelStructure>
</fmiModelDescription>"#;
        let md = parse(xml).expect("parses");
        assert!(md.is_python_fmu());
        let u = md.var("u").expect("u");
        assert_eq!((u.start.as_deref(), u.min, u.max), (Some("1"), Some(-2.0), Some(3.0)));
        let y = md.var("y").expect("y");
        assert_eq!(y.unit.as_deref(), Some("mm"));
        assert_eq!(y.dependencies, Some(vec![7]));
        assert_eq!(md.var("w").and_then(|w| w.dependencies.clone()), Some(vec![]));
        assert_eq!(md.units["mm"].factor, 0.001);
    }

    #[test]
    fn fmi3_dependencies_by_value_reference() {
        let xml = r#"<fmiModelDescription fmiVersion="3.0" modelName="m" instantiationToken="t">
  <ModelVariables>
    <Float64 name="u" valueReference="3" causality="input" unit="N"/>
    <Float64 name="y" valueReference="4" causality="output"/>
  </ModelVariables>
  <ModelStructure><Output valueReference="4" dependencies="3"/></ModelStructure>
</fmiModelDescription>"#;
        let md = parse(xml).expect("parses");
        assert_eq!(md.var("u").and_then(|u| u.unit.clone()).as_deref(), Some("N"));
        assert_eq!(md.var("y").and_then(|y| y.dependencies.clone()), Some(vec![3]));
        assert_eq!(md.var("u").and_then(|u| u.dependencies.clone()), None);
    }
}
