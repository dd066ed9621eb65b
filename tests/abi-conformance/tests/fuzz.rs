//! Fuzzing through the FMI 2.0 ABI (issue 5, item 5): random FMI 2.0 call sequences with
//! random arguments through the C ABI of both packaged FMUs.
//!
//! A sequence picks an FMU and a starting state, then calls random functions out of
//! the 34: random value references (known ones and made-up ones), values (NaN, ±inf,
//! huge, tiny, the start value scaled), step sizes and communication points, NULL or
//! valid pointers, FMU states that are live, freed or made up, serialized states that
//! are valid, from the other FMU, random or mutated, and random instantiation
//! arguments. The arguments, their strategies, the runner and the invariants every call
//! must keep are shared with the FMI 3.0 fuzzer (`abi_conformance::fuzzing`, which lists
//! the invariants and the `FUZZ_*` variables); this file holds the FMI 2.0 calls.
//! For the full run: `FUZZ_CASES=100000 cargo test --release -p abi-conformance --test fuzz`.

use abi_conformance::fmi_sys::fmi2 as h;
use abi_conformance::fuzzing::*;
use abi_conformance::*;
use proptest::prelude::*;
use proptest::sample::select;
use std::ptr;

// ---------------------------------------------------------------------------------------
// The generated arguments of FMI 2.0's own calls
// ---------------------------------------------------------------------------------------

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
    /// The FMU-state functions (shared with the other version's fuzzer).
    State(StateCall),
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
    /// One of the ten Model Exchange functions (`which` mod 10) with an array length,
    /// every element `value` (NaN and the infinities included), and a valid or NULL array;
    /// the instance is Co-Simulation or, after an fmuType 0 instantiation of the plant,
    /// Model Exchange.
    ModelExchange {
        which: u8,
        n: usize,
        value: f64,
        ptr: Ptr,
    },
}

// ---------------------------------------------------------------------------------------
// Strategies
// ---------------------------------------------------------------------------------------

fn status_kind() -> impl Strategy<Value = u32> {
    prop_oneof![4 => 0..4u32, 1 => any::<u32>()]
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
        16 => state_call().prop_map(Call::State),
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
        6 => (0..10u8, select(vec![0usize, 1, 13, 14, 14, 14, 15, 1 << 40]), real_value(), ptr_arg())
            .prop_map(|(which, n, value, ptr)| Call::ModelExchange { which, n, value, ptr }),
    ]
}

// ---------------------------------------------------------------------------------------
// Running a sequence
// ---------------------------------------------------------------------------------------

fn run(r: &mut Runner<Fmu>, call: &Call) -> Result<(), TestCaseError> {
    let what = format!("{} {call:?}", r.fmu.model_identifier);
    let (c, api) = (r.c(), &r.fmu.api);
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
            let (list, valid) = Runner::<Fmu>::categories(categories, *categories_ptr);
            let p = if valid { list.as_ptr() } else { ptr::null() };
            // SAFETY: `p` is NULL or holds list.len() valid strings.
            let s = Status(unsafe { api.fmi2SetDebugLogging(c, *on, list.len(), p) });
            r.logging_switched(s, *on != 0);
            s
        }
        Call::Instantiate(args) => return instantiate(r, args),
        Call::FreeInstance => {
            // Instance::drop calls fmi2FreeInstance.
            r.free();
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
                r.set_time(*start);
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
                r.set_time(0.0);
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
            let vrs: Vec<u32> = a.vrs.iter().map(|v| r.vr(v)).collect();
            let (vp, n) = r.arrays(a, &vrs);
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
                    Call::SetString(_) => api.fmi2SetString(c, vp, n, if valid { empty.as_ptr() } else { ptr::null() }),
                    Call::GetDirectionalDerivative(_) => api.fmi2GetDirectionalDerivative(c, vp, n, vp, n, rp, rp),
                    Call::SetRealInputDerivatives(_) => api.fmi2SetRealInputDerivatives(c, vp, n, order.as_ptr(), rp),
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
            let vrs: Vec<u32> = a.vrs.iter().map(|v| r.vr(v)).collect();
            for (slot, (vr, arg)) in real.iter_mut().zip(vrs.iter().zip(values)) {
                *slot = r.real(*vr, arg);
            }
            let (vp, n) = r.arrays(a, &vrs);
            let rp = if a.value_ptr == Ptr::Valid {
                real.as_ptr()
            } else {
                ptr::null()
            };
            // SAFETY: as above.
            Status(unsafe { api.fmi2SetReal(c, vp, n, rp) })
        }
        Call::SetInteger(a, values) | Call::SetBoolean(a, values) => {
            let vrs: Vec<u32> = a.vrs.iter().map(|v| r.vr(v)).collect();
            int.copy_from_slice(values);
            let (vp, n) = r.arrays(a, &vrs);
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
        Call::State(state_call) => match r.state_call(&what, state_call)? {
            Some(s) => s,
            None => return Ok(()),
        },
        Call::DoStep { t, h, no_set_prior } => {
            let t = r.point(t);
            // SAFETY: plain values.
            let s = Status(unsafe { api.fmi2DoStep(c, t, *h, *no_set_prior) });
            if s == Status::OK {
                r.set_time(t + h);
            }
            s
        }
        // SAFETY: c is NULL or live.
        Call::CancelStep => Status(unsafe { api.fmi2CancelStep(c) }),
        Call::Restart(state) => return r.restart(&what, *state),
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
        Call::ModelExchange {
            which,
            n,
            value,
            ptr: p,
        } => {
            // A valid array holds 16 elements; a longer length comes with NULL only.
            let valid = *p == Ptr::Valid && *n <= 16;
            let mut buffer = [*value; 16];
            let bp = if valid { buffer.as_mut_ptr() } else { ptr::null_mut() };
            let mut info = h::fmi2EventInfo {
                newDiscreteStatesNeeded: 0,
                terminateSimulation: 0,
                nominalsOfContinuousStatesChanged: 0,
                valuesOfContinuousStatesChanged: 0,
                nextEventTimeDefined: 0,
                nextEventTime: 0.0,
            };
            let info_p: *mut h::fmi2EventInfo = if valid { &mut info } else { ptr::null_mut() };
            let (mut enter, mut stop) = (0, 0);
            let enter_p: *mut h::fmi2Boolean = if valid { &mut enter } else { ptr::null_mut() };
            // SAFETY: `c` is NULL or live; each array is NULL or holds 16 >= n elements.
            let s = Status(unsafe {
                match which % 10 {
                    0 => api.fmi2EnterEventMode(c),
                    1 => api.fmi2NewDiscreteStates(c, info_p),
                    2 => api.fmi2EnterContinuousTimeMode(c),
                    3 => api.fmi2CompletedIntegratorStep(c, 1, enter_p, &mut stop),
                    4 => api.fmi2SetTime(c, *value),
                    5 => api.fmi2SetContinuousStates(c, bp, *n),
                    6 => api.fmi2GetDerivatives(c, bp, *n),
                    7 => api.fmi2GetEventIndicators(c, bp, *n),
                    8 => api.fmi2GetContinuousStates(c, bp, *n),
                    _ => api.fmi2GetNominalsOfContinuousStates(c, bp, *n),
                }
            });
            if s == Status::OK && valid && matches!(which % 10, 6 | 8 | 9) {
                prop_assert!(
                    buffer[..*n].iter().all(|x| x.is_finite()),
                    "{what}: non-finite values handed out: {:?}",
                    &buffer[..*n]
                );
            }
            if s == Status::OK && valid && which % 10 == 1 && info.nextEventTimeDefined != 0 {
                prop_assert!(
                    info.nextEventTime.is_finite(),
                    "{what}: nextEventTime {}",
                    info.nextEventTime
                );
            }
            s
        }
    };
    let special = match call {
        Call::State(state_call) => Some(state_call.coverage_name()),
        _ => None,
    };
    count(&format!("{call:?}"), special.as_deref(), status);
    let instance_free = matches!(call, Call::GetTypesPlatform | Call::GetVersion);
    r.check_call(
        &what,
        status,
        instance_free,
        &real[..reals_to_check],
        &int[..booleans_to_check],
    )
}

