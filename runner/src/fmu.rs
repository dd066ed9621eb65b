//! One FMI 2.0 Co-Simulation FMU: its variable table, and instances of it.

use std::collections::HashMap;
use std::ffi::CString;
use std::path::{Path, PathBuf};

use fmi::fmi2::import::Fmi2Import;
use fmi::fmi2::instance::{CoSimulation, Common, InstanceCS};
use fmi::fmi2::schema::{Causality, ScalarVariableElement, Variability};
use fmi::fmi2::{Fmi2Error, Fmi2Res};
use fmi::import;
use fmi::traits::FmiImport;

use crate::error::{Error, Result};
use crate::logcap;

/// The FMI 2.0 base type of a variable.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum VarType {
    Real,
    Integer,
    Boolean,
    String,
    Enumeration,
}

impl VarType {
    pub fn as_str(self) -> &'static str {
        match self {
            VarType::Real => "Real",
            VarType::Integer => "Integer",
            VarType::Boolean => "Boolean",
            VarType::String => "String",
            VarType::Enumeration => "Enumeration",
        }
    }

    /// The FMI get/set function family that carries the type (Enumerations travel
    /// as Integers); None for String, which the runner does not exchange.
    pub fn kind(self) -> Option<Kind> {
        match self {
            VarType::Real => Some(Kind::Real),
            VarType::Integer | VarType::Enumeration => Some(Kind::Integer),
            VarType::Boolean => Some(Kind::Boolean),
            VarType::String => None,
        }
    }
}

/// The three value families exchanged per step.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Kind {
    Real,
    Integer,
    Boolean,
}

/// One ScalarVariable of the model description.
#[derive(Clone, Debug)]
pub struct Variable {
    pub name: String,
    pub vr: u32,
    pub ty: VarType,
    pub causality: Causality,
    pub variability: Variability,
}

impl Variable {
    pub fn is_output(&self) -> bool {
        self.causality == Causality::Output
    }

    pub fn is_input(&self) -> bool {
        self.causality == Causality::Input
    }

    /// Whether a start value may be set before initialization (FMI 2.0 table of
    /// allowed calls: inputs and non-constant parameters).
    pub fn is_settable(&self) -> bool {
        matches!(self.causality, Causality::Parameter | Causality::Input) && self.variability != Variability::Constant
    }
}

/// An imported FMU. The import owns the unzipped directory, which is deleted when
/// it is dropped; instances borrow the `Fmu` so they cannot outlive it.
pub struct Fmu {
    path: PathBuf,
    import: Fmi2Import,
    model_identifier: String,
    variables: Vec<Variable>,
    by_name: HashMap<String, usize>,
    default_stop: Option<f64>,
    default_step: Option<f64>,
}

impl std::fmt::Debug for Fmu {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Fmu")
            .field("path", &self.path)
            .field("model_identifier", &self.model_identifier)
            .field("variables", &self.variables.len())
            .finish()
    }
}

impl Fmu {
    /// Unzips and reads an FMI 2.0 Co-Simulation FMU.
    pub fn load(path: impl AsRef<Path>) -> Result<Self> {
        let path = path.as_ref().to_path_buf();
        if !path.is_file() {
            return Err(Error::FmuNotFound(path));
        }
        let load_err = |source| Error::Load {
            path: path.clone(),
            source,
        };
        // Peek first: the FMI 2.0 parser's error on an FMI 3.0 file does not say so.
        let peek = import::peek_descr_path(&path).map_err(load_err)?;
        if !peek.fmi_version.trim().starts_with("2.") {
            return Err(Error::UnsupportedVersion {
                path,
                version: peek.fmi_version,
            });
        }
        let import: Fmi2Import = import::from_path(&path).map_err(load_err)?;
        let md = import.model_description();
        let Some(cs) = md.co_simulation.as_ref() else {
            return Err(Error::NotCoSimulation { path });
        };
        let model_identifier = cs.model_identifier.clone();
        let variables: Vec<Variable> = md
            .model_variables
            .variables
            .iter()
            .map(|sv| Variable {
                name: sv.name.clone(),
                vr: sv.value_reference,
                ty: match sv.elem {
                    ScalarVariableElement::Real(_) => VarType::Real,
                    ScalarVariableElement::Integer(_) => VarType::Integer,
                    ScalarVariableElement::Boolean(_) => VarType::Boolean,
                    ScalarVariableElement::String => VarType::String,
                    ScalarVariableElement::Enumeration => VarType::Enumeration,
                },
                causality: sv.causality.clone(),
                variability: sv.variability.unwrap_or_default(),
            })
            .collect();
        let by_name = variables.iter().enumerate().map(|(i, v)| (v.name.clone(), i)).collect();
        let de = md.default_experiment.as_ref();
        let default_stop = de.and_then(|d| d.stop_time);
        let default_step = de.and_then(|d| d.step_size);
        Ok(Fmu {
            path,
            import,
            model_identifier,
            variables,
            by_name,
            default_stop,
            default_step,
        })
    }

    pub fn path(&self) -> &Path {
        &self.path
    }

