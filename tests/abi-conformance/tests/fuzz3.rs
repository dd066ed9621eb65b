//! Fuzzing through the FMI 3.0 ABI (issue 10, item 5): random FMI 3.0 call sequences
//! with random arguments through the C ABI of both packaged FMUs (`dist/fmi3/*.fmu`).
//!
//! A sequence picks an FMU and a starting state, then calls random FMI 3.0 functions:
//! the getters and setters of every value type (with known and made-up value references,
//! NULL arrays, and nValues other than nValueReferences), EnterInitializationMode with
//! random experiments, fmi3DoStep with random times, step sizes and NULL out-pointers,
//! the FMU-state functions with live, freed and made-up states and valid, foreign, random
//! and mutated serializations, random instantiations (tokens of the other FMU and of FMI
//! 2.0, eventModeUsed, required intermediate variables, resource paths), Model Exchange
//! and Scheduled Execution instantiation, every function of a missing capability, and
//! FMI 2.0 functions of the same library handed the FMI 3.0 instance. The arguments,
//! strategies, runner and shared invariants are `abi_conformance::fuzzing`'s (which
//! lists them and the `FUZZ_*` variables); FMI 3.0 adds:
//! - nValues other than nValueReferences is refused (Error),
//! - fmi3DoStep with a live instance writes false into its three flags, and on OK the
//!   communication point plus the step into lastSuccessfulTime,
//! - the variable `time` (value reference 0) read with OK is the master's time,
//! - the functions of missing capabilities, Model Exchange / Scheduled Execution
//!   instantiation and the FMI 2.0 functions given an FMI 3.0 handle never succeed.
//!
//! `FUZZ_CASES=100000 cargo test --release -p abi-conformance --test fuzz3` for the full run.

use abi_conformance::fmi_sys::fmi3 as h;
use abi_conformance::fmu3::UNWRITTEN;
use abi_conformance::fuzzing::*;
use abi_conformance::*;
use proptest::prelude::*;
use proptest::sample::select;
use std::ffi::CString;
use std::ptr;

// ---------------------------------------------------------------------------------------
// The generated arguments of FMI 3.0's own calls
// ---------------------------------------------------------------------------------------

#[derive(Debug, Clone, Copy)]
enum TokenArg {
    Valid,
    OtherFmu,
    /// The FMI 2.0 GUID of the same FMU.
    Fmi2Guid,
    Wrong,
    Empty,
    Null,
}

#[derive(Debug, Clone)]
struct InstantiateArgs {
    name: Option<&'static str>,
    token: TokenArg,
    resource: Option<u8>,
    callbacks: Callbacks,
    logging_on: bool,
    event_mode_used: bool,
    early_return_allowed: bool,
    required_intermediate: Vec<VrArg>,
}

/// nValues relative to nValueReferences (with valid arrays; NULL arrays get n).
#[derive(Debug, Clone, Copy)]
enum NValues {
    Same,
    More(usize),
    Fewer(usize),
}

#[derive(Debug, Clone, Copy)]
enum Typed {
    Float64,
    Int32,
    Boolean,
    String,
}

#[derive(Debug, Clone)]
enum Call {
    GetVersion,
    SetDebugLogging {
        on: bool,
        categories: Vec<&'static str>,
        categories_ptr: Ptr,
    },
    Instantiate(InstantiateArgs),
    /// fmi3InstantiateModelExchange or, if `scheduled`, fmi3InstantiateScheduledExecution.
    InstantiateOther {
        scheduled: bool,
        logger: bool,
    },
    FreeInstance,
    EnterInitializationMode {
        tolerance: Option<f64>,
        start: f64,
        stop: Option<f64>,
    },
    ExitInitializationMode,
    Terminate,
    Reset,
    Get(Typed, Arrays, NValues),
    SetFloat64(Arrays, NValues, Vec<RealArg>),
    SetInt32(Arrays, NValues, Vec<i32>),
    /// The bytes of the C `bool`s, any value.
    SetBoolean(Arrays, NValues, Vec<u8>),
    SetString(Arrays, NValues),
    /// A getter or setter (index into `Function3::ABSENT_*`) of a type without variables.
    GetAbsent(usize, Arrays, NValues),
    SetAbsent(usize, Arrays, NValues),
    /// GetFloat64 of the variable `time`.
    GetTime,
    /// The FMU-state functions (shared with the other version's fuzzer).
    State(StateCall),
    DoStep {
        t: TimeArg,
        h: f64,
        no_set_prior: bool,
        /// eventHandlingNeeded, terminateSimulation, earlyReturn, lastSuccessfulTime.
        outputs: [Ptr; 4],
    },
    /// A function of a capability the FMUs lack (index into those of `Function3::ALL`).
    Unsupported(usize),
    /// An FMI 2.0 function of the same library given this FMI 3.0 instance.
    Fmi2Function(usize),
    /// Reset, then the normal sequence into the given state (all must succeed).
    Restart(State),
}

