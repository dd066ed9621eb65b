//! A loaded FMU (its unpacked archive, model description and the 34 FMI 2.0 CS entry
//! points bound with the header-exact types of fmi-sys) and [`Instance`], a master-side
//! handle that owns an `fmi2Component` and the log sink its logger writes to.

use crate::locate::{self, CONTROLLER, PLANT};
use crate::logger::{callback_functions, Callbacks, LogRecord, LogSink};
use crate::md::{Kind, ModelDescription};
use crate::status::Status;
use fmi_sys::fmi2 as h;
use fmi_sys::fmi2::Fmi2Binding;
use std::ffi::CString;
use std::path::{Path, PathBuf};
use std::ptr;
use std::sync::OnceLock;

/// The communication step of the tests, s.
pub const STEP: f64 = 1e-3;

pub struct Fmu {
    pub model_identifier: &'static str,
    /// The unpacked archive.
    pub dir: PathBuf,
    pub md: ModelDescription,
    pub api: Fmi2Binding,
}

/// The names of the 34 functions of FMI 2.0 Co-Simulation.
pub const CO_SIMULATION_FUNCTIONS: [&str; 34] = [
    "fmi2GetTypesPlatform",
    "fmi2GetVersion",
    "fmi2SetDebugLogging",
    "fmi2Instantiate",
    "fmi2FreeInstance",
    "fmi2SetupExperiment",
    "fmi2EnterInitializationMode",
    "fmi2ExitInitializationMode",
    "fmi2Terminate",
    "fmi2Reset",
    "fmi2GetReal",
    "fmi2GetInteger",
    "fmi2GetBoolean",
    "fmi2GetString",
    "fmi2SetReal",
    "fmi2SetInteger",
    "fmi2SetBoolean",
    "fmi2SetString",
    "fmi2GetFMUstate",
    "fmi2SetFMUstate",
    "fmi2FreeFMUstate",
    "fmi2SerializedFMUstateSize",
    "fmi2SerializeFMUstate",
    "fmi2DeSerializeFMUstate",
    "fmi2GetDirectionalDerivative",
    "fmi2SetRealInputDerivatives",
    "fmi2GetRealOutputDerivatives",
    "fmi2DoStep",
    "fmi2CancelStep",
    "fmi2GetStatus",
    "fmi2GetRealStatus",
    "fmi2GetIntegerStatus",
    "fmi2GetBooleanStatus",
    "fmi2GetStringStatus",
];

/// The names of the CS functions the binding could not resolve.
fn missing_functions(b: &Fmi2Binding) -> Vec<&'static str> {
    let present = [
        b.fmi2GetTypesPlatform.is_ok(),
        b.fmi2GetVersion.is_ok(),
        b.fmi2SetDebugLogging.is_ok(),
        b.fmi2Instantiate.is_ok(),
        b.fmi2FreeInstance.is_ok(),
        b.fmi2SetupExperiment.is_ok(),
        b.fmi2EnterInitializationMode.is_ok(),
        b.fmi2ExitInitializationMode.is_ok(),
        b.fmi2Terminate.is_ok(),
        b.fmi2Reset.is_ok(),
        b.fmi2GetReal.is_ok(),
        b.fmi2GetInteger.is_ok(),
        b.fmi2GetBoolean.is_ok(),
        b.fmi2GetString.is_ok(),
        b.fmi2SetReal.is_ok(),
        b.fmi2SetInteger.is_ok(),
        b.fmi2SetBoolean.is_ok(),
        b.fmi2SetString.is_ok(),
        b.fmi2GetFMUstate.is_ok(),
        b.fmi2SetFMUstate.is_ok(),
        b.fmi2FreeFMUstate.is_ok(),
        b.fmi2SerializedFMUstateSize.is_ok(),
        b.fmi2SerializeFMUstate.is_ok(),
        b.fmi2DeSerializeFMUstate.is_ok(),
        b.fmi2GetDirectionalDerivative.is_ok(),
        b.fmi2SetRealInputDerivatives.is_ok(),
        b.fmi2GetRealOutputDerivatives.is_ok(),
        b.fmi2DoStep.is_ok(),
        b.fmi2CancelStep.is_ok(),
        b.fmi2GetStatus.is_ok(),
        b.fmi2GetRealStatus.is_ok(),
        b.fmi2GetIntegerStatus.is_ok(),
        b.fmi2GetBooleanStatus.is_ok(),
        b.fmi2GetStringStatus.is_ok(),
    ];
    CO_SIMULATION_FUNCTIONS
        .iter()
        .zip(present)
        .filter(|(_, ok)| !ok)
        .map(|(name, _)| *name)
        .collect()
}

