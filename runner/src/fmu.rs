//! One FMI 2.0 or FMI 3.0 Co-Simulation FMU: its variable table, and instances of it.
//!
//! The standard is chosen by the `fmiVersion` of the file's modelDescription.xml. Both
//! are imported with rust-fmi (the `fmi` crate), which holds every `unsafe` call; for
//! FMI 3.0 the runner reads the model description itself ([`crate::md3`]) because
//! fmi-schema 0.8 cannot.

use std::collections::HashMap;
use std::ffi::CString;
use std::path::{Path, PathBuf};

use fmi::fmi2::import::Fmi2Import;
use fmi::fmi2::instance::{CoSimulation as _, Common as _, InstanceCS as Instance2};
use fmi::fmi2::schema::{self as schema2, ScalarVariableElement};
use fmi::fmi2::{Fmi2Error, Fmi2Res};
use fmi::fmi3::import::Fmi3Import;
use fmi::fmi3::instance::InstanceCS as Instance3;
use fmi::fmi3::{CoSimulation as _, Common as _, Fmi3Error, Fmi3Model as _, Fmi3Res, GetSet as _};
use fmi::schema::minimal::MinModelDescription;
use fmi::schema::traits::FmiModelDescription as _;
use fmi::traits::FmiImport;

use crate::archive::{self, Limits};
use crate::error::{Error, Result};
use crate::logcap;
use crate::md3;
use crate::mdinfo::{self, MdInfo};
pub use crate::types::{Causality, Kind, VarType, Variability};

/// The FMI standard of an FMU, from its modelDescription.xml.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum FmiVersion {
    Fmi2,
    Fmi3,
}

impl FmiVersion {
    pub fn as_str(self) -> &'static str {
        match self {
            FmiVersion::Fmi2 => "2.0",
            FmiVersion::Fmi3 => "3.0",
        }
    }
}

impl From<&schema2::Causality> for Causality {
    fn from(c: &schema2::Causality) -> Self {
        match c {
            schema2::Causality::Parameter => Causality::Parameter,
            schema2::Causality::CalculatedParameter => Causality::CalculatedParameter,
            schema2::Causality::Input => Causality::Input,
            schema2::Causality::Output => Causality::Output,
            schema2::Causality::Local => Causality::Local,
            schema2::Causality::Independent => Causality::Independent,
        }
    }
}

impl From<schema2::Variability> for Variability {
    fn from(v: schema2::Variability) -> Self {
        match v {
            schema2::Variability::Constant => Variability::Constant,
            schema2::Variability::Fixed => Variability::Fixed,
            schema2::Variability::Tunable => Variability::Tunable,
            schema2::Variability::Discrete => Variability::Discrete,
            schema2::Variability::Continuous => Variability::Continuous,
        }
    }
}

/// One variable of the model description.
#[derive(Clone, Debug)]
pub struct Variable {
    pub name: String,
    pub vr: u32,
    pub ty: VarType,
    /// The type as the model description writes it (`Real`, `Float64`, `Int32[]`, ...),
    /// for messages.
    pub type_name: String,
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

    /// Whether a start value may be set before initialization (FMI 2.0 and 3.0 tables
    /// of allowed calls: inputs and non-constant parameters).
    pub fn is_settable(&self) -> bool {
        matches!(self.causality, Causality::Parameter | Causality::Input) && self.variability != Variability::Constant
    }
}

enum Import {
    Fmi2(Fmi2Import),
    Fmi3(Fmi3Import),
}

/// An imported FMU. The import owns the unzipped directory, which is deleted when
/// it is dropped; instances borrow the `Fmu` so they cannot outlive it.
pub struct Fmu {
    path: PathBuf,
    import: Import,
    model_identifier: String,
    variables: Vec<Variable>,
    by_name: HashMap<String, usize>,
    default_stop: Option<f64>,
    default_step: Option<f64>,
    /// Units, starts, ranges, dependencies and the generating tool, for SSP systems,
    /// `describe` and the PythonFMU logging guard.
    info: MdInfo,
}

impl std::fmt::Debug for Fmu {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Fmu")
            .field("path", &self.path)
            .field("fmi_version", &self.fmi_version())
            .field("model_identifier", &self.model_identifier)
            .field("variables", &self.variables.len())
            .finish()
    }
}

/// What a loader hands to [`Fmu::new`].
struct Loaded {
    import: Import,
    model_identifier: String,
    variables: Vec<Variable>,
    default_stop: Option<f64>,
    default_step: Option<f64>,
}