fn instantiate(r: &mut Runner<Fmu>, args: &InstantiateArgs) -> Result<(), TestCaseError> {
    let guid = match args.guid {
        GuidArg::Valid => Some(r.fmu.guid().to_string()),
        GuidArg::OtherFmu => Some(r.other.guid().to_string()),
        GuidArg::Wrong => Some("{not-the-guid}".to_string()),
        GuidArg::Empty => Some(String::new()),
        GuidArg::Null => None,
    };
    let resource = args.resource.map(|slashes| match slashes {
        0 => "::::".to_string(),
        1 | 3 | 4 => file_uri(&r.fmu.resources_dir(), slashes as usize),
        2 => "http://example.com/x".to_string(),
        _ => r.fmu.resources_dir().to_string_lossy().into_owned(),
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
    let offered = args.fmu_type == h::fmi2Type_fmi2CoSimulation
        || (args.fmu_type == h::fmi2Type_fmi2ModelExchange && r.fmu.md.model_exchange);
    let must_fail = !matches!(args.guid, GuidArg::Valid) || !offered;
    match r.fmu.instantiate_with(&options) {
        Ok(inst) if args.fmu_type == h::fmi2Type_fmi2ModelExchange => {
            // Offered: the instance is freed at once and the sequence goes on with its
            // Co-Simulation instance (whose Reset and steps the runner checks at the end);
            // Model Exchange sequences are fuzzed in model_exchange.rs.
            prop_assert!(!must_fail, "{}: instantiated with {args:?}", r.fmu.model_identifier);
            drop(inst);
            Ok(())
        }
        Ok(inst) => {
            prop_assert!(!must_fail, "{}: instantiated with {args:?}", r.fmu.model_identifier);
            // Frees the previous instance.
            let errors_logged = args.callbacks == Callbacks::Capture;
            r.replace(inst, errors_logged, errors_logged && args.logging_on);
            Ok(())
        }
        Err(log) => r.check_refused_instantiation(&log, args.callbacks, &format!("fmi2Instantiate({args:?})")),
    }
}

fn run_calls(sequence: &Sequence<Call>) -> Result<(), TestCaseError> {
    let mut r = Runner::<Fmu>::start(sequence);
    for call in &sequence.calls {
        run(&mut r, call)?;
    }
    r.finish()
}

proptest! {
    #![proptest_config(config::<Fmu>())]

    /// Random call sequences through the FMI 2.0 C ABI of both FMUs.
    #[test]
    fn fuzz_random_call_sequences(sequence in sequence(call())) {
        run_sequence::<Fmu, _>(&sequence, run_calls)?;
    }
}

/// How deep the fuzzing reaches: every (call, status) pair and how often it occurred, for
/// `FUZZ_CASES` sequences run in this process. Run with
/// `cargo test --release -p abi-conformance --test fuzz -- --ignored --nocapture`.
#[test]
#[ignore = "a report, not a check"]
fn fuzz_coverage_report() {
    coverage_report::<Fmu, _>(sequence(call()), |s| run_sequence::<Fmu, _>(&s, run_calls));
}