impl Fmu {
    fn load(model_identifier: &'static str) -> Result<Fmu, String> {
        let archive = locate::packaged_fmu(model_identifier)?;
        let dir = locate::unpack(&archive, model_identifier)?;
        let xml_path = dir.join("modelDescription.xml");
        let xml = std::fs::read_to_string(&xml_path).map_err(|e| format!("{}: {e}", xml_path.display()))?;
        let md = ModelDescription::parse(&xml).map_err(|e| format!("{}: {e}", xml_path.display()))?;
        if md.model_identifier != model_identifier {
            return Err(format!(
                "{}: modelIdentifier is {}, expected {model_identifier}",
                archive.display(),
                md.model_identifier
            ));
        }
        let library = dir
            .join("binaries")
            .join("linux64")
            .join(format!("{model_identifier}.so"));
        // SAFETY: loading runs the library's initialisers; ours are Rust cdylibs built by this
        // workspace, whose initialisers are the standard runtime's. RTLD_NOW resolves every
        // symbol up front, so a missing dependency fails here and not in the middle of a test.
        let opened = unsafe {
            libloading::os::unix::Library::open(
                Some(&library),
                libloading::os::unix::RTLD_NOW | libloading::os::unix::RTLD_LOCAL,
            )
        }
        .map_err(|e| format!("dlopen {}: {e}", library.display()))?;
        // SAFETY: the symbols are looked up by their FMI names and typed with the fmi-sys
        // bindings generated from the FMI 2.0 headers, which the FMUs implement.
        let api = unsafe { Fmi2Binding::from_library(libloading::Library::from(opened)) }
            .map_err(|e| format!("bind {}: {e}", library.display()))?;
        let missing = missing_functions(&api);
        if !missing.is_empty() {
            return Err(format!("{} does not export {}", library.display(), missing.join(", ")));
        }
        Ok(Fmu {
            model_identifier,
            dir,
            md,
            api,
        })
    }

    pub fn guid(&self) -> &str {
        &self.md.guid
    }

    pub fn resources_dir(&self) -> PathBuf {
        self.dir.join("resources")
    }

    /// `file:///…/resources` with the path percent-encoded, as fmpy passes it.
    pub fn resources_uri(&self) -> String {
        file_uri(&self.resources_dir(), 3)
    }

    pub fn is_plant(&self) -> bool {
        self.model_identifier == PLANT
    }

    /// Default instantiation options: capturing logger, loggingOn, the packaged GUID and
    /// resources.
    pub fn options(&self, name: &str) -> InstantiateOptions {
        InstantiateOptions {
            name: Some(name.to_string()),
            fmu_type: h::fmi2Type_fmi2CoSimulation,
            guid: Some(self.md.guid.clone()),
            resource_location: Some(self.resources_uri()),
            callbacks: Callbacks::Capture,
            visible: false,
            logging_on: true,
        }
    }

    /// `fmi2Instantiate` with `options`; the logger writes into `sink`, which must outlive
    /// the returned component.
    pub fn instantiate_raw(&self, options: &InstantiateOptions, sink: &LogSink) -> h::fmi2Component {
        let text = |s: &Option<String>| {
            s.as_ref()
                .map(|s| CString::new(s.as_str()).expect("no NUL in test strings"))
        };
        let name = text(&options.name);
        let guid = text(&options.guid);
        let resources = text(&options.resource_location);
        let as_ptr = |s: &Option<CString>| s.as_ref().map_or(ptr::null(), |s| s.as_ptr());
        let functions = callback_functions(sink, options.callbacks == Callbacks::Capture);
        let functions_ptr = if options.callbacks == Callbacks::NullFunctions {
            ptr::null()
        } else {
            &functions as *const h::fmi2CallbackFunctions
        };
        // SAFETY: every pointer is NULL or valid for the call; the FMU copies what it keeps.
        unsafe {
            self.api.fmi2Instantiate(
                as_ptr(&name),
                options.fmu_type,
                as_ptr(&guid),
                as_ptr(&resources),
                functions_ptr,
                options.visible as h::fmi2Boolean,
                options.logging_on as h::fmi2Boolean,
            )
        }
    }