impl Fmu {
    /// Unzips and reads an FMI 2.0 or FMI 3.0 Co-Simulation FMU, whichever its
    /// modelDescription.xml declares, within the default [`Limits`].
    pub fn load(path: impl AsRef<Path>) -> Result<Self> {
        Self::load_with(path, &Limits::default())
    }

    /// [`Fmu::load`] within `limits`: the archive is unpacked by [`archive::unpack`]
    /// (entries that leave the folder, links and archives that expand past the cap are
    /// refused), and modelDescription.xml passes [`archive::check_xml`] before any
    /// parser sees it.
    pub fn load_with(path: impl AsRef<Path>, limits: &Limits) -> Result<Self> {
        let path = path.as_ref().to_path_buf();
        if !path.is_file() {
            return Err(Error::FmuNotFound(path));
        }
        let dir = archive::unpack(&path, limits).map_err(|e| match e {
            // Not a zip at all: the file is no FMU, said as for every unloadable FMU.
            Error::Archive { path, source } => Error::Load {
                path,
                source: fmi::Error::ArchiveStructure(source.to_string()),
            },
            other => other,
        })?;
        // rust-fmi passes the resource directory as a UTF-8 string.
        if dir.path().to_str().is_none() {
            return Err(Error::Io {
                path,
                what: "unzip into a UTF-8 path",
                source: std::io::Error::other(format!(
                    "the temporary directory {} is not valid UTF-8",
                    dir.path().display()
                )),
            });
        }
        let xml = read_model_description(&path, dir.path())?;
        archive::check_xml(&format!("modelDescription.xml in {}", path.display()), &xml)?;
        // Peek first: each standard's parser fails on the other's file without saying so.
        let peek = MinModelDescription::deserialize(&xml).map_err(|e| Error::ModelDescription {
            path: path.clone(),
            detail: e.to_string(),
        })?;
        let version = peek.fmi_version.trim();
        let loaded = if version.starts_with("2.") {
            load_fmi2(&path, dir, &xml)?
        } else if version.starts_with("3.") {
            load_fmi3(&path, dir, &xml)?
        } else {
            return Err(Error::UnsupportedVersion {
                path,
                version: peek.fmi_version,
            });
        };
        let info = mdinfo::parse(&xml).map_err(|detail| Error::ModelDescription {
            path: path.clone(),
            detail,
        })?;
        let by_name = loaded
            .variables
            .iter()
            .enumerate()
            .map(|(i, v)| (v.name.clone(), i))
            .collect();
        Ok(Fmu {
            info,
            path,
            import: loaded.import,
            model_identifier: loaded.model_identifier,
            variables: loaded.variables,
            by_name,
            default_stop: loaded.default_stop,
            default_step: loaded.default_step,
        })
    }

    pub fn path(&self) -> &Path {
        &self.path
    }

    /// What the model description says beyond the variable table.
    pub fn info(&self) -> &MdInfo {
        &self.info
    }

    pub fn fmi_version(&self) -> FmiVersion {
        match self.import {
            Import::Fmi2(_) => FmiVersion::Fmi2,
            Import::Fmi3(_) => FmiVersion::Fmi3,
        }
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

    /// A new Co-Simulation instance playing `role` ("plant", "controller"). FMI 3.0
    /// instances are created without Event Mode, early return or intermediate update.
    pub fn instantiate(&self, role: &str, logging_on: bool) -> Result<Slave<'_>> {
        // PythonFMU 0.7 logs with a NULL category, which rust-fmi 0.8's FMI 2.0 logger
        // callback dereferences (a segfault); PythonFMUs therefore run with logging off.
        let logging_on = if logging_on && self.info.is_python_fmu() {
            eprintln!(
                "cosim-run: warning: {role} {} is a PythonFMU: its log stays off (PythonFMU 0.7 logs with a NULL \
                 category, which rust-fmi 0.8 cannot take)",
                self.model_identifier
            );
            false
        } else {
            logging_on
        };
        let label = format!("{role} {}", self.model_identifier);
        let instance_name = logcap::unique_name(role);
        let fail = |detail: String| {
            logcap::forget(&instance_name);
            Err(Error::Instantiate {
                fmu: label.clone(),
                detail,
            })
        };
        let inst = match &self.import {
            Import::Fmi2(import) => match import.instantiate_cs(&instance_name, false, logging_on) {
                Ok(inst) => Inst::Fmi2(Box::new(inst)),
                Err(e) => return fail(format!("{e} ({})", logcap::last_problem(&instance_name))),
            },
            Import::Fmi3(import) => {
                // The FMI 3.0 logger callback names no instance: attribute by calling thread.
                logcap::calling(&instance_name);
                match import.instantiate_cs(&instance_name, false, logging_on, false, false, &[]) {
                    Ok(inst) => Inst::Fmi3(Box::new(inst)),
                    Err(e) => return fail(format!("{e} ({})", logcap::last_problem(&instance_name))),
                }
            }
        };
        Ok(Slave {
            fmu: self,
            label,
            instance_name,
            inst: Some(inst),
            fatal: std::cell::Cell::new(false),
            experiment: (0.0, None),
            scratch: Vec::new(),
        })
    }
}

