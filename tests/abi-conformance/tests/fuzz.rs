//! Fuzzing (issue 5, item 5): random FMI 2.0 call sequences with random arguments
//! through the C ABI of both packaged FMUs.
//!
//! A sequence picks an FMU and a starting state, then calls random functions out of
//! the 34: random value references (known ones and made-up ones), values (NaN, ±inf,
//! huge, tiny, the start value scaled), step sizes and communication points, NULL or
//! valid pointers, FMU states that are live, freed or made up, serialized states that
//! are valid, from the other FMU, random or mutated, and random instantiation
//! arguments. Invariants after every call:
//! - the process survives (a panic escaping an `extern "C"` function aborts it; the
//!   cases run in a forked child, so an abort or a hang is reported as a failure),
//! - every status is fmi2OK..fmi2Fatal,
//! - a getter that returns fmi2OK returns no NaN (and Booleans are 0 or 1),
//! - every fmi2Error or fmi2Discard of a live instance comes with a log line of that
//!   status, and every log line has format "%s", a declared category and the instance's
//!   name,
//! - a sequence never leaves an instance that fmi2Reset cannot bring back to a normal run.
//!
//! `FUZZ_CASES` sets the number of sequences (default 300, for CI);
//! `FUZZ_TIMEOUT_MS` the limit per sequence (default 10000, then the process aborts and
//! the sequence is printed); `FUZZ_MAX_SHRINK_ITERS` bounds shrinking (default 256). For the full run:
//! `FUZZ_CASES=100000 cargo test --release -p abi-conformance --test fuzz`.

use abi_conformance::fmi_sys::fmi2 as h;
use abi_conformance::*;
use proptest::prelude::*;
use proptest::sample::select;
use proptest::test_runner::{Config, RngSeed};
use std::collections::BTreeMap;
use std::ffi::CString;
use std::ptr;
use std::sync::{Mutex, OnceLock};
use std::time::{Duration, Instant};

/// (call, status) counts of the coverage report; only filled by `fuzz_coverage_report`.
static COVERAGE: Mutex<Option<BTreeMap<(String, Status), u64>>> = Mutex::new(None);

fn count(call: &Call, status: Status) {
    let mut guard = COVERAGE.lock().unwrap_or_else(std::sync::PoisonError::into_inner);
    if let Some(map) = guard.as_mut() {
        let name = format!("{call:?}");
        let name = name.split(['(', ' ', '{']).next().unwrap_or("?").to_string();
        let name = match call {
            Call::DeSerializeAndSet(BytesArg::Mutated { .. }) => "DeSerializeAndSet(Mutated)".to_string(),
            _ => name,
        };
        *map.entry((name, status)).or_default() += 1;
    }
}

fn env_number(name: &str, default: u32) -> u32 {
    std::env::var(name).ok().and_then(|v| v.parse().ok()).unwrap_or(default)
}

// ---------------------------------------------------------------------------------------
// The generated arguments
// ---------------------------------------------------------------------------------------

#[derive(Debug, Clone, Copy)]
enum Which {
    Plant,
    Controller,
}

#[derive(Debug, Clone)]
enum VrArg {
    /// Index into the FMU's variables (modulo their count), of whatever type.
    Known(usize),
    Raw(u32),
}

#[derive(Debug, Clone)]
enum RealArg {
    Value(f64),
    /// The start value of the variable set (or 1) times this factor.
    StartTimes(f64),
}

#[derive(Debug, Clone, Copy, PartialEq)]
enum Ptr {
    Valid,
    Null,
}

#[derive(Debug, Clone)]
struct Arrays {
    vrs: Vec<VrArg>,
    vr_ptr: Ptr,
    value_ptr: Ptr,
    /// nvr when both arrays are NULL (else nvr = vrs.len(), never beyond the buffers).
    wild_n: usize,
}

#[derive(Debug, Clone)]
enum StateArg {
    Null,
    Live(usize),
    Freed(usize),
    MadeUp(usize),
}

#[derive(Debug, Clone)]
enum BytesArg {
    /// The last serialization of this sequence (or of its start state).
    Valid,
    /// That serialization with bytes overwritten, maybe truncated or extended.
    Mutated {
        writes: Vec<(usize, u8)>,
        truncate: Option<usize>,
        extend: Vec<u8>,
    },
    /// A valid serialization of the other FMU.
    OtherFmu,
    Random(Vec<u8>),
}

#[derive(Debug, Clone)]
enum TimeArg {
    Current,
    Offset(f64),
    Raw(f64),
}

#[derive(Debug, Clone, Copy)]
enum GuidArg {
    Valid,
    OtherFmu,
    Wrong,
    Empty,
    Null,
}

#[derive(Debug, Clone)]
struct InstantiateArgs {
    name: Option<&'static str>,
    fmu_type: u32,
    guid: GuidArg,
    resource: Option<u8>,
    callbacks: Callbacks,
    logging_on: bool,
}

#[derive(Debug, Clone)]
enum Call {
    GetTypesPlatform,
    GetVersion,
    SetDebugLogging {
        on: i32,
        categories: Vec<&'static str>,
        categories_ptr: Ptr,
    },
    Instantiate(InstantiateArgs),
    FreeInstance,
    SetupExperiment {
        tolerance: Option<f64>,
        start: f64,
        stop: Option<f64>,
    },
    EnterInitializationMode,
    ExitInitializationMode,
    Terminate,
    Reset,
    GetReal(Arrays),
    GetInteger(Arrays),
    GetBoolean(Arrays),
    GetString(Arrays),
    SetReal(Arrays, Vec<RealArg>),
    SetInteger(Arrays, Vec<i32>),
    SetBoolean(Arrays, Vec<i32>),
    SetString(Arrays),
    GetFmuState(Option<StateArg>),
    SetFmuState(StateArg),
    FreeFmuState(Option<StateArg>),
    SerializedFmuStateSize(StateArg, Ptr),
    SerializeFmuState(StateArg, Ptr, i64),
    DeSerializeFmuState(BytesArg, Ptr, Option<StateArg>),
    /// DeSerialize followed by SetFMUstate of the result: the path a corrupt state takes.
    DeSerializeAndSet(BytesArg),
    GetDirectionalDerivative(Arrays),
    SetRealInputDerivatives(Arrays),
    GetRealOutputDerivatives(Arrays),
    DoStep {
        t: TimeArg,
        h: f64,
        no_set_prior: i32,
    },
    CancelStep,
    /// fmi2Reset, then the normal sequence into the given state (all must succeed: no
    /// history leaves an instance that Reset cannot bring back).
    Restart(State),
    GetStatus(u32, Ptr),
    GetRealStatus(u32, Ptr),
    GetIntegerStatus(u32, Ptr),
    GetBooleanStatus(u32, Ptr),
    GetStringStatus(u32, Ptr),
}