    pub fn model_identifier(&self) -> &str {
        &self.model_identifier
    }

    pub fn variables(&self) -> &[Variable] {
        &self.variables
    }

    pub fn variable(&self, name: &str) -> Option<&Variable> {
        self.by_name.get(name).map(|&i| &self.variables[i])
    }

    pub fn outputs(&self) -> impl Iterator<Item = &Variable> {
        self.variables.iter().filter(|v| v.is_output())
    }

    pub fn inputs(&self) -> impl Iterator<Item = &Variable> {
        self.variables.iter().filter(|v| v.is_input())
    }

    /// DefaultExperiment stopTime, if declared.
    pub fn default_stop_time(&self) -> Option<f64> {
        self.default_stop
    }

    /// DefaultExperiment stepSize, if declared.
    pub fn default_step(&self) -> Option<f64> {
        self.default_step
    }

    /// A new Co-Simulation instance playing `role` ("plant", "controller").
    pub fn instantiate(&self, role: &str, logging_on: bool) -> Result<Slave<'_>> {
        let label = format!("{role} {}", self.model_identifier);
        let instance_name = logcap::unique_name(role);
        match self.import.instantiate_cs(&instance_name, false, logging_on) {
            Ok(inst) => Ok(Slave {
                fmu: self,
                label,
                instance_name,
                inst,
            }),
            Err(e) => {
                let detail = format!("{e} ({})", logcap::last_problem(&instance_name));
                logcap::forget(&instance_name);
                Err(Error::Instantiate { fmu: label, detail })
            }
        }
    }
}

/// A parsed start value, typed for its setter.
#[derive(Clone, Debug, PartialEq)]
pub enum Value {
    Real(f64),
    Integer(i32),
    Boolean(bool),
    String(String),
}

impl Value {
    /// Parses `text` for a variable of type `ty`.
    pub fn parse(name: &str, ty: VarType, text: &str) -> Result<Value> {
        let bad = || Error::BadValue {
            name: name.to_owned(),
            ty: ty.as_str(),
            value: text.to_owned(),
        };
        let t = text.trim();
        match ty {
            VarType::Real => match t.parse::<f64>() {
                Ok(x) if x.is_finite() => Ok(Value::Real(x)),
                _ => Err(bad()),
            },
            VarType::Integer | VarType::Enumeration => t.parse::<i32>().map(Value::Integer).map_err(|_| bad()),
            VarType::Boolean => match t.to_ascii_lowercase().as_str() {
                "true" | "1" => Ok(Value::Boolean(true)),
                "false" | "0" => Ok(Value::Boolean(false)),
                _ => Err(bad()),
            },
            VarType::String if !text.contains('\0') => Ok(Value::String(text.to_owned())),
            VarType::String => Err(bad()),
        }
    }
}

/// A live instance. Dropping it frees the instance (fmi2FreeInstance).
pub struct Slave<'f> {
    fmu: &'f Fmu,
    label: String,
    instance_name: String,
    inst: InstanceCS,
}

impl Drop for Slave<'_> {
    fn drop(&mut self) {
        logcap::forget(&self.instance_name);
    }
}