fn load_fmi2(path: &Path, dir: tempfile::TempDir, xml: &str) -> Result<Loaded> {
    // The import owns the directory: it lives as long as the Fmu.
    let import = <Fmi2Import as FmiImport>::new(dir, xml).map_err(|e| match e {
        fmi::Error::Schema(e) => Error::ModelDescription {
            path: path.to_path_buf(),
            detail: e.to_string(),
        },
        source => Error::Load {
            path: path.to_path_buf(),
            source,
        },
    })?;
    let md = import.model_description();
    let Some(cs) = md.co_simulation.as_ref() else {
        return Err(Error::NotCoSimulation { path: path.into() });
    };
    let model_identifier = cs.model_identifier.clone();
    let variables = md
        .model_variables
        .variables
        .iter()
        .map(|sv| {
            let ty = match sv.elem {
                ScalarVariableElement::Real(_) => VarType::Real,
                ScalarVariableElement::Integer(_) => VarType::Integer,
                ScalarVariableElement::Boolean(_) => VarType::Boolean,
                ScalarVariableElement::String => VarType::String,
                ScalarVariableElement::Enumeration => VarType::Enumeration,
            };
            Variable {
                name: sv.name.clone(),
                vr: sv.value_reference,
                ty,
                type_name: ty.as_str().to_owned(),
                causality: (&sv.causality).into(),
                variability: sv.variability.unwrap_or_default().into(),
            }
        })
        .collect();
    let de = md.default_experiment.as_ref();
    Ok(Loaded {
        default_stop: de.and_then(|d| d.stop_time),
        default_step: de.and_then(|d| d.step_size),
        import: Import::Fmi2(import),
        model_identifier,
        variables,
    })
}

fn load_fmi3(path: &Path, dir: tempfile::TempDir, xml: &str) -> Result<Loaded> {
    let bad = |detail: String| Error::ModelDescription {
        path: path.to_path_buf(),
        detail,
    };
    let md = md3::parse(xml).map_err(bad)?;
    let Some(model_identifier) = md.co_simulation.clone() else {
        return Err(Error::NotCoSimulation { path: path.into() });
    };
    if md.instantiation_token.contains('\0') || model_identifier.contains('\0') {
        return Err(bad(
            "the instantiationToken or modelIdentifier contains a NUL character".into(),
        ));
    }
    let mut seen = HashMap::new();
    for v in &md.variables {
        if let Some(first) = seen.insert(v.vr, &v.name) {
            return Err(bad(format!(
                "variables '{first}' and '{}' share the value reference {}",
                v.name, v.vr
            )));
        }
    }
    let variables = md
        .variables
        .iter()
        .map(|v| Variable {
            name: v.name.clone(),
            vr: v.vr,
            ty: v.var_type(),
            type_name: if v.array {
                format!("{}[]", v.element)
            } else {
                v.element.to_owned()
            },
            causality: v.causality,
            variability: v.variability,
        })
        .collect();
    let import = Fmi3Import::new(dir, &md3::minimal_xml(&md, &model_identifier)).map_err(|source| Error::Load {
        path: path.to_path_buf(),
        source,
    })?;
    Ok(Loaded {
        import: Import::Fmi3(import),
        model_identifier,
        variables,
        default_stop: md.stop_time,
        default_step: md.step_size,
    })
}