#[derive(Debug, Clone)]
struct Sequence {
    which: Which,
    start: State,
    calls: Vec<Call>,
}

// ---------------------------------------------------------------------------------------
// Strategies
// ---------------------------------------------------------------------------------------

fn real_value() -> impl Strategy<Value = f64> {
    prop_oneof![
        4 => -10.0..10.0f64,
        2 => select(vec![0.0, -0.0, 1.0, -1.0, 0.5, 2.0, 1e-3]),
        2 => select(vec![f64::NAN, -f64::NAN, f64::INFINITY, f64::NEG_INFINITY]),
        2 => select(vec![
            f64::MAX, f64::MIN, 1e300, -1e300, 1e30, -1e30, 1e9, -1e9, 5e-324, f64::MIN_POSITIVE, 1e-300, -1e-300,
        ]),
        2 => (-1.0..1.0f64, select(vec![1e3, 3e4, 1.5e5, 1e6])).prop_map(|(m, s)| m * s),
    ]
}

fn real_arg() -> impl Strategy<Value = RealArg> {
    prop_oneof![
        3 => real_value().prop_map(RealArg::Value),
        2 => prop_oneof![0.5..2.0f64, select(vec![-1.0, 0.0, 1.0, 10.0, 0.1])].prop_map(RealArg::StartTimes),
    ]
}

fn integer_value() -> impl Strategy<Value = i32> {
    prop_oneof![
        3 => -2..5i32,
        1 => select(vec![i32::MIN, i32::MAX, 63, 64, 65, 1000, -1000]),
        1 => any::<i32>(),
    ]
}

fn boolean_value() -> impl Strategy<Value = i32> {
    prop_oneof![4 => 0..2i32, 1 => select(vec![2, -1, i32::MIN, i32::MAX])]
}

fn vr_arg() -> impl Strategy<Value = VrArg> {
    prop_oneof![
        7 => any::<usize>().prop_map(VrArg::Known),
        3 => prop_oneof![select(vec![0u32, 1, 2, 3, 99, 1000, 2999, u32::MAX]), any::<u32>()].prop_map(VrArg::Raw),
    ]
}

fn ptr_arg() -> impl Strategy<Value = Ptr> {
    prop_oneof![9 => Just(Ptr::Valid), 1 => Just(Ptr::Null)]
}

fn arrays() -> impl Strategy<Value = Arrays> {
    (
        prop::collection::vec(vr_arg(), 0..5),
        ptr_arg(),
        ptr_arg(),
        select(vec![1usize, 7, 1 << 40, usize::MAX / 8, usize::MAX]),
    )
        .prop_map(|(vrs, vr_ptr, value_ptr, wild_n)| Arrays {
            vrs,
            vr_ptr,
            value_ptr,
            wild_n,
        })
}

fn state_arg() -> impl Strategy<Value = StateArg> {
    prop_oneof![
        1 => Just(StateArg::Null),
        6 => any::<usize>().prop_map(StateArg::Live),
        1 => any::<usize>().prop_map(StateArg::Freed),
        1 => prop_oneof![Just(8usize), Just(0xdead_beef), 1usize..usize::MAX].prop_map(StateArg::MadeUp),
    ]
}

/// `FUZZ_MUTATED_STATES=0` leaves out mutated serialized states (for a run that must not
/// stop at a known bug of their handling).
fn bytes_arg() -> BoxedStrategy<BytesArg> {
    let mutated = (
        prop::collection::vec((any::<usize>(), any::<u8>()), 1..4),
        prop::option::weighted(0.2, any::<usize>()),
        prop::collection::vec(any::<u8>(), 0..3),
    )
        .prop_map(|(writes, truncate, extend)| BytesArg::Mutated {
            writes,
            truncate,
            extend,
        });
    let others = prop_oneof![
        2 => Just(BytesArg::Valid),
        1 => Just(BytesArg::OtherFmu),
        1 => prop::collection::vec(any::<u8>(), 0..64).prop_map(BytesArg::Random),
    ];
    if env_number("FUZZ_MUTATED_STATES", 1) == 0 {
        others.boxed()
    } else {
        prop_oneof![4 => others, 5 => mutated].boxed()
    }
}

fn step_size() -> impl Strategy<Value = f64> {
    prop_oneof![
        16 => 1e-4..0.02f64,
        1 => select(vec![1e-3, 0.01, 0.1, 0.5]),
        2 => select(vec![
            0.0, -0.0, -1e-3, -1.0, f64::NAN, f64::INFINITY, f64::NEG_INFINITY, 1e9, 1e300, f64::MAX, 1e-300, 5e-324, 1e-12,
        ]),
    ]
}

fn time_arg() -> impl Strategy<Value = TimeArg> {
    prop_oneof![
        16 => Just(TimeArg::Current),
        1 => select(vec![1e-3, -1e-3, 1e-13, 0.5, -10.0]).prop_map(TimeArg::Offset),
        1 => real_value().prop_map(TimeArg::Raw),
    ]
}