// ---------------------------------------------------------------------------------------
// Strategies
// ---------------------------------------------------------------------------------------

fn n_values() -> impl Strategy<Value = NValues> {
    prop_oneof![
        8 => Just(NValues::Same),
        1 => (1..4usize).prop_map(NValues::More),
        1 => (1..3usize).prop_map(NValues::Fewer),
    ]
}

fn typed() -> impl Strategy<Value = Typed> {
    prop_oneof![
        4 => Just(Typed::Float64),
        2 => Just(Typed::Int32),
        2 => Just(Typed::Boolean),
        1 => Just(Typed::String),
    ]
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
        prop_oneof![
            6 => Just(TokenArg::Valid),
            1 => Just(TokenArg::OtherFmu),
            1 => Just(TokenArg::Fmi2Guid),
            1 => Just(TokenArg::Wrong),
            1 => Just(TokenArg::Empty),
            1 => Just(TokenArg::Null),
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
        prop::bool::weighted(0.1),
        any::<bool>(),
        prop::collection::vec(vr_arg(), 0..3),
    )
        .prop_map(
            |(name, token, resource, callbacks, logging_on, event_mode_used, early_return_allowed, required)| {
                InstantiateArgs {
                    name,
                    token,
                    resource,
                    callbacks,
                    logging_on,
                    event_mode_used,
                    early_return_allowed,
                    required_intermediate: required,
                }
            },
        )
}

fn call() -> impl Strategy<Value = Call> {
    prop_oneof![
        1 => Just(Call::GetVersion),
        1 => (any::<bool>(), prop::collection::vec(category(), 0..3), ptr_arg())
            .prop_map(|(on, categories, categories_ptr)| Call::SetDebugLogging { on, categories, categories_ptr }),
        1 => instantiate_args().prop_map(Call::Instantiate),
        1 => (any::<bool>(), any::<bool>()).prop_map(|(scheduled, logger)| Call::InstantiateOther { scheduled, logger }),
        1 => Just(Call::FreeInstance),
        3 => (prop::option::of(real_value()), prop_oneof![4 => Just(0.0), 1 => real_value()], prop::option::of(real_value()))
            .prop_map(|(tolerance, start, stop)| Call::EnterInitializationMode { tolerance, start, stop }),
        3 => Just(Call::ExitInitializationMode),
        1 => Just(Call::Terminate),
        1 => Just(Call::Reset),
        8 => (typed(), arrays(), n_values()).prop_map(|(t, a, n)| Call::Get(t, a, n)),
        6 => (arrays(), n_values(), prop::collection::vec(real_arg(), 5)).prop_map(|(a, n, v)| Call::SetFloat64(a, n, v)),
        2 => (arrays(), n_values(), prop::collection::vec(integer_value(), 5)).prop_map(|(a, n, v)| Call::SetInt32(a, n, v)),
        2 => (arrays(), n_values(), prop::collection::vec(boolean_value().prop_map(|b| b as u8), 5))
            .prop_map(|(a, n, v)| Call::SetBoolean(a, n, v)),
        1 => (arrays(), n_values()).prop_map(|(a, n)| Call::SetString(a, n)),
        2 => (0..9usize, arrays(), n_values()).prop_map(|(i, a, n)| Call::GetAbsent(i, a, n)),
        2 => (0..9usize, arrays(), n_values()).prop_map(|(i, a, n)| Call::SetAbsent(i, a, n)),
        2 => Just(Call::GetTime),
        16 => state_call().prop_map(Call::State),
        24 => (time_arg(), step_size(), any::<bool>(), [ptr_arg(), ptr_arg(), ptr_arg(), ptr_arg()])
            .prop_map(|(t, h, no_set_prior, outputs)| Call::DoStep { t, h, no_set_prior, outputs }),
        3 => any::<usize>().prop_map(Call::Unsupported),
        2 => any::<usize>().prop_map(Call::Fmi2Function),
        3 => start_state().prop_map(Call::Restart),
    ]
}