    /// Instantiates with [`Fmu::options`]; panics (with the FMU's log) on NULL.
    pub fn instantiate(&'static self, name: &str) -> Instance {
        self.instantiate_with(&self.options(name))
            .unwrap_or_else(|log| panic!("{}: fmi2Instantiate returned NULL: {log:#?}", self.model_identifier))
    }

    /// Instantiates with `options`; the log of a failed instantiation as the error.
    pub fn instantiate_with(&'static self, options: &InstantiateOptions) -> Result<Instance, Vec<LogRecord>> {
        let log = LogSink::new();
        let c = self.instantiate_raw(options, &log);
        if c.is_null() {
            return Err(log.records());
        }
        Ok(Instance {
            fmu: self,
            c,
            log,
            name: options.name.clone().unwrap_or_default(),
            time: 0.0,
            snapshot: None,
        })
    }
}

/// `file:` + `slashes` slashes + the percent-encoded absolute `path` (without its leading
/// slash). 3 is the canonical form, 1 and 4 are what some masters send.
pub fn file_uri(path: &Path, slashes: usize) -> String {
    let text = path.to_string_lossy();
    let mut encoded = String::new();
    for b in text.trim_start_matches('/').bytes() {
        match b {
            b'A'..=b'Z' | b'a'..=b'z' | b'0'..=b'9' | b'-' | b'.' | b'_' | b'~' | b'/' => encoded.push(b as char),
            _ => encoded.push_str(&format!("%{b:02X}")),
        }
    }
    format!("file:{}{encoded}", "/".repeat(slashes))
}

static PLANT_FMU: OnceLock<Fmu> = OnceLock::new();
static CONTROLLER_FMU: OnceLock<Fmu> = OnceLock::new();

fn loaded(cell: &'static OnceLock<Fmu>, id: &'static str) -> &'static Fmu {
    // The library stays loaded for the whole process: unloading a Rust cdylib that has
    // registered thread-local destructors is not safe.
    cell.get_or_init(|| Fmu::load(id).unwrap_or_else(|e| panic!("cannot load {id}: {e}")))
}

/// The plant FMU, `HeavyVehicle7Dof`.
pub fn plant() -> &'static Fmu {
    loaded(&PLANT_FMU, PLANT)
}

/// The controller FMU, `CfabcController`.
pub fn controller() -> &'static Fmu {
    loaded(&CONTROLLER_FMU, CONTROLLER)
}

pub fn both() -> [&'static Fmu; 2] {
    [plant(), controller()]
}

#[derive(Debug, Clone)]
pub struct InstantiateOptions {
    pub name: Option<String>,
    pub fmu_type: h::fmi2Type,
    pub guid: Option<String>,
    pub resource_location: Option<String>,
    pub callbacks: Callbacks,
    pub visible: bool,
    pub logging_on: bool,
}

/// The FMI 2.0 Co-Simulation states a master can bring an instance into (StartAndEnd is
/// "no instance"; StepInProgress, StepFailed and StepCanceled never occur with
/// synchronous steps that either succeed or fail with Error).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum State {
    Instantiated,
    InitializationMode,
    StepComplete,
    Terminated,
    Error,
}

impl State {
    pub const REACHABLE: [State; 5] = [
        State::Instantiated,
        State::InitializationMode,
        State::StepComplete,
        State::Terminated,
        State::Error,
    ];

    /// Whether the getters may be called (FMI 2.0 state table).
    pub fn allows_get(self) -> bool {
        self != State::Instantiated
    }
}

/// A master-side instance: the component, the sink its logger writes to, and the
/// communication time the master keeps. Frees the component on drop.
pub struct Instance {
    pub fmu: &'static Fmu,
    c: h::fmi2Component,
    /// Boxed so that its address, the componentEnvironment, stays put; dropped after the
    /// component is freed.
    log: Box<LogSink>,
    pub name: String,
    /// The master's current communication point.
    pub time: f64,
    /// An FMU state taken in StepComplete by [`Instance::drive_to`] before it moved on.
    snapshot: Option<h::fmi2FMUstate>,
}