fn status_kind() -> impl Strategy<Value = u32> {
    prop_oneof![4 => 0..4u32, 1 => any::<u32>()]
}

fn category() -> impl Strategy<Value = &'static str> {
    select(vec![
        "logEvents",
        "logStatusWarning",
        "logStatusDiscard",
        "logStatusError",
        "logStatusFatal",
        "logAll",
        "noSuchCategory",
        "%s%n%x",
        "",
    ])
}

fn instantiate_args() -> impl Strategy<Value = InstantiateArgs> {
    (
        select(vec![
            Some("fuzz"),
            Some("with spaces {x}"),
            Some(""),
            Some("100% sure"),
            None,
        ]),
        prop_oneof![8 => Just(1u32), 1 => Just(0u32), 1 => any::<u32>()],
        prop_oneof![
            6 => Just(GuidArg::Valid),
            1 => Just(GuidArg::OtherFmu),
            1 => Just(GuidArg::Wrong),
            1 => Just(GuidArg::Empty),
            1 => Just(GuidArg::Null),
        ],
        prop::option::weighted(0.9, 0..6u8),
        select(vec![
            Callbacks::Capture,
            Callbacks::Capture,
            Callbacks::Capture,
            Callbacks::NullLogger,
            Callbacks::NullFunctions,
        ]),
        any::<bool>(),
    )
        .prop_map(
            |(name, fmu_type, guid, resource, callbacks, logging_on)| InstantiateArgs {
                name,
                fmu_type,
                guid,
                resource,
                callbacks,
                logging_on,
            },
        )
}

fn call() -> impl Strategy<Value = Call> {
    prop_oneof![
        1 => Just(Call::GetTypesPlatform),
        1 => Just(Call::GetVersion),
        1 => (select(vec![0, 1, 2]), prop::collection::vec(category(), 0..3), ptr_arg())
            .prop_map(|(on, categories, categories_ptr)| Call::SetDebugLogging { on, categories, categories_ptr }),
        1 => instantiate_args().prop_map(Call::Instantiate),
        1 => Just(Call::FreeInstance),
        2 => (prop::option::of(real_value()), prop_oneof![4 => Just(0.0), 1 => real_value()], prop::option::of(real_value()))
            .prop_map(|(tolerance, start, stop)| Call::SetupExperiment { tolerance, start, stop }),
        2 => Just(Call::EnterInitializationMode),
        3 => Just(Call::ExitInitializationMode),
        1 => Just(Call::Terminate),
        1 => Just(Call::Reset),
        4 => arrays().prop_map(Call::GetReal),
        2 => arrays().prop_map(Call::GetInteger),
        2 => arrays().prop_map(Call::GetBoolean),
        1 => arrays().prop_map(Call::GetString),
        6 => (arrays(), prop::collection::vec(real_arg(), 5)).prop_map(|(a, v)| Call::SetReal(a, v)),
        2 => (arrays(), prop::collection::vec(integer_value(), 5)).prop_map(|(a, v)| Call::SetInteger(a, v)),
        2 => (arrays(), prop::collection::vec(boolean_value(), 5)).prop_map(|(a, v)| Call::SetBoolean(a, v)),
        1 => arrays().prop_map(Call::SetString),
        3 => prop::option::weighted(0.9, state_arg()).prop_map(Call::GetFmuState),
        3 => state_arg().prop_map(Call::SetFmuState),
        2 => prop::option::weighted(0.9, state_arg()).prop_map(Call::FreeFmuState),
        1 => (state_arg(), ptr_arg()).prop_map(|(s, p)| Call::SerializedFmuStateSize(s, p)),
        2 => (state_arg(), ptr_arg(), select(vec![0i64, 0, 0, -1, 1, -100, i64::MIN / 2]))
            .prop_map(|(s, p, d)| Call::SerializeFmuState(s, p, d)),
        2 => (bytes_arg(), ptr_arg(), prop::option::weighted(0.9, state_arg()))
            .prop_map(|(b, p, s)| Call::DeSerializeFmuState(b, p, s)),
        3 => bytes_arg().prop_map(Call::DeSerializeAndSet),
        1 => arrays().prop_map(Call::GetDirectionalDerivative),
        1 => arrays().prop_map(Call::SetRealInputDerivatives),
        1 => arrays().prop_map(Call::GetRealOutputDerivatives),
        24 => (time_arg(), step_size(), boolean_value()).prop_map(|(t, h, no_set_prior)| Call::DoStep { t, h, no_set_prior }),
        1 => Just(Call::CancelStep),
        3 => start_state().prop_map(Call::Restart),
        1 => (status_kind(), ptr_arg()).prop_map(|(k, p)| Call::GetStatus(k, p)),
        1 => (status_kind(), ptr_arg()).prop_map(|(k, p)| Call::GetRealStatus(k, p)),
        1 => (status_kind(), ptr_arg()).prop_map(|(k, p)| Call::GetIntegerStatus(k, p)),
        1 => (status_kind(), ptr_arg()).prop_map(|(k, p)| Call::GetBooleanStatus(k, p)),
        1 => (status_kind(), ptr_arg()).prop_map(|(k, p)| Call::GetStringStatus(k, p)),
    ]
}

/// Mostly StepComplete, where most of the FMU's code is reachable.
fn start_state() -> impl Strategy<Value = State> {
    prop_oneof![
        2 => Just(State::Instantiated),
        2 => Just(State::InitializationMode),
        8 => Just(State::StepComplete),
        1 => Just(State::Terminated),
        1 => Just(State::Error),
    ]
}

fn sequence() -> impl Strategy<Value = Sequence> {
    (
        prop_oneof![Just(Which::Plant), Just(Which::Controller)],
        start_state(),
        prop::collection::vec(call(), 1..24),
    )
        .prop_map(|(which, start, calls)| Sequence { which, start, calls })
}

// ---------------------------------------------------------------------------------------
// Running a sequence
// ---------------------------------------------------------------------------------------