/// The unpacked modelDescription.xml; its size is bounded by the unpacking cap.
fn read_model_description(path: &Path, dir: &Path) -> Result<String> {
    let file = dir.join("modelDescription.xml");
    match std::fs::read(&file) {
        Ok(bytes) => String::from_utf8(bytes).map_err(|e| Error::Xml {
            file: format!("modelDescription.xml in {}", path.display()),
            detail: format!("not UTF-8 (byte {})", e.utf8_error().valid_up_to()),
        }),
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => Err(Error::Load {
            path: path.to_path_buf(),
            source: fmi::Error::ArchiveStructure("no modelDescription.xml at the top of the archive".into()),
        }),
        Err(source) => Err(Error::Io {
            path: path.to_path_buf(),
            what: "read modelDescription.xml",
            source,
        }),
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
    /// Parses `text` as a start value of `v`.
    pub fn parse(v: &Variable, text: &str) -> Result<Value> {
        let bad = || Error::BadValue {
            name: v.name.clone(),
            ty: v.type_name.clone(),
            value: text.to_owned(),
        };
        let t = text.trim();
        match v.ty {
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
            VarType::Other => Err(Error::UnsupportedType {
                name: v.name.clone(),
                ty: v.type_name.clone(),
                what: "set",
            }),
        }
    }
}

/// Boxed: each carries its library's whole function table.
enum Inst {
    Fmi2(Box<Instance2>),
    Fmi3(Box<Instance3>),
}

/// A live instance. Dropping it frees the instance (fmi2FreeInstance / fmi3FreeInstance),
/// unless a call returned Fatal: then the standard allows no further call, FreeInstance
/// included (a PythonFMU controller was seen to crash the process in it), so the instance
/// is left to the end of the process.
pub struct Slave<'f> {
    fmu: &'f Fmu,
    label: String,
    instance_name: String,
    /// `None` only while a fatally failed instance is being dropped.
    inst: Option<Inst>,
    fatal: std::cell::Cell<bool>,
    /// (start, stop) of [`Slave::setup_experiment`], for fmi3EnterInitializationMode.
    experiment: (f64, Option<f64>),
    /// FMI 2.0 Booleans are C ints: the conversion buffer, sized once.
    scratch: Vec<i32>,
}

impl Drop for Slave<'_> {
    fn drop(&mut self) {
        logcap::forget(&self.instance_name);
        if self.fatal.get() {
            std::mem::forget(self.inst.take());
        }
    }
}

/// The status of one FMI call, from either standard, as the runner judges it; a failure
/// says whether it was Fatal.
enum Outcome {
    Ok,
    Failed(String, bool),
}

impl From<std::result::Result<Fmi2Res, Fmi2Error>> for Outcome {
    fn from(r: std::result::Result<Fmi2Res, Fmi2Error>) -> Self {
        match r {
            Ok(Fmi2Res::OK) | Ok(Fmi2Res::Warning) => Outcome::Ok,
            // Asynchronous stepping is never requested, so Pending is a protocol error.
            Ok(Fmi2Res::Pending) => Outcome::Failed("Pending (asynchronous DoStep is not supported)".to_owned(), false),
            Err(e) => {
                let fatal = matches!(e, Fmi2Error::Fatal);
                Outcome::Failed(e.to_string(), fatal)
            }
        }
    }
}

impl From<std::result::Result<(), Fmi2Error>> for Outcome {
    fn from(r: std::result::Result<(), Fmi2Error>) -> Self {
        r.map(|()| Fmi2Res::OK).into()
    }
}

impl From<std::result::Result<Fmi3Res, Fmi3Error>> for Outcome {
    fn from(r: std::result::Result<Fmi3Res, Fmi3Error>) -> Self {
        match r {
            Ok(Fmi3Res::OK) | Ok(Fmi3Res::Warning) => Outcome::Ok,
            Err(e) => {
                let fatal = matches!(e, Fmi3Error::Fatal);
                Outcome::Failed(e.to_string(), fatal)
            }
        }
    }
}

impl From<std::result::Result<(), Fmi3Error>> for Outcome {
    fn from(r: std::result::Result<(), Fmi3Error>) -> Self {
        r.map(|()| Fmi3Res::OK).into()
    }
}