impl<'f> Slave<'f> {
    pub fn fmu(&self) -> &'f Fmu {
        self.fmu
    }

    /// "role modelIdentifier", used in messages.
    pub fn label(&self) -> &str {
        &self.label
    }

    fn check(&self, call: &'static str, time: Option<f64>, r: Result<Fmi2Res, Fmi2Error>) -> Result<()> {
        let status = match r {
            Ok(Fmi2Res::OK) | Ok(Fmi2Res::Warning) => return Ok(()),
            // Asynchronous stepping is never requested, so Pending is a protocol error.
            Ok(Fmi2Res::Pending) => "Pending (asynchronous DoStep is not supported)".to_owned(),
            Err(e) => e.to_string(),
        };
        Err(Error::Fmi {
            fmu: self.label.clone(),
            call,
            status,
            time,
            detail: logcap::last_problem(&self.instance_name),
        })
    }

    pub fn setup_experiment(&mut self, start: f64, stop: Option<f64>) -> Result<()> {
        let r = self.inst.setup_experiment(None, start, stop);
        self.check("fmi2SetupExperiment", None, r)
    }

    pub fn enter_initialization_mode(&mut self) -> Result<()> {
        let r = self.inst.enter_initialization_mode();
        self.check("fmi2EnterInitializationMode", None, r)
    }

    pub fn exit_initialization_mode(&mut self) -> Result<()> {
        let r = self.inst.exit_initialization_mode();
        self.check("fmi2ExitInitializationMode", None, r)
    }

    pub fn terminate(&mut self) -> Result<()> {
        let r = self.inst.terminate();
        self.check("fmi2Terminate", None, r)
    }

    /// Sets one variable (used for start values, not in the stepping loop).
    pub fn set_value(&mut self, vr: u32, value: &Value) -> Result<()> {
        let vrs = [vr];
        match value {
            Value::Real(x) => {
                let r = self.inst.set_real(&vrs, &[*x]);
                self.check("fmi2SetReal", None, r)
            }
            Value::Integer(i) => {
                let r = self.inst.set_integer(&vrs, &[*i]);
                self.check("fmi2SetInteger", None, r)
            }
            Value::Boolean(b) => {
                let r = self.inst.set_boolean(&vrs, &[i32::from(*b)]);
                self.check("fmi2SetBoolean", None, r)
            }
            Value::String(s) => {
                // Value::parse rejects interior NULs, so this cannot fail; map it anyway.
                let c = CString::new(s.as_str()).map_err(|_| Error::BadValue {
                    name: format!("value reference {vr}"),
                    ty: "String",
                    value: s.clone(),
                })?;
                let status = match self.inst.set_string(&vrs, &[c]) {
                    Ok(()) => Ok(Fmi2Res::OK),
                    Err(e) => Err(e),
                };
                self.check("fmi2SetString", None, status)
            }
        }
    }

    pub fn do_step(&mut self, t: f64, h: f64) -> Result<()> {
        let r = self.inst.do_step(t, h, true);
        self.check("fmi2DoStep", Some(t), r)
    }

    /// Reads every value of `port` (one call per value family).
    pub fn get(&mut self, port: &mut Port, time: f64) -> Result<()> {
        if !port.real_vr.is_empty() {
            let r = self.inst.get_real(&port.real_vr, &mut port.real);
            self.check("fmi2GetReal", Some(time), r)?;
        }
        if !port.int_vr.is_empty() {
            let r = self.inst.get_integer(&port.int_vr, &mut port.int);
            self.check("fmi2GetInteger", Some(time), r)?;
        }
        if !port.bool_vr.is_empty() {
            let r = self.inst.get_boolean(&port.bool_vr, &mut port.boolean);
            self.check("fmi2GetBoolean", Some(time), r)?;
        }
        Ok(())
    }

    /// Writes every value of `port` (one call per value family).
    pub fn set(&mut self, port: &Port, time: f64) -> Result<()> {
        if !port.real_vr.is_empty() {
            let r = self.inst.set_real(&port.real_vr, &port.real);
            self.check("fmi2SetReal", Some(time), r)?;
        }
        if !port.int_vr.is_empty() {
            let r = self.inst.set_integer(&port.int_vr, &port.int);
            self.check("fmi2SetInteger", Some(time), r)?;
        }
        if !port.bool_vr.is_empty() {
            let r = self.inst.set_boolean(&port.bool_vr, &port.boolean);
            self.check("fmi2SetBoolean", Some(time), r)?;
        }
        Ok(())
    }
}

/// Where a value lives in a [`Port`].
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Slot {
    pub kind: Kind,
    pub index: usize,
}

/// Value references and value buffers for one batched get or set per family,
/// allocated once so the stepping loop allocates nothing.
#[derive(Clone, Debug, Default)]
pub struct Port {
    real_vr: Vec<u32>,
    real: Vec<f64>,
    int_vr: Vec<u32>,
    int: Vec<i32>,
    bool_vr: Vec<u32>,
    boolean: Vec<i32>,
}

impl Port {
    pub fn add(&mut self, kind: Kind, vr: u32) -> Slot {
        let (vrs, index) = match kind {
            Kind::Real => {
                self.real.push(0.0);
                (&mut self.real_vr, self.real.len() - 1)
            }
            Kind::Integer => {
                self.int.push(0);
                (&mut self.int_vr, self.int.len() - 1)
            }
            Kind::Boolean => {
                self.boolean.push(0);
                (&mut self.bool_vr, self.boolean.len() - 1)
            }
        };
        vrs.push(vr);
        Slot { kind, index }
    }

    pub fn len(&self) -> usize {
        self.real.len() + self.int.len() + self.boolean.len()
    }

    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// The value at `slot` as f64 (exact for Integer and Boolean).
    pub fn value(&self, slot: Slot) -> f64 {
        match slot.kind {
            Kind::Real => self.real[slot.index],
            Kind::Integer => f64::from(self.int[slot.index]),
            Kind::Boolean => f64::from(i32::from(self.boolean[slot.index] != 0)),
        }
    }

    /// Sets the value at `slot` (used by benchmarks to hold inputs constant).
    pub fn set_value(&mut self, slot: Slot, x: f64) {
        match slot.kind {
            Kind::Real => self.real[slot.index] = x,
            // Only ever fed values read from an Integer or Boolean port, so exact.
            Kind::Integer => self.int[slot.index] = x as i32,
            Kind::Boolean => self.boolean[slot.index] = i32::from(x != 0.0),
        }
    }

    /// Copies one value between ports of the same kind, untouched (no f64 round trip).
    pub fn copy_from(&mut self, dst: Slot, src_port: &Port, src: Slot) {
        match dst.kind {
            Kind::Real => self.real[dst.index] = src_port.real[src.index],
            Kind::Integer => self.int[dst.index] = src_port.int[src.index],
            Kind::Boolean => self.boolean[dst.index] = src_port.boolean[src.index],
        }
    }
}