/// A valid serialized StepComplete state of `fmu`, made once per process.
fn serialized_state_of(fmu: &'static Fmu) -> &'static [u8] {
    static PLANT: OnceLock<Vec<u8>> = OnceLock::new();
    static CONTROLLER: OnceLock<Vec<u8>> = OnceLock::new();
    let cell = if fmu.is_plant() { &PLANT } else { &CONTROLLER };
    cell.get_or_init(|| {
        let mut inst = fmu.instantiate("serialized reference state");
        inst.drive_to(State::StepComplete);
        let (s, bytes) = inst.serialize_fmu_state(inst.some_fmu_state());
        assert_eq!(s, Status::OK);
        bytes
    })
}

struct Runner {
    fmu: &'static Fmu,
    other: &'static Fmu,
    /// The instance the calls go to; `None` means they go with `c = NULL`.
    current: Option<Instance>,
    /// Errors of `current` must come with a log line: it has our logger and the master
    /// has not switched any category off.
    errors_logged: bool,
    /// Discards too: additionally instantiated with loggingOn.
    discards_logged: bool,
    live: Vec<h::fmi2FMUstate>,
    freed: Vec<h::fmi2FMUstate>,
    serialized: Vec<u8>,
    /// How many log records of `current` have been checked.
    checked: usize,
}

impl Runner {
    fn c(&self) -> h::fmi2Component {
        self.current.as_ref().map_or(ptr::null_mut(), |i| i.c())
    }

    fn api(&self) -> &'static h::Fmi2Binding {
        &self.fmu.api
    }

    fn state(&self, arg: &StateArg) -> h::fmi2FMUstate {
        match arg {
            StateArg::Null => ptr::null_mut(),
            StateArg::Live(i) if !self.live.is_empty() => self.live[i % self.live.len()],
            StateArg::Freed(i) if !self.freed.is_empty() => self.freed[i % self.freed.len()],
            StateArg::MadeUp(address) => *address as h::fmi2FMUstate,
            _ => ptr::null_mut(),
        }
    }

    fn remember(&mut self, state: h::fmi2FMUstate) {
        if !state.is_null() && !self.live.contains(&state) {
            self.live.push(state);
        }
        self.freed.retain(|&s| s != state);
    }

    fn forget(&mut self, state: h::fmi2FMUstate) {
        if let Some(i) = self.live.iter().position(|&s| s == state) {
            self.live.swap_remove(i);
            self.freed.push(state);
        }
    }

    fn vr(&self, arg: &VrArg) -> u32 {
        let vars = &self.fmu.md.variables;
        match arg {
            VrArg::Known(i) => vars[i % vars.len()].value_reference,
            VrArg::Raw(vr) => *vr,
        }
    }

    fn real(&self, vr: u32, arg: &RealArg) -> f64 {
        match arg {
            RealArg::Value(x) => *x,
            RealArg::StartTimes(f) => {
                let start = self
                    .fmu
                    .md
                    .of_kind(Kind::Real)
                    .find(|v| v.value_reference == vr)
                    .and_then(|v| v.start_real())
                    .unwrap_or(1.0);
                start * f
            }
        }
    }

    fn bytes(&self, arg: &BytesArg) -> Vec<u8> {
        match arg {
            BytesArg::Valid => self.serialized.clone(),
            BytesArg::Mutated {
                writes,
                truncate,
                extend,
            } => {
                let mut b = self.serialized.clone();
                if !b.is_empty() {
                    for &(at, value) in writes {
                        let n = b.len();
                        b[at % n] = value;
                    }
                }
                if let Some(t) = truncate {
                    b.truncate(t % (b.len() + 1));
                }
                b.extend_from_slice(extend);
                b
            }
            BytesArg::OtherFmu => serialized_state_of(self.other).to_vec(),
            BytesArg::Random(b) => b.clone(),
        }
    }

    fn time(&self) -> f64 {
        self.current.as_ref().map_or(0.0, |i| i.time)
    }

    fn set_time(&mut self, t: f64) {
        if let Some(i) = self.current.as_mut() {
            i.time = t;
        }
    }

    /// After a call that may move the FMU's clock (SetFMUstate): the master asks it.
    fn resync_time(&mut self) {
        if let Some(inst) = self.current.as_ref() {
            let mark = inst.log().len();
            let (s, t) = inst.get_real_status(h::fmi2StatusKind_fmi2LastSuccessfulTime);
            inst.log().truncate(mark);
            if s == Status::OK {
                self.set_time(t);
            }
        }
    }

    /// The log lines since the last check are well formed; `status` (Error or Discard of
    /// a live instance with a logger) came with a line of that status.
    fn check_log(&mut self, what: &str, status: Status) -> Result<(), TestCaseError> {
        prop_assert!(stray_records().is_empty(), "{what}: log without componentEnvironment");
        let Some(inst) = self.current.as_ref() else {
            return Ok(());
        };
        let new = inst.log().since(self.checked);
        self.checked = inst.log().len();
        for r in &new {
            prop_assert_eq!(&r.format, "%s", "{}: {:?}", what, r);
            prop_assert!(DECLARED_CATEGORIES.contains(&r.category.as_str()), "{what}: {r:?}");
            prop_assert_eq!(&r.instance_name, &inst.name, "{}: {:?}", what, r);
            prop_assert!(r.status.is_defined(), "{what}: {r:?}");
        }
        let required = match status {
            Status::ERROR => self.errors_logged,
            Status::DISCARD => self.discards_logged,
            _ => false,
        };
        if required {
            prop_assert!(
                new.iter().any(|r| r.status == status),
                "{what} returned {status:?} without a log line of that status; new lines: {new:?}"
            );
        }
        Ok(())
    }

    fn run(&mut self, call: &Call) -> Result<(), TestCaseError> {
        let what = format!("{} {call:?}", self.fmu.model_identifier);
        let (c, api) = (self.c(), self.api());
        let mut real = [0.0f64; 5];
        let mut int = [0 as h::fmi2Integer; 5];
        let mut strings: [h::fmi2String; 5] = [ptr::null(); 5];
        let empty = [c"".as_ptr(); 5];
        let mut reals_to_check: usize = 0;
        let mut booleans_to_check: usize = 0;
        let status: Status = match call {
            Call::GetTypesPlatform => {
                // SAFETY: no arguments; a static string comes back.
                let p = unsafe { api.fmi2GetTypesPlatform() };
                prop_assert!(!p.is_null());
                Status::OK
            }
            Call::GetVersion => {
                // SAFETY: as above.
                let p = unsafe { api.fmi2GetVersion() };
                prop_assert!(!p.is_null());
                Status::OK
            }
            Call::SetDebugLogging {
                on,
                categories,
                categories_ptr,
            } => {
                let owned: Vec<CString> = categories.iter().map(|s| CString::new(*s).expect("no NUL")).collect();
                let pointers: Vec<h::fmi2String> = owned.iter().map(|s| s.as_ptr()).collect();
                let p = if *categories_ptr == Ptr::Valid {
                    pointers.as_ptr()
                } else {
                    ptr::null()
                };
                // SAFETY: `p` is NULL or holds pointers.len() valid strings.
                let s = Status(unsafe { api.fmi2SetDebugLogging(c, *on, pointers.len(), p) });
                if s == Status::OK && *on == 0 {
                    self.errors_logged = false;
                    self.discards_logged = false;
                }
                s
            }
            Call::Instantiate(args) => return self.instantiate(args),
            Call::FreeInstance => {
                // Instance::drop calls fmi2FreeInstance.
                self.current = None;
                self.live.clear();
                self.freed.clear();
                self.checked = 0;
                if c.is_null() {
                    // SAFETY: NULL is allowed and must be ignored.
                    unsafe { api.fmi2FreeInstance(c) };
                }
                return Ok(());
            }
            Call::SetupExperiment { tolerance, start, stop } => {
                // SAFETY: plain values.
                let s = Status(unsafe {
                    api.fmi2SetupExperiment(
                        c,
                        tolerance.is_some() as i32,
                        tolerance.unwrap_or(0.0),
                        *start,
                        stop.is_some() as i32,
                        stop.unwrap_or(0.0),
                    )
                });
                if s == Status::OK {
                    self.set_time(*start);
                }
                s
            }
            // SAFETY: c is NULL or live.
            Call::EnterInitializationMode => Status(unsafe { api.fmi2EnterInitializationMode(c) }),
            // SAFETY: c is NULL or live.
            Call::ExitInitializationMode => Status(unsafe { api.fmi2ExitInitializationMode(c) }),
            // SAFETY: c is NULL or live.
            Call::Terminate => Status(unsafe { api.fmi2Terminate(c) }),
            Call::Reset => {
                // SAFETY: c is NULL or live.
                let s = Status(unsafe { api.fmi2Reset(c) });
                if s == Status::OK {
                    self.set_time(0.0);
                }
                s
            }
            Call::GetReal(a)
            | Call::GetInteger(a)
            | Call::GetBoolean(a)
            | Call::GetString(a)
            | Call::SetString(a)
            | Call::GetDirectionalDerivative(a)
            | Call::SetRealInputDerivatives(a)
            | Call::GetRealOutputDerivatives(a) => {
                let vrs: Vec<u32> = a.vrs.iter().map(|v| self.vr(v)).collect();
                let (vp, n) = self.arrays(a, &vrs);
                let valid = a.value_ptr == Ptr::Valid;
                let rp = if valid { real.as_mut_ptr() } else { ptr::null_mut() };
                let ip = if valid { int.as_mut_ptr() } else { ptr::null_mut() };
                let sp = if valid { strings.as_mut_ptr() } else { ptr::null_mut() };
                let order = [1 as h::fmi2Integer; 5];
                // SAFETY: each array is NULL or holds at least n (<= 5) elements; n is wild only
                // when every array is NULL.
                let s = unsafe {
                    match call {
                        Call::GetReal(_) => api.fmi2GetReal(c, vp, n, rp),
                        Call::GetInteger(_) => api.fmi2GetInteger(c, vp, n, ip),
                        Call::GetBoolean(_) => api.fmi2GetBoolean(c, vp, n, ip),
                        Call::GetString(_) => api.fmi2GetString(c, vp, n, sp),
                        Call::SetString(_) => {
                            api.fmi2SetString(c, vp, n, if valid { empty.as_ptr() } else { ptr::null() })
                        }
                        Call::GetDirectionalDerivative(_) => api.fmi2GetDirectionalDerivative(c, vp, n, vp, n, rp, rp),
                        Call::SetRealInputDerivatives(_) => {
                            api.fmi2SetRealInputDerivatives(c, vp, n, order.as_ptr(), rp)
                        }
                        _ => api.fmi2GetRealOutputDerivatives(c, vp, n, order.as_ptr(), rp),
                    }
                };
                if matches!(call, Call::GetReal(_)) && valid {
                    reals_to_check = n;
                }
                if matches!(call, Call::GetBoolean(_)) && valid {
                    booleans_to_check = n;
                }
                Status(s)
            }
            Call::SetReal(a, values) => {
                let vrs: Vec<u32> = a.vrs.iter().map(|v| self.vr(v)).collect();
                for (slot, (vr, arg)) in real.iter_mut().zip(vrs.iter().zip(values)) {
                    *slot = self.real(*vr, arg);
                }
                let (vp, n) = self.arrays(a, &vrs);
                let rp = if a.value_ptr == Ptr::Valid {
                    real.as_ptr()
                } else {
                    ptr::null()
                };
                // SAFETY: as above.
                Status(unsafe { api.fmi2SetReal(c, vp, n, rp) })
            }
            Call::SetInteger(a, values) | Call::SetBoolean(a, values) => {
                let vrs: Vec<u32> = a.vrs.iter().map(|v| self.vr(v)).collect();
                int.copy_from_slice(values);
                let (vp, n) = self.arrays(a, &vrs);
                let ip = if a.value_ptr == Ptr::Valid {
                    int.as_ptr()
                } else {
                    ptr::null()
                };
                // SAFETY: as above.
                Status(unsafe {
                    if matches!(call, Call::SetInteger(..)) {
                        api.fmi2SetInteger(c, vp, n, ip)
                    } else {
                        api.fmi2SetBoolean(c, vp, n, ip)
                    }
                })
            }
            Call::GetFmuState(slot) => {
                let mut state = slot.as_ref().map_or(ptr::null_mut(), |s| self.state(s));
                let p = if slot.is_some() {
                    &mut state as *mut h::fmi2FMUstate
                } else {
                    ptr::null_mut()
                };
                // SAFETY: `p` is NULL or a writable slot.
                let s = Status(unsafe { api.fmi2GetFMUstate(c, p) });
                if s == Status::OK {
                    self.remember(state);
                }
                s
            }
            Call::SetFmuState(arg) => {
                let state = self.state(arg);
                // SAFETY: the FMU never dereferences a state it did not hand out.
                let s = Status(unsafe { api.fmi2SetFMUstate(c, state) });
                if s == Status::OK {
                    self.resync_time();
                }
                s
            }
            Call::FreeFmuState(slot) => {
                let mut state = slot.as_ref().map_or(ptr::null_mut(), |s| self.state(s));
                let before = state;
                let p = if slot.is_some() {
                    &mut state as *mut h::fmi2FMUstate
                } else {
                    ptr::null_mut()
                };
                // SAFETY: `p` is NULL or a writable slot.
                let s = Status(unsafe { api.fmi2FreeFMUstate(c, p) });
                if s == Status::OK {
                    self.forget(before);
                }
                s
            }
            Call::SerializedFmuStateSize(arg, size_ptr) => {
                let mut size = 0usize;
                let p = if *size_ptr == Ptr::Valid {
                    &mut size as *mut usize
                } else {
                    ptr::null_mut()
                };
                // SAFETY: `p` is NULL or a writable slot.
                Status(unsafe { api.fmi2SerializedFMUstateSize(c, self.state(arg), p) })
            }
            Call::SerializeFmuState(arg, buffer_ptr, delta) => {
                let state = self.state(arg);
                let mut size = 0usize;
                // SAFETY: a writable slot.
                unsafe { api.fmi2SerializedFMUstateSize(c, state, &mut size) };
                let mut buffer = vec![0u8; size + 8];
                // Never claim more bytes than the buffer has.
                let claimed = (size as i64).saturating_add(*delta).clamp(0, buffer.len() as i64) as usize;
                let p = if *buffer_ptr == Ptr::Valid {
                    buffer.as_mut_ptr() as *mut h::fmi2Byte
                } else {
                    ptr::null_mut()
                };
                // SAFETY: `p` is NULL or holds at least `claimed` writable bytes.
                let s = Status(unsafe { api.fmi2SerializeFMUstate(c, state, p, claimed) });
                if s == Status::OK && *buffer_ptr == Ptr::Valid && claimed >= size && size > 0 {
                    self.serialized = buffer[..size].to_vec();
                }
                s
            }
            Call::DeSerializeFmuState(bytes, buffer_ptr, slot) => {
                let data = self.bytes(bytes);
                let mut state = slot.as_ref().map_or(ptr::null_mut(), |s| self.state(s));
                let p = if slot.is_some() {
                    &mut state as *mut h::fmi2FMUstate
                } else {
                    ptr::null_mut()
                };
                let b = if *buffer_ptr == Ptr::Valid {
                    data.as_ptr() as *const h::fmi2Byte
                } else {
                    ptr::null()
                };
                // SAFETY: `b` is NULL or holds data.len() bytes; `p` is NULL or a writable slot.
                let s = Status(unsafe { api.fmi2DeSerializeFMUstate(c, b, data.len(), p) });
                if s == Status::OK {
                    self.remember(state);
                }
                s
            }
            Call::DeSerializeAndSet(bytes) => {
                let data = self.bytes(bytes);
                let mut state: h::fmi2FMUstate = ptr::null_mut();
                // SAFETY: `data` holds data.len() bytes; a writable slot.
                let s = Status(unsafe {
                    api.fmi2DeSerializeFMUstate(c, data.as_ptr() as *const h::fmi2Byte, data.len(), &mut state)
                });
                self.check_log(&what, s)?;
                prop_assert!(s.is_defined(), "{what}: {s:?}");
                if s != Status::OK {
                    return Ok(());
                }
                self.remember(state);
                // SAFETY: a state the FMU just handed out.
                let s = Status(unsafe { api.fmi2SetFMUstate(c, state) });
                if s == Status::OK {
                    self.resync_time();
                }
                s
            }
            Call::DoStep { t, h, no_set_prior } => {
                let now = self.time();
                let t = match t {
                    TimeArg::Current => now,
                    TimeArg::Offset(d) => now + d,
                    TimeArg::Raw(x) => *x,
                };
                // SAFETY: plain values.
                let s = Status(unsafe { api.fmi2DoStep(c, t, *h, *no_set_prior) });
                if s == Status::OK {
                    self.set_time(t + h);
                }
                s
            }
            // SAFETY: c is NULL or live.
            Call::CancelStep => Status(unsafe { api.fmi2CancelStep(c) }),
            Call::Restart(state) => {
                let Some(inst) = self.current.as_mut() else {
                    return Ok(());
                };
                prop_assert_eq!(inst.reset(), Status::OK, "{}: fmi2Reset", what);
                inst.drive_to(*state);
                self.checked = inst.log().len();
                return Ok(());
            }
            Call::GetStatus(kind, p) => {
                let mut value = 0;
                let vp = if *p == Ptr::Valid {
                    &mut value as *mut h::fmi2Status
                } else {
                    ptr::null_mut()
                };
                // SAFETY: NULL or a writable slot.
                let s = Status(unsafe { api.fmi2GetStatus(c, *kind, vp) });
                if s == Status::OK {
                    prop_assert!(Status(value).is_defined(), "{what}: status value {value}");
                }
                s
            }
            Call::GetRealStatus(kind, p) => {
                let mut value = f64::NAN;
                let vp = if *p == Ptr::Valid {
                    &mut value as *mut f64
                } else {
                    ptr::null_mut()
                };
                // SAFETY: NULL or a writable slot.
                let s = Status(unsafe { api.fmi2GetRealStatus(c, *kind, vp) });
                if s == Status::OK && *p == Ptr::Valid {
                    prop_assert!(value.is_finite(), "{what}: fmi2OK with {value}");
                }
                s
            }
            Call::GetIntegerStatus(kind, p) => {
                let mut value = 0;
                let vp = if *p == Ptr::Valid {
                    &mut value as *mut i32
                } else {
                    ptr::null_mut()
                };
                // SAFETY: NULL or a writable slot.
                Status(unsafe { api.fmi2GetIntegerStatus(c, *kind, vp) })
            }
            Call::GetBooleanStatus(kind, p) => {
                let mut value = 0;
                let vp = if *p == Ptr::Valid {
                    &mut value as *mut i32
                } else {
                    ptr::null_mut()
                };
                // SAFETY: NULL or a writable slot.
                let s = Status(unsafe { api.fmi2GetBooleanStatus(c, *kind, vp) });
                if s == Status::OK && *p == Ptr::Valid {
                    prop_assert!(value == 0 || value == 1, "{what}: fmi2OK with {value}");
                }
                s
            }
            Call::GetStringStatus(kind, p) => {
                let mut value: h::fmi2String = ptr::null();
                let vp = if *p == Ptr::Valid {
                    &mut value as *mut h::fmi2String
                } else {
                    ptr::null_mut()
                };
                // SAFETY: NULL or a writable slot.
                Status(unsafe { api.fmi2GetStringStatus(c, *kind, vp) })
            }
        };
        prop_assert!(status.is_defined(), "{what}: undefined status {status:?}");
        count(call, status);
        if c.is_null() && !matches!(call, Call::GetTypesPlatform | Call::GetVersion) {
            prop_assert_eq!(status, Status::ERROR, "{}: with c = NULL", what);
        }
        if status == Status::OK {
            if let Some(bad) = real[..reals_to_check].iter().find(|x| !x.is_finite()) {
                return Err(TestCaseError::fail(format!(
                    "{what}: fmi2OK with a non-finite value {bad}"
                )));
            }
            if let Some(bad) = int[..booleans_to_check].iter().find(|&&b| b != 0 && b != 1) {
                return Err(TestCaseError::fail(format!("{what}: fmi2OK with Boolean {bad}")));
            }
        }
        self.check_log(&what, status)
    }

    /// The vr pointer and nvr for an array call: nvr = vrs.len() unless every array is
    /// NULL, when it is the wild one.
    fn arrays(&self, a: &Arrays, vrs: &[u32]) -> (*const u32, usize) {
        let p = if a.vr_ptr == Ptr::Valid {
            vrs.as_ptr()
        } else {
            ptr::null()
        };
        let n = if a.vr_ptr == Ptr::Null && a.value_ptr == Ptr::Null {
            a.wild_n
        } else {
            vrs.len()
        };
        (p, n)
    }

    fn instantiate(&mut self, args: &InstantiateArgs) -> Result<(), TestCaseError> {
        let guid = match args.guid {
            GuidArg::Valid => Some(self.fmu.guid().to_string()),
            GuidArg::OtherFmu => Some(self.other.guid().to_string()),
            GuidArg::Wrong => Some("{not-the-guid}".to_string()),
            GuidArg::Empty => Some(String::new()),
            GuidArg::Null => None,
        };
        let resource = args.resource.map(|slashes| match slashes {
            0 => "::::".to_string(),
            1 | 3 | 4 => file_uri(&self.fmu.resources_dir(), slashes as usize),
            2 => "http://example.com/x".to_string(),
            _ => self.fmu.resources_dir().to_string_lossy().into_owned(),
        });
        let options = InstantiateOptions {
            name: args.name.map(str::to_string),
            fmu_type: args.fmu_type,
            guid,
            resource_location: resource,
            callbacks: args.callbacks,
            visible: false,
            logging_on: args.logging_on,
        };
        let must_fail = !matches!(args.guid, GuidArg::Valid) || args.fmu_type != h::fmi2Type_fmi2CoSimulation;
        match self.fmu.instantiate_with(&options) {
            Ok(inst) => {
                prop_assert!(!must_fail, "{}: instantiated with {args:?}", self.fmu.model_identifier);
                self.current = Some(inst); // frees the previous instance
                self.errors_logged = args.callbacks == Callbacks::Capture;
                self.discards_logged = self.errors_logged && args.logging_on;
                self.live.clear();
                self.freed.clear();
                self.checked = 0;
                Ok(())
            }
            Err(log) => {
                for r in &log {
                    prop_assert_eq!(&r.format, "%s");
                    prop_assert!(DECLARED_CATEGORIES.contains(&r.category.as_str()), "{r:?}");
                }
                if args.callbacks == Callbacks::Capture {
                    prop_assert!(
                        log.iter().any(|r| r.status == Status::ERROR),
                        "{}: NULL from fmi2Instantiate({args:?}) without an error line",
                        self.fmu.model_identifier
                    );
                }
                Ok(())
            }
        }
    }

    /// No output is NaN with OK, and fmi2Reset brings the instance back to a normal run.
    fn finish(&mut self) -> Result<(), TestCaseError> {
        let Some(inst) = self.current.as_mut() else {
            return Ok(());
        };
        let reals = inst.md().value_references(Kind::Real);
        let (s, values) = inst.get_real(&reals);
        if s == Status::OK {
            prop_assert!(
                values.iter().all(|x| x.is_finite()),
                "all Reals: fmi2OK with a non-finite value"
            );
        }
        prop_assert_eq!(inst.reset(), Status::OK, "fmi2Reset at the end");
        prop_assert_eq!(inst.setup_experiment(0.0, None), Status::OK);
        prop_assert_eq!(inst.enter_initialization_mode(), Status::OK);
        prop_assert_eq!(inst.exit_initialization_mode(), Status::OK);
        prop_assert_eq!(inst.do_step(STEP), Status::OK, "a step after fmi2Reset");
        if let Err(e) = inst.check_getters_finite() {
            return Err(TestCaseError::fail(format!("after fmi2Reset: {e}")));
        }
        Ok(())
    }
}