// ---------------------------------------------------------------------------------------
// Running a sequence
// ---------------------------------------------------------------------------------------

/// The elements of the value buffers: at least 4 references plus 3 more values.
const BUFFER: usize = 8;

/// nValues for `n` references: `n` when both arrays are NULL (the wild length), else as
/// `nv` says.
fn n_values_for(a: &Arrays, n: usize, nv: NValues) -> usize {
    if a.vr_ptr == Ptr::Null && a.value_ptr == Ptr::Null {
        return n;
    }
    match nv {
        NValues::Same => n,
        NValues::More(k) => n + k,
        NValues::Fewer(k) => n.saturating_sub(k),
    }
}

fn run(r: &mut Runner<Fmu3>, call: &Call) -> Result<(), TestCaseError> {
    let what = format!("{} {call:?}", r.fmu.model_identifier);
    let (c, api) = (r.c(), &r.fmu.api);
    let mut float64 = [0.0f64; BUFFER];
    let mut int32 = [0i32; BUFFER];
    let mut booleans = [UNWRITTEN; BUFFER];
    let mut strings: [h::fmi3String; BUFFER] = [c"".as_ptr(); BUFFER];
    let mut reals_to_check: usize = 0;
    let mut booleans_to_check: usize = 0;
    let mut instance_free = false;
    let status: Status = match call {
        Call::GetVersion => {
            // SAFETY: no arguments; a static string comes back.
            let p = unsafe { api.fmi3GetVersion() };
            prop_assert!(!p.is_null());
            instance_free = true;
            Status::OK
        }
        Call::SetDebugLogging {
            on,
            categories,
            categories_ptr,
        } => {
            let (list, valid) = Runner::<Fmu3>::categories(categories, *categories_ptr);
            let p = if valid { list.as_ptr() } else { ptr::null() };
            // SAFETY: `p` is NULL or holds list.len() valid strings.
            let s = Status(unsafe { api.fmi3SetDebugLogging(c, *on, list.len(), p) });
            r.logging_switched(s, *on);
            s
        }
        Call::Instantiate(args) => return instantiate(r, args),
        Call::InstantiateOther { scheduled, logger } => return instantiate_other(r, *scheduled, *logger),
        Call::FreeInstance => {
            // Instance3::drop calls fmi3FreeInstance.
            r.free();
            if c.is_null() {
                // SAFETY: NULL is allowed and must be ignored.
                unsafe { api.fmi3FreeInstance(c) };
            }
            return Ok(());
        }
        Call::EnterInitializationMode { tolerance, start, stop } => {
            // SAFETY: plain values.
            let s = Status(unsafe {
                api.fmi3EnterInitializationMode(
                    c,
                    tolerance.is_some(),
                    tolerance.unwrap_or(0.0),
                    *start,
                    stop.is_some(),
                    stop.unwrap_or(0.0),
                )
            });
            if s == Status::OK {
                r.set_time(*start);
            }
            s
        }
        // SAFETY: c is NULL or live.
        Call::ExitInitializationMode => Status(unsafe { api.fmi3ExitInitializationMode(c) }),
        // SAFETY: c is NULL or live.
        Call::Terminate => Status(unsafe { api.fmi3Terminate(c) }),
        Call::Reset => {
            // SAFETY: c is NULL or live.
            let s = Status(unsafe { api.fmi3Reset(c) });
            if s == Status::OK {
                r.set_time(0.0);
            }
            s
        }
        Call::Get(ty, a, nv) => {
            let vrs: Vec<u32> = a.vrs.iter().map(|v| r.vr(v)).collect();
            let (vp, n) = r.arrays(a, &vrs);
            let m = n_values_for(a, n, *nv);
            let p = a.value_ptr;
            // SAFETY: each array is NULL or holds at least max(n, m) (<= BUFFER) elements; n
            // is wild only when every array is NULL. The Booleans are bytes a C `bool` is
            // written into.
            let s = Status(unsafe {
                match ty {
                    Typed::Float64 => api.fmi3GetFloat64(c, vp, n, or_null(p, float64.as_mut_ptr()), m),
                    Typed::Int32 => api.fmi3GetInt32(c, vp, n, or_null(p, int32.as_mut_ptr()), m),
                    Typed::Boolean => api.fmi3GetBoolean(c, vp, n, or_null(p, booleans.as_mut_ptr()) as *mut bool, m),
                    Typed::String => api.fmi3GetString(c, vp, n, or_null(p, strings.as_mut_ptr()), m),
                }
            });
            check_n_values(&what, s, n, m)?;
            if p == Ptr::Valid && s == Status::OK {
                match ty {
                    Typed::Float64 => {
                        reals_to_check = n;
                        if let Some(i) = vrs.iter().position(|&vr| vr == 0) {
                            check_time(&what, float64[i], r.time())?;
                        }
                    }
                    Typed::Boolean => booleans_to_check = n,
                    _ => {}
                }
            }
            s
        }
        Call::SetFloat64(a, nv, values) => {
            let vrs: Vec<u32> = a.vrs.iter().map(|v| r.vr(v)).collect();
            for (slot, (vr, arg)) in float64.iter_mut().zip(vrs.iter().zip(values)) {
                *slot = r.real(*vr, arg);
            }
            let (vp, n) = r.arrays(a, &vrs);
            let m = n_values_for(a, n, *nv);
            // SAFETY: as above.
            let s = Status(unsafe { api.fmi3SetFloat64(c, vp, n, or_null(a.value_ptr, float64.as_mut_ptr()), m) });
            check_n_values(&what, s, n, m)?;
            s
        }
        Call::SetInt32(a, nv, values) => {
            let vrs: Vec<u32> = a.vrs.iter().map(|v| r.vr(v)).collect();
            int32[..values.len()].copy_from_slice(values);
            let (vp, n) = r.arrays(a, &vrs);
            let m = n_values_for(a, n, *nv);
            // SAFETY: as above.
            let s = Status(unsafe { api.fmi3SetInt32(c, vp, n, or_null(a.value_ptr, int32.as_mut_ptr()), m) });
            check_n_values(&what, s, n, m)?;
            s
        }
        Call::SetBoolean(a, nv, values) => {
            let vrs: Vec<u32> = a.vrs.iter().map(|v| r.vr(v)).collect();
            booleans[..values.len()].copy_from_slice(values);
            let (vp, n) = r.arrays(a, &vrs);
            let m = n_values_for(a, n, *nv);
            // SAFETY: as above; the FMU reads the bytes (any value is defined for it).
            let s = Status(unsafe {
                api.fmi3SetBoolean(c, vp, n, or_null(a.value_ptr, booleans.as_mut_ptr()) as *const bool, m)
            });
            check_n_values(&what, s, n, m)?;
            s
        }
        Call::SetString(a, nv) => {
            let vrs: Vec<u32> = a.vrs.iter().map(|v| r.vr(v)).collect();
            let (vp, n) = r.arrays(a, &vrs);
            let m = n_values_for(a, n, *nv);
            // SAFETY: as above.
            let s = Status(unsafe { api.fmi3SetString(c, vp, n, or_null(a.value_ptr, strings.as_mut_ptr()), m) });
            check_n_values(&what, s, n, m)?;
            s
        }
        Call::GetAbsent(i, a, nv) | Call::SetAbsent(i, a, nv) => {
            let f = if matches!(call, Call::GetAbsent(..)) {
                Function3::ABSENT_GETTERS[i % 9]
            } else {
                Function3::ABSENT_SETTERS[i % 9]
            };
            let vrs: Vec<u32> = a.vrs.iter().map(|v| r.vr(v)).collect();
            let (vp, n) = r.arrays(a, &vrs);
            let m = n_values_for(a, n, *nv);
            let (mut values, mut sizes) = ([0u64; BUFFER], [0usize; BUFFER]);
            // SAFETY: `c` is NULL or live; `vp` as for the typed calls; the buffers are NULL
            // or hold BUFFER >= max(n, m) elements.
            let s = Status(unsafe {
                f.call_absent(
                    api,
                    c,
                    vp,
                    n,
                    or_null(a.value_ptr, values.as_mut_ptr()),
                    sizes.as_mut_ptr(),
                    m,
                )
            });
            check_n_values(&what, s, n, m)?;
            if n > 0 {
                prop_assert_eq!(
                    s,
                    Status::ERROR,
                    "{}: a type without variables accepted {:?}",
                    what,
                    vrs
                );
            }
            s
        }
        Call::GetTime => {
            let vr = [0u32];
            // SAFETY: one-element arrays.
            let s = Status(unsafe { api.fmi3GetFloat64(c, vr.as_ptr(), 1, float64.as_mut_ptr(), 1) });
            if s == Status::OK {
                reals_to_check = 1;
                check_time(&what, float64[0], r.time())?;
            }
            s
        }
        Call::State(state_call) => match r.state_call(&what, state_call)? {
            Some(s) => s,
            None => return Ok(()),
        },
        Call::DoStep {
            t,
            h,
            no_set_prior,
            outputs,
        } => {
            let t = r.point(t);
            let (mut event, mut terminate, mut early) = (UNWRITTEN, UNWRITTEN, UNWRITTEN);
            let mut last = f64::NAN;
            let flag = |i: usize, b: &mut u8| or_null(outputs[i], b as *mut u8) as *mut bool;
            // SAFETY: each out-pointer is NULL or a writable slot (the flags are bytes a C
            // `bool` is written into).
            let s = Status(unsafe {
                api.fmi3DoStep(
                    c,
                    t,
                    *h,
                    *no_set_prior,
                    flag(0, &mut event),
                    flag(1, &mut terminate),
                    flag(2, &mut early),
                    or_null(outputs[3], &mut last),
                )
            });
            if !c.is_null() && outputs.iter().all(|&p| p == Ptr::Valid) {
                prop_assert_eq!(
                    (event, terminate, early),
                    (0, 0, 0),
                    "{}: the flags after {:?}",
                    what,
                    s
                );
                prop_assert!(last.is_finite(), "{what}: lastSuccessfulTime = {last} after {s:?}");
            }
            if s == Status::OK {
                r.set_time(t + h);
                if outputs[3] == Ptr::Valid {
                    prop_assert_eq!(last, t + h, "{}: lastSuccessfulTime", what);
                }
            }
            s
        }
        Call::Unsupported(i) => {
            let missing: Vec<Function3> = Function3::ALL
                .into_iter()
                .filter(|f| f.missing_capability_of(&r.fmu.md).is_some())
                .collect();
            let f = missing[i % missing.len()];
            // SAFETY: `c` is NULL or the live instance of this FMU.
            let s = Status(unsafe { f.raw(r.fmu, c, i % 2) });
            prop_assert_eq!(s, Status::ERROR, "{}: {}", what, f.name());
            s
        }
        Call::Fmi2Function(i) => return fmi2_call(r, *i, &what),
        Call::Restart(state) => {
            // The FMI 3.0 state probe that checks the restart reads the FMU's error lines
            // (Terminated and Error allow the same calls): switch them back on, and
            // without a logger restart into Step Mode instead.
            if let Some(inst) = r.current.as_ref() {
                inst.set_debug_logging(true, &["logStatusError"]);
            }
            let probe_blind = !r.capturing && matches!(state, State::Terminated | State::Error);
            return r.restart(&what, if probe_blind { State::StepComplete } else { *state });
        }
    };
    let special = match call {
        Call::State(state_call) => Some(state_call.coverage_name()),
        _ => None,
    };
    count(&format!("{call:?}"), special.as_deref(), status);
    let booleans: Vec<i32> = booleans[..booleans_to_check].iter().map(|&b| i32::from(b)).collect();
    r.check_call(&what, status, instance_free, &float64[..reals_to_check], &booleans)
}