/// `$call` is the FMI 2.0 or FMI 3.0 function name, chosen by the instance's standard.
macro_rules! call {
    ($self:ident, $names:expr, $time:expr, |$i2:ident| $e2:expr, |$i3:ident| $e3:expr) => {{
        let names: [&'static str; 2] = $names;
        // After Fatal no call may be made (a field borrow, so the arms can read the name).
        match if $self.fatal.get() { None } else { $self.inst.as_mut() } {
            Some(Inst::Fmi2($i2)) => {
                let outcome: Outcome = $e2.into();
                $self.check(names[0], $time, outcome)
            }
            Some(Inst::Fmi3($i3)) => {
                logcap::calling(&$self.instance_name);
                let outcome: Outcome = $e3.into();
                $self.check(names[1], $time, outcome)
            }
            None => Err($self.released(names[0])),
        }
    }};
}

impl<'f> Slave<'f> {
    pub fn fmu(&self) -> &'f Fmu {
        self.fmu
    }

    /// "role modelIdentifier", used in messages.
    pub fn label(&self) -> &str {
        &self.label
    }

    fn check(&self, call: &'static str, time: Option<f64>, outcome: Outcome) -> Result<()> {
        match outcome {
            Outcome::Ok => Ok(()),
            Outcome::Failed(status, fatal) => {
                if fatal {
                    self.fatal.set(true);
                }
                Err(self.failure(call, time, status))
            }
        }
    }

    fn released(&self, call: &'static str) -> Error {
        self.failure(call, None, "no call after Fatal".to_owned())
    }

    fn failure(&self, call: &'static str, time: Option<f64>, status: String) -> Error {
        Error::Fmi {
            fmu: self.label.clone(),
            call,
            status,
            time,
            detail: logcap::last_problem(&self.instance_name),
        }
    }

    /// FMI 2.0: fmi2SetupExperiment (no tolerance). FMI 3.0 has no such call: the
    /// experiment is passed on by [`Slave::enter_initialization_mode`].
    pub fn setup_experiment(&mut self, start: f64, stop: Option<f64>) -> Result<()> {
        self.experiment = (start, stop);
        match if self.fatal.get() { None } else { self.inst.as_mut() } {
            Some(Inst::Fmi2(i)) => {
                let outcome = i.setup_experiment(None, start, stop).into();
                self.check("fmi2SetupExperiment", None, outcome)
            }
            Some(Inst::Fmi3(_)) => Ok(()),
            None => Err(self.released("fmi2SetupExperiment")),
        }
    }

    /// fmi2EnterInitializationMode, or fmi3EnterInitializationMode(no tolerance, start,
    /// stop) with the experiment of [`Slave::setup_experiment`].
    pub fn enter_initialization_mode(&mut self) -> Result<()> {
        let (start, stop) = self.experiment;
        call!(
            self,
            ["fmi2EnterInitializationMode", "fmi3EnterInitializationMode"],
            None,
            |i| i.enter_initialization_mode(),
            |i| i.enter_initialization_mode(None, start, stop)
        )
    }

    /// Leaves Initialization Mode; an FMI 3.0 instance without Event Mode is then in
    /// Step Mode (fmi3EnterStepMode is never called).
    pub fn exit_initialization_mode(&mut self) -> Result<()> {
        call!(
            self,
            ["fmi2ExitInitializationMode", "fmi3ExitInitializationMode"],
            None,
            |i| i.exit_initialization_mode(),
            |i| i.exit_initialization_mode()
        )
    }

    pub fn terminate(&mut self) -> Result<()> {
        call!(self, ["fmi2Terminate", "fmi3Terminate"], None, |i| i.terminate(), |i| i
            .terminate())
    }

    /// Sets one variable (used for start values, not in the stepping loop).
    pub fn set_value(&mut self, vr: u32, value: &Value) -> Result<()> {
        let vrs = [vr];
        match value {
            Value::Real(x) => call!(
                self,
                ["fmi2SetReal", "fmi3SetFloat64"],
                None,
                |i| i.set_real(&vrs, &[*x]),
                |i| i.set_float64(&vrs, &[*x])
            ),
            Value::Integer(n) => call!(
                self,
                ["fmi2SetInteger", "fmi3SetInt32"],
                None,
                |i| i.set_integer(&vrs, &[*n]),
                |i| i.set_int32(&vrs, &[*n])
            ),
            Value::Boolean(b) => call!(
                self,
                ["fmi2SetBoolean", "fmi3SetBoolean"],
                None,
                |i| i.set_boolean(&vrs, &[i32::from(*b)]),
                |i| i.set_boolean(&vrs, &[*b])
            ),
            Value::String(s) => {
                // Value::parse rejects interior NULs, so this cannot fail; map it anyway.
                let c = CString::new(s.as_str()).map_err(|_| Error::BadValue {
                    name: format!("value reference {vr}"),
                    ty: "String".into(),
                    value: s.clone(),
                })?;
                let values = [c];
                call!(
                    self,
                    ["fmi2SetString", "fmi3SetString"],
                    None,
                    |i| i.set_string(&vrs, &values),
                    |i| i.set_string(&vrs, &values)
                )
            }
        }
    }

    /// One communication step from `t` to `t + h`. An FMI 3.0 FMU that asks to
    /// terminate or returns early (never allowed here) ends the run with an error.
    pub fn do_step(&mut self, t: f64, h: f64) -> Result<()> {
        match if self.fatal.get() { None } else { self.inst.as_mut() } {
            None => Err(self.released("fmi2DoStep")),
            Some(Inst::Fmi2(i)) => {
                let outcome = i.do_step(t, h, true).into();
                self.check("fmi2DoStep", Some(t), outcome)
            }
            Some(Inst::Fmi3(i)) => {
                logcap::calling(&self.instance_name);
                let (mut event_needed, mut terminate, mut early, mut last) = (false, false, false, t);
                let outcome = i
                    .do_step(t, h, true, &mut event_needed, &mut terminate, &mut early, &mut last)
                    .into();
                self.check("fmi3DoStep", Some(t), outcome)?;
                // eventHandlingNeeded has no meaning without Event Mode (eventModeUsed = false).
                if terminate {
                    return Err(self.failure("fmi3DoStep", Some(t), "OK with terminateSimulation = true".into()));
                }
                if early {
                    return Err(self.failure(
                        "fmi3DoStep",
                        Some(t),
                        format!("an early return at t = {last} s although earlyReturnAllowed = false"),
                    ));
                }
                Ok(())
            }
        }
    }

    /// Reads every value of `port` (one call per value family).
    pub fn get(&mut self, port: &mut Port, time: f64) -> Result<()> {
        let t = Some(time);
        if !port.real_vr.is_empty() {
            call!(
                self,
                ["fmi2GetReal", "fmi3GetFloat64"],
                t,
                |i| i.get_real(&port.real_vr, &mut port.real),
                |i| i.get_float64(&port.real_vr, &mut port.real)
            )?;
        }
        if !port.int_vr.is_empty() {
            call!(
                self,
                ["fmi2GetInteger", "fmi3GetInt32"],
                t,
                |i| i.get_integer(&port.int_vr, &mut port.int),
                |i| i.get_int32(&port.int_vr, &mut port.int)
            )?;
        }
        if !port.bool_vr.is_empty() {
            let scratch = &mut self.scratch;
            scratch.resize(port.boolean.len(), 0);
            call!(
                self,
                ["fmi2GetBoolean", "fmi3GetBoolean"],
                t,
                |i| i.get_boolean(&port.bool_vr, scratch),
                |i| i.get_boolean(&port.bool_vr, &mut port.boolean)
            )?;
            if let Some(Inst::Fmi2(_)) = self.inst {
                for (b, &c) in port.boolean.iter_mut().zip(&self.scratch) {
                    *b = c != 0;
                }
            }
        }
        Ok(())
    }

    /// Writes every value of `port` (one call per value family).
    pub fn set(&mut self, port: &Port, time: f64) -> Result<()> {
        let t = Some(time);
        if !port.real_vr.is_empty() {
            call!(
                self,
                ["fmi2SetReal", "fmi3SetFloat64"],
                t,
                |i| i.set_real(&port.real_vr, &port.real),
                |i| i.set_float64(&port.real_vr, &port.real)
            )?;
        }
        if !port.int_vr.is_empty() {
            call!(
                self,
                ["fmi2SetInteger", "fmi3SetInt32"],
                t,
                |i| i.set_integer(&port.int_vr, &port.int),
                |i| i.set_int32(&port.int_vr, &port.int)
            )?;
        }
        if !port.bool_vr.is_empty() {
            if let Some(Inst::Fmi2(_)) = self.inst {
                self.scratch.clear();
                self.scratch.extend(port.boolean.iter().map(|&b| i32::from(b)));
            }
            let scratch = &self.scratch;
            call!(
                self,
                ["fmi2SetBoolean", "fmi3SetBoolean"],
                t,
                |i| i.set_boolean(&port.bool_vr, scratch),
                |i| i.set_boolean(&port.bool_vr, &port.boolean)
            )?;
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
    boolean: Vec<bool>,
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
                self.boolean.push(false);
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
            Kind::Boolean => f64::from(u8::from(self.boolean[slot.index])),
        }
    }

    /// Sets the value at `slot` (used by benchmarks to hold inputs constant).
    pub fn set_value(&mut self, slot: Slot, x: f64) {
        match slot.kind {
            Kind::Real => self.real[slot.index] = x,
            // Only ever fed values read from an Integer or Boolean port, so exact.
            Kind::Integer => self.int[slot.index] = x as i32,
            Kind::Boolean => self.boolean[slot.index] = x != 0.0,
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