// SAFETY: the FMUs declare canBeInstantiatedOnlyOncePerProcess="false" and keep no global
// mutable state, so an instance may be used from any thread; `Instance` is not `Sync`, so
// it is used by one thread at a time, which is all FMI 2.0 requires. The log sink is a
// Mutex.
unsafe impl Send for Instance {}

fn expect_ok(status: Status, what: &str, inst: &Instance) {
    assert_eq!(
        status,
        Status::OK,
        "{} `{}`: {what} failed; log: {:#?}",
        inst.fmu.model_identifier,
        inst.name,
        inst.log.records()
    );
}

impl Instance {
    pub fn c(&self) -> h::fmi2Component {
        self.c
    }

    pub fn api(&self) -> &'static Fmi2Binding {
        &self.fmu.api
    }

    pub fn md(&self) -> &'static ModelDescription {
        &self.fmu.md
    }

    pub fn log(&self) -> &LogSink {
        &self.log
    }

    pub fn set_debug_logging(&self, on: bool, categories: &[&str]) -> Status {
        let owned: Vec<CString> = categories
            .iter()
            .map(|c| CString::new(*c).expect("no NUL in categories"))
            .collect();
        let pointers: Vec<h::fmi2String> = owned.iter().map(|c| c.as_ptr()).collect();
        // SAFETY: `pointers` holds `categories.len()` valid strings for the call.
        Status(unsafe {
            self.api()
                .fmi2SetDebugLogging(self.c, on as h::fmi2Boolean, pointers.len(), pointers.as_ptr())
        })
    }

    pub fn setup_experiment(&mut self, start: f64, stop: Option<f64>) -> Status {
        // SAFETY: a live component and plain values.
        let status = Status(unsafe {
            self.api().fmi2SetupExperiment(
                self.c,
                h::fmi2False as h::fmi2Boolean,
                0.0,
                start,
                stop.is_some() as h::fmi2Boolean,
                stop.unwrap_or(0.0),
            )
        });
        if status == Status::OK {
            self.time = start;
        }
        status
    }

    pub fn enter_initialization_mode(&self) -> Status {
        // SAFETY: a live component.
        Status(unsafe { self.api().fmi2EnterInitializationMode(self.c) })
    }

    pub fn exit_initialization_mode(&self) -> Status {
        // SAFETY: a live component.
        Status(unsafe { self.api().fmi2ExitInitializationMode(self.c) })
    }

    pub fn terminate(&self) -> Status {
        // SAFETY: a live component.
        Status(unsafe { self.api().fmi2Terminate(self.c) })
    }

    pub fn reset(&mut self) -> Status {
        // SAFETY: a live component.
        let status = Status(unsafe { self.api().fmi2Reset(self.c) });
        if status == Status::OK {
            self.time = 0.0;
        }
        status
    }

    /// `fmi2DoStep` from the master's current time; the time advances on OK.
    pub fn do_step(&mut self, h: f64) -> Status {
        let status = self.do_step_at(self.time, h);
        if status == Status::OK {
            self.time += h;
        }
        status
    }

    /// `fmi2DoStep` from `t`, whatever the master's time.
    pub fn do_step_at(&self, t: f64, h: f64) -> Status {
        // SAFETY: a live component and plain values.
        Status(unsafe { self.api().fmi2DoStep(self.c, t, h, h::fmi2True as h::fmi2Boolean) })
    }

    pub fn get_real(&self, vrs: &[u32]) -> (Status, Vec<f64>) {
        let mut values = vec![f64::NAN; vrs.len()];
        // SAFETY: both arrays hold vrs.len() elements.
        let s = unsafe {
            self.api()
                .fmi2GetReal(self.c, vrs.as_ptr(), vrs.len(), values.as_mut_ptr())
        };
        (Status(s), values)
    }

    pub fn get_integer(&self, vrs: &[u32]) -> (Status, Vec<i32>) {
        let mut values = vec![i32::MIN; vrs.len()];
        // SAFETY: both arrays hold vrs.len() elements.
        let s = unsafe {
            self.api()
                .fmi2GetInteger(self.c, vrs.as_ptr(), vrs.len(), values.as_mut_ptr())
        };
        (Status(s), values)
    }

    pub fn get_boolean(&self, vrs: &[u32]) -> (Status, Vec<i32>) {
        let mut values = vec![-7; vrs.len()];
        // SAFETY: both arrays hold vrs.len() elements.
        let s = unsafe {
            self.api()
                .fmi2GetBoolean(self.c, vrs.as_ptr(), vrs.len(), values.as_mut_ptr())
        };
        (Status(s), values)
    }

    pub fn set_real(&self, vrs: &[u32], values: &[f64]) -> Status {
        assert_eq!(vrs.len(), values.len());
        // SAFETY: both arrays hold vrs.len() elements.
        Status(unsafe { self.api().fmi2SetReal(self.c, vrs.as_ptr(), vrs.len(), values.as_ptr()) })
    }

    pub fn set_integer(&self, vrs: &[u32], values: &[i32]) -> Status {
        assert_eq!(vrs.len(), values.len());
        // SAFETY: both arrays hold vrs.len() elements.
        Status(unsafe {
            self.api()
                .fmi2SetInteger(self.c, vrs.as_ptr(), vrs.len(), values.as_ptr())
        })
    }

    pub fn set_boolean(&self, vrs: &[u32], values: &[i32]) -> Status {
        assert_eq!(vrs.len(), values.len());
        // SAFETY: both arrays hold vrs.len() elements.
        Status(unsafe {
            self.api()
                .fmi2SetBoolean(self.c, vrs.as_ptr(), vrs.len(), values.as_ptr())
        })
    }

    pub fn real(&self, name: &str) -> (Status, f64) {
        let (s, v) = self.get_real(&[self.md().vr(name)]);
        (s, v[0])
    }

    pub fn set_real_by_name(&self, name: &str, value: f64) -> Status {
        self.set_real(&[self.md().vr(name)], &[value])
    }

    pub fn set_integer_by_name(&self, name: &str, value: i32) -> Status {
        self.set_integer(&[self.md().vr(name)], &[value])
    }

    pub fn get_fmu_state(&self) -> (Status, h::fmi2FMUstate) {
        let mut state: h::fmi2FMUstate = ptr::null_mut();
        // SAFETY: `state` is a writable slot holding NULL.
        let s = unsafe { self.api().fmi2GetFMUstate(self.c, &mut state) };
        (Status(s), state)
    }

    /// `fmi2GetFMUstate` into an existing state, which the FMU overwrites.
    pub fn update_fmu_state(&self, state: &mut h::fmi2FMUstate) -> Status {
        // SAFETY: `state` is a writable slot holding a state of this instance.
        Status(unsafe { self.api().fmi2GetFMUstate(self.c, state) })
    }

    // An fmi2FMUstate is an opaque handle: our FMUs look it up in their own table and
    // refuse an unknown one without dereferencing it, which the misuse tests rely on.
    #[allow(clippy::not_unsafe_ptr_arg_deref)]
    pub fn set_fmu_state(&self, state: h::fmi2FMUstate) -> Status {
        // SAFETY: the FMU only uses `state` as a key it handed out (never dereferences a
        // pointer it does not know).
        Status(unsafe { self.api().fmi2SetFMUstate(self.c, state) })
    }

    pub fn free_fmu_state(&self, state: &mut h::fmi2FMUstate) -> Status {
        // SAFETY: `state` is a writable slot.
        Status(unsafe { self.api().fmi2FreeFMUstate(self.c, state) })
    }

    // An fmi2FMUstate is an opaque handle: our FMUs look it up in their own table and
    // refuse an unknown one without dereferencing it, which the misuse tests rely on.
    #[allow(clippy::not_unsafe_ptr_arg_deref)]
    pub fn serialize_fmu_state(&self, state: h::fmi2FMUstate) -> (Status, Vec<u8>) {
        let mut size = 0usize;
        // SAFETY: `size` is a writable slot.
        let s = Status(unsafe { self.api().fmi2SerializedFMUstateSize(self.c, state, &mut size) });
        if s != Status::OK {
            return (s, Vec::new());
        }
        let mut bytes = vec![0u8; size];
        // SAFETY: `bytes` holds `size` writable bytes.
        let s = Status(unsafe {
            self.api()
                .fmi2SerializeFMUstate(self.c, state, bytes.as_mut_ptr() as *mut h::fmi2Byte, size)
        });
        (s, bytes)
    }

    pub fn deserialize_fmu_state(&self, bytes: &[u8]) -> (Status, h::fmi2FMUstate) {
        let mut state: h::fmi2FMUstate = ptr::null_mut();
        // SAFETY: `bytes` holds bytes.len() readable bytes; `state` is a writable slot.
        let s = unsafe {
            self.api()
                .fmi2DeSerializeFMUstate(self.c, bytes.as_ptr() as *const h::fmi2Byte, bytes.len(), &mut state)
        };
        (Status(s), state)
    }

    pub fn get_status(&self, kind: h::fmi2StatusKind) -> (Status, Status) {
        let mut value = h::fmi2Status_fmi2Pending;
        // SAFETY: `value` is a writable slot.
        let s = unsafe { self.api().fmi2GetStatus(self.c, kind, &mut value) };
        (Status(s), Status(value))
    }

    pub fn get_real_status(&self, kind: h::fmi2StatusKind) -> (Status, f64) {
        let mut value = f64::NAN;
        // SAFETY: `value` is a writable slot.
        let s = unsafe { self.api().fmi2GetRealStatus(self.c, kind, &mut value) };
        (Status(s), value)
    }

    pub fn get_boolean_status(&self, kind: h::fmi2StatusKind) -> (Status, h::fmi2Boolean) {
        let mut value = -1;
        // SAFETY: `value` is a writable slot.
        let s = unsafe { self.api().fmi2GetBooleanStatus(self.c, kind, &mut value) };
        (Status(s), value)
    }

    /// An FMU state of this instance: a fresh one if the current state allows it, else the
    /// one [`Instance::drive_to`] took in StepComplete.
    pub fn some_fmu_state(&self) -> h::fmi2FMUstate {
        let mark = self.log.len();
        let (s, state) = self.get_fmu_state();
        if s == Status::OK {
            return state;
        }
        self.log.truncate(mark);
        self.snapshot.unwrap_or(ptr::null_mut())
    }

    /// Brings a freshly instantiated instance into `target` through the normal call
    /// sequence: SetupExperiment(0, no stop time), Enter/ExitInitializationMode, three
    /// steps of [`STEP`]; then Terminate, or, for the Error state, a step of 1e9 s, which
    /// the models refuse (more than 1e7 solver steps) with fmi2Error (should that ever
    /// leave the instance in StepComplete: a step with every input at 1e300, a numerical
    /// blow-up). Panics if the state is not reached.
    pub fn drive_to(&mut self, target: State) {
        if target == State::Instantiated {
            return;
        }
        expect_ok(self.setup_experiment(0.0, None), "fmi2SetupExperiment", self);
        expect_ok(self.enter_initialization_mode(), "fmi2EnterInitializationMode", self);
        if target == State::InitializationMode {
            return;
        }
        expect_ok(self.exit_initialization_mode(), "fmi2ExitInitializationMode", self);
        for _ in 0..3 {
            expect_ok(self.do_step(STEP), "fmi2DoStep", self);
        }
        if target == State::StepComplete {
            return;
        }
        let (s, snapshot) = self.get_fmu_state();
        expect_ok(s, "fmi2GetFMUstate", self);
        self.snapshot = Some(snapshot);
        match target {
            State::Terminated => expect_ok(self.terminate(), "fmi2Terminate", self),
            _ => {
                let mark = self.log.len();
                let status = self.do_step(1e9);
                if status == Status::OK || self.probe_state() != Some(State::Error) {
                    // Second route: a numerical blow-up from absurd inputs.
                    let inputs: Vec<u32> = self
                        .md()
                        .of_kind(Kind::Real)
                        .filter(|v| v.is_input())
                        .map(|v| v.value_reference)
                        .collect();
                    self.set_real(&inputs, &vec![1e300; inputs.len()]);
                    self.do_step(STEP);
                }
                self.log.truncate(mark);
            }
        }
        let probed = self.probe_state();
        assert_eq!(
            probed,
            Some(target),
            "{}: could not drive the instance into {target:?}",
            self.fmu.model_identifier
        );
    }

    /// Infers the state from three calls that change nothing (FMI 2.0 state table, and
    /// refused calls leave the state unchanged): GetReal and SetReal with nvr = 0, and
    /// GetStatus(fmi2DoStepStatus). Their log lines are discarded.
    ///
    /// | state              | GetReal | SetReal | GetStatus |
    /// |--------------------|---------|---------|-----------|
    /// | Instantiated       | Error   | OK      | Error     |
    /// | InitializationMode | OK      | OK      | Error     |
    /// | StepComplete       | OK      | OK      | OK        |
    /// | Terminated         | OK      | Error   | OK        |
    /// | Error              | OK      | Error   | Error     |
    pub fn probe_state(&self) -> Option<State> {
        let mark = self.log.len();
        let vr = [0u32; 1];
        let mut value = [0.0f64; 1];
        // SAFETY: valid arrays (unused with nvr = 0) and a live component.
        let get = unsafe { self.api().fmi2GetReal(self.c, vr.as_ptr(), 0, value.as_mut_ptr()) };
        // SAFETY: as above.
        let set = unsafe { self.api().fmi2SetReal(self.c, vr.as_ptr(), 0, value.as_ptr()) };
        let mut step_status = 0;
        // SAFETY: a writable slot.
        let status = unsafe {
            self.api()
                .fmi2GetStatus(self.c, h::fmi2StatusKind_fmi2DoStepStatus, &mut step_status)
        };
        self.log.truncate(mark);
        let ok = |s| s == h::fmi2Status_fmi2OK;
        match (ok(get), ok(set), ok(status)) {
            (false, true, false) => Some(State::Instantiated),
            (true, true, false) => Some(State::InitializationMode),
            (true, true, true) => Some(State::StepComplete),
            (true, false, true) => Some(State::Terminated),
            (true, false, false) => Some(State::Error),
            _ => None,
        }
    }

    /// Every Real, Integer and Boolean variable read in one call per type: status OK, every
    /// Real finite, every Boolean 0 or 1.
    pub fn check_getters_finite(&self) -> Result<(), String> {
        let md = self.md();
        let reals = md.value_references(Kind::Real);
        let (s, values) = self.get_real(&reals);
        if s != Status::OK {
            return Err(format!(
                "fmi2GetReal of all Reals returned {s:?}; log: {:#?}",
                self.log.records()
            ));
        }
        for (v, x) in md.of_kind(Kind::Real).zip(&values) {
            if !x.is_finite() {
                return Err(format!("{} = {x} is not finite", v.name));
            }
        }
        let (s, _) = self.get_integer(&md.value_references(Kind::Integer));
        if s != Status::OK {
            return Err(format!("fmi2GetInteger of all Integers returned {s:?}"));
        }
        let (s, booleans) = self.get_boolean(&md.value_references(Kind::Boolean));
        if s != Status::OK {
            return Err(format!("fmi2GetBoolean of all Booleans returned {s:?}"));
        }
        if let Some((v, b)) = md
            .of_kind(Kind::Boolean)
            .zip(&booleans)
            .find(|(_, &b)| b != 0 && b != 1)
        {
            return Err(format!("{} = {b} is not fmi2True or fmi2False", v.name));
        }
        Ok(())
    }

    /// Every Real variable as raw bits, in model-description order: the fingerprint the
    /// determinism tests compare.
    pub fn real_bits(&self) -> Vec<u64> {
        let (s, values) = self.get_real(&self.md().value_references(Kind::Real));
        expect_ok(s, "fmi2GetReal of all Reals", self);
        values.into_iter().map(f64::to_bits).collect()
    }
}

impl Drop for Instance {
    fn drop(&mut self) {
        // SAFETY: `c` came from fmi2Instantiate of this FMU and is freed exactly once; the
        // log sink is dropped after this, so the FMU never logs into freed memory.
        unsafe { self.fmu.api.fmi2FreeInstance(self.c) };
    }
}