/// nValues other than nValueReferences is refused (for these scalar variables).
fn check_n_values(what: &str, status: Status, n: usize, n_values: usize) -> Result<(), TestCaseError> {
    if n != n_values {
        prop_assert_eq!(
            status,
            Status::ERROR,
            "{}: nValues = {} for {} references",
            what,
            n_values,
            n
        );
    }
    Ok(())
}

/// The variable `time` read with OK is the master's time (which follows the FMU's clock).
fn check_time(what: &str, time: f64, master: f64) -> Result<(), TestCaseError> {
    prop_assert_eq!(
        time.to_bits(),
        master.to_bits(),
        "{}: time = {} but the master is at {}",
        what,
        time,
        master
    );
    Ok(())
}

fn instantiate(r: &mut Runner<Fmu3>, args: &InstantiateArgs) -> Result<(), TestCaseError> {
    let token = match args.token {
        TokenArg::Valid => Some(r.fmu.md.guid.clone()),
        TokenArg::OtherFmu => Some(r.other.md.guid.clone()),
        TokenArg::Fmi2Guid => Some(r.fmu.fmi2_view().guid().to_string()),
        TokenArg::Wrong => Some("{not-the-token}".to_string()),
        TokenArg::Empty => Some(String::new()),
        TokenArg::Null => None,
    };
    let resource = args.resource.map(|kind| match kind {
        0 => "::::".to_string(),
        1 => r.fmu.resource_path(),
        2 => "http://example.com/x".to_string(),
        3 => r.fmu.resources_dir().to_string_lossy().into_owned(),
        4 => file_uri(&r.fmu.resources_dir(), 3),
        _ => "/no/such/dir/".to_string(),
    });
    let mut options = r.fmu.options("");
    options.name = args.name.map(str::to_string);
    options.token = token;
    options.resource_path = resource;
    options.callbacks = args.callbacks;
    options.logging_on = args.logging_on;
    options.event_mode_used = args.event_mode_used;
    options.early_return_allowed = args.early_return_allowed;
    options.required_intermediate = args.required_intermediate.iter().map(|v| r.vr(v)).collect();
    let must_fail = !matches!(args.token, TokenArg::Valid) || args.event_mode_used || args.name.is_none();
    match r.fmu.instantiate_with(&options) {
        Ok(inst) => {
            prop_assert!(!must_fail, "{}: instantiated with {args:?}", r.fmu.model_identifier);
            // Frees the previous instance.
            let errors_logged = args.callbacks == Callbacks::Capture;
            r.replace(inst, errors_logged, errors_logged && args.logging_on);
            Ok(())
        }
        Err(log) => {
            prop_assert!(must_fail, "{}: refused {args:?}: {log:?}", r.fmu.model_identifier);
            r.check_refused_instantiation(&log, args.callbacks, &format!("fmi3InstantiateCoSimulation({args:?})"))
        }
    }
}