/// The sequence in progress and when it started, for the watchdog.
static IN_PROGRESS: Mutex<Option<(Instant, String)>> = Mutex::new(None);

fn lock_in_progress() -> std::sync::MutexGuard<'static, Option<(Instant, String)>> {
    IN_PROGRESS.lock().unwrap_or_else(std::sync::PoisonError::into_inner)
}

/// A hung FMU call cannot be interrupted: after `FUZZ_TIMEOUT_MS` the watchdog prints the
/// sequence (also to `target/abi-conformance/fuzz-hang-<pid>.txt`) and aborts the process,
/// which proptest's fork mode reports as a failing case.
fn start_watchdog() {
    static STARTED: OnceLock<()> = OnceLock::new();
    STARTED.get_or_init(|| {
        let limit = Duration::from_millis(u64::from(env_number("FUZZ_TIMEOUT_MS", 10_000)));
        std::thread::spawn(move || loop {
            std::thread::sleep(Duration::from_millis(100));
            let hung = lock_in_progress()
                .as_ref()
                .filter(|(start, _)| start.elapsed() > limit)
                .map(|(_, sequence)| sequence.clone());
            if let Some(sequence) = hung {
                let text = format!("fuzz: a sequence ran for more than {limit:?} (hang):\n{sequence}\n");
                eprintln!("{text}");
                let dir = abi_conformance::locate::workspace_root()
                    .join("target")
                    .join("abi-conformance");
                let _ = std::fs::create_dir_all(&dir);
                let _ = std::fs::write(dir.join(format!("fuzz-hang-{}.txt", std::process::id())), text);
                std::process::abort();
            }
        });
    });
}

fn run_sequence(sequence: &Sequence) -> Result<(), TestCaseError> {
    // Loading (and maybe building) the FMUs is not part of any sequence's time.
    both();
    start_watchdog();
    *lock_in_progress() = Some((Instant::now(), format!("{sequence:#?}")));
    let result = run_sequence_unguarded(sequence);
    *lock_in_progress() = None;
    result
}

fn run_sequence_unguarded(sequence: &Sequence) -> Result<(), TestCaseError> {
    let (fmu, other) = match sequence.which {
        Which::Plant => (plant(), controller()),
        Which::Controller => (controller(), plant()),
    };
    let mut inst = fmu.instantiate("fuzz");
    inst.drive_to(sequence.start);
    let checked = inst.log().len();
    let mut runner = Runner {
        fmu,
        other,
        current: Some(inst),
        errors_logged: true,
        discards_logged: true,
        live: Vec::new(),
        freed: Vec::new(),
        serialized: serialized_state_of(fmu).to_vec(),
        checked,
    };
    for call in &sequence.calls {
        runner.run(call)?;
    }
    runner.finish()
}

/// `FUZZ_SEED=<u64>` or `FUZZ_SEED=random`; without it the run is reproducible (a fixed
/// seed), so that CI fails only when the FMUs change.
fn seed() -> RngSeed {
    match std::env::var("FUZZ_SEED").ok().as_deref() {
        Some("random") => RngSeed::Random,
        Some(n) => RngSeed::Fixed(
            n.parse()
                .unwrap_or_else(|_| panic!("FUZZ_SEED={n} is neither a u64 nor `random`")),
        ),
        None => RngSeed::Fixed(20_261_214),
    }
}