/// Model Exchange and Scheduled Execution: NULL, with an error line when there is a logger.
fn instantiate_other(r: &mut Runner<Fmu3>, scheduled: bool, logger: bool) -> Result<(), TestCaseError> {
    let fmu = r.fmu;
    let sink = LogSink::new();
    let environment = logger3::instance_environment(&sink);
    let log_message = if logger { logger3::capture_log_message() } else { None };
    let (name, token) = (c"other", CString::new(fmu.md.guid.as_str()).expect("no NUL"));
    // SAFETY: valid strings and callbacks; a refused call keeps nothing.
    let instance = unsafe {
        if scheduled {
            fmu.api.fmi3InstantiateScheduledExecution(
                name.as_ptr(),
                token.as_ptr(),
                ptr::null(),
                false,
                true,
                environment,
                log_message,
                None,
                None,
                None,
            )
        } else {
            fmu.api.fmi3InstantiateModelExchange(
                name.as_ptr(),
                token.as_ptr(),
                ptr::null(),
                false,
                true,
                environment,
                log_message,
            )
        }
    };
    if !scheduled && fmu.md.model_exchange {
        // Offered by this FMU: an instance, freed at once (the sequence goes on with its
        // Co-Simulation instance).
        prop_assert!(!instance.is_null(), "{}: Model Exchange refused", fmu.model_identifier);
        // SAFETY: a live instance of this library, freed once.
        unsafe { fmu.api.fmi3FreeInstance(instance) };
        count("InstantiateOther", None, Status::OK);
        return r.check_log("InstantiateOther", Status::OK);
    }
    prop_assert!(
        instance.is_null(),
        "{}: an instance of another interface",
        fmu.model_identifier
    );
    if logger {
        prop_assert!(
            sink.records().iter().any(|record| record.status == Status::ERROR),
            "no error line"
        );
    }
    count("InstantiateOther", None, Status::ERROR);
    r.check_log("InstantiateOther", Status::OK)
}