fn config() -> Config {
    Config {
        rng_seed: seed(),
        cases: env_number("FUZZ_CASES", 300),
        // The watchdog aborts first and says why; this is the backstop.
        timeout: env_number("FUZZ_TIMEOUT_MS", 10_000) + 10_000,
        max_shrink_iters: env_number("FUZZ_MAX_SHRINK_ITERS", 256),
        max_shrink_time: 300_000,
        failure_persistence: None,
        ..Config::default()
    }
}

proptest! {
    #![proptest_config(config())]

    /// Random call sequences through the C ABI of both FMUs.
    #[test]
    fn fuzz_random_call_sequences(sequence in sequence()) {
        run_sequence(&sequence)?;
    }
}

/// How deep the fuzzing reaches: every (call, status) pair and how often it occurred, for
/// `FUZZ_CASES` sequences run in this process. Run with
/// `cargo test --release -p abi-conformance --test fuzz -- --ignored --nocapture`.
#[test]
#[ignore = "a report, not a check"]
fn fuzz_coverage_report() {
    *COVERAGE.lock().expect("coverage lock") = Some(BTreeMap::new());
    let mut runner = proptest::test_runner::TestRunner::new(Config {
        cases: env_number("FUZZ_CASES", 300),
        rng_seed: seed(),
        failure_persistence: None,
        ..Config::default()
    });
    let result = runner.run(&sequence(), |s| run_sequence(&s));
    let map = COVERAGE.lock().expect("coverage lock").take().unwrap_or_default();
    println!("{:<32} {:>12} {:>10}", "call", "status", "count");
    for ((call, status), n) in &map {
        println!("{call:<32} {:>12} {n:>10}", format!("{status:?}"));
    }
    result.expect("the fuzz sequences pass");
}