/// An FMI 2.0 function of the same library with the current FMI 3.0 handle: refused
/// (there is no FMI 2.0 instance to log for), and FreeInstance ignores it.
fn fmi2_call(r: &mut Runner<Fmu3>, i: usize, what: &str) -> Result<(), TestCaseError> {
    let api = &r.fmu.fmi2_view().api;
    let c = r.c();
    let vr = [r.fmu.md.variables[1].value_reference];
    let mut value = [0.0f64];
    let mut state: *mut std::ffi::c_void = ptr::null_mut();
    // SAFETY: `c` is NULL or a live FMI 3.0 handle, which the FMI 2.0 functions must refuse
    // by its magic number before using it; every array and slot is valid.
    let status = unsafe {
        match i % 8 {
            0 => api.fmi2EnterInitializationMode(c),
            1 => api.fmi2DoStep(c, r.time(), STEP, 1),
            2 => api.fmi2GetReal(c, vr.as_ptr(), 1, value.as_mut_ptr()),
            3 => api.fmi2SetReal(c, vr.as_ptr(), 1, value.as_ptr()),
            4 => api.fmi2Terminate(c),
            5 => api.fmi2Reset(c),
            6 => api.fmi2GetFMUstate(c, &mut state),
            _ => {
                api.fmi2FreeInstance(c);
                h::fmi3Status_fmi3Error
            }
        }
    };
    prop_assert_eq!(Status(status), Status::ERROR, "{}", what);
    prop_assert!(state.is_null(), "{what}: an FMU state for a foreign handle");
    count("Fmi2Function", None, Status(status));
    r.check_log(what, Status::OK)
}

fn run_calls(sequence: &Sequence<Call>) -> Result<(), TestCaseError> {
    let mut r = Runner::<Fmu3>::start(sequence);
    for call in &sequence.calls {
        run(&mut r, call)?;
    }
    r.finish()
}

proptest! {
    #![proptest_config(config::<Fmu3>())]

    /// Random call sequences through the FMI 3.0 C ABI of both FMUs.
    #[test]
    fn fuzz_random_fmi3_call_sequences(sequence in sequence(call())) {
        run_sequence::<Fmu3, _>(&sequence, run_calls)?;
    }
}

/// How deep the FMI 3.0 fuzzing reaches: every (call, status) pair and how often it
/// occurred. `cargo test --release -p abi-conformance --test fuzz3 -- --ignored --nocapture`.
#[test]
#[ignore = "a report, not a check"]
fn fuzz3_coverage_report() {
    coverage_report::<Fmu3, _>(sequence(call()), |s| run_sequence::<Fmu3, _>(&s, run_calls));
}
