//! The misuse suite (issue 5, item 4): every mistake a master can make through the C
//! ABI of both packaged FMUs. Each case asserts that the process survives, the status is
//! the right one, a log line names the problem, the instance stays in its state (or the
//! documented one), and the getters still return finite values afterwards.

use abi_conformance::fmi_sys::fmi2 as h;
use abi_conformance::*;
use std::ptr;
use std::time::Duration;

// ---------------------------------------------------------------------------------------
// Helpers
// ---------------------------------------------------------------------------------------

fn fresh(fmu: &'static Fmu, state: State) -> Instance {
    let mut inst = fmu.instantiate(&format!("misuse in {state:?}"));
    inst.drive_to(state);
    inst.log().clear();
    inst
}

fn who(inst: &Instance) -> String {
    format!("{} `{}`", inst.fmu.model_identifier, inst.name)
}

/// Every message so far came through our logger with format "%s", a declared category
/// and this instance's name, and none arrived without the componentEnvironment.
fn assert_log_well_formed(inst: &Instance) {
    for r in inst.log().records() {
        assert_eq!(
            r.format,
            "%s",
            "{}: message logged with a format other than \"%s\": {r:?}",
            who(inst)
        );
        assert!(
            DECLARED_CATEGORIES.contains(&r.category.as_str()),
            "{}: undeclared category: {r:?}",
            who(inst)
        );
        assert_eq!(r.instance_name, inst.name, "{}: wrong instanceName in {r:?}", who(inst));
        assert!(r.status.is_defined(), "{}: undefined status in {r:?}", who(inst));
    }
    assert!(
        stray_records().is_empty(),
        "messages without componentEnvironment: {:#?}",
        stray_records()
    );
}

/// An error line whose message contains every needle (case-insensitive).
fn find_error_line(inst: &Instance, needles: &[&str]) -> Option<LogRecord> {
    inst.log().records().into_iter().find(|r| {
        let message = r.message.to_lowercase();
        r.status == Status::ERROR
            && r.category == "logStatusError"
            && needles.iter().all(|n| message.contains(&n.to_lowercase()))
    })
}

/// A refused call: fmi2Error, an error line naming the problem, the state unchanged and
/// the getters still finite.
fn assert_refused(inst: &Instance, status: Status, state: State, needles: &[&str], what: &str) {
    assert_eq!(status, Status::ERROR, "{}: {what} in {state:?}", who(inst));
    assert!(
        find_error_line(inst, needles).is_some(),
        "{}: {what} in {state:?}: no error line containing {needles:?}; log: {:#?}",
        who(inst),
        inst.log().records()
    );
    assert_eq!(
        inst.probe_state(),
        Some(state),
        "{}: {what} changed the state",
        who(inst)
    );
    if state.allows_get() {
        if let Err(e) = inst.check_getters_finite() {
            panic!("{}: after {what} in {state:?}: {e}", who(inst));
        }
    }
    assert_log_well_formed(inst);
}

/// A misuse: its name, the texts its error line must contain, and the raw call.
type Case<'a> = (&'a str, Vec<&'a str>, Box<dyn Fn() -> h::fmi2Status + 'a>);

/// Runs each case on a clean log and asserts it was refused.
fn assert_each_refused(inst: &Instance, state: State, cases: Vec<Case<'_>>) {
    for (what, needles, call) in cases {
        inst.log().clear();
        let status = Status(call());
        assert_refused(inst, status, state, &needles, what);
    }
}

fn assert_finite_after(inst: &Instance, what: &str) {
    if let Err(e) = inst.check_getters_finite() {
        panic!("{}: after {what}: {e}", who(inst));
    }
}

// ---------------------------------------------------------------------------------------
// Every function with a NULL instance, and every function in every state
// ---------------------------------------------------------------------------------------

fn check_null_instance(f: Function) {
    for fmu in both() {
        let status = f.call_with_null_instance(fmu).expect("takes an instance");
        if f == Function::FreeInstance {
            continue; // returns nothing; reaching this line is the test
        }
        assert_eq!(
            status,
            Status::ERROR,
            "{}: {} with c = NULL",
            fmu.model_identifier,
            f.name()
        );
    }
    assert!(stray_records().is_empty(), "{:#?}", stray_records());
}

fn check_wrong_states(f: Function) {
    let mut tested = 0;
    for fmu in both() {
        for state in State::REACHABLE {
            if f.allowed_in(state) != Allowed::No {
                continue;
            }
            let mut inst = fresh(fmu, state);
            let status = f.call_well_formed(&mut inst).expect("takes an instance");
            assert_refused(&inst, status, state, &[f.name(), "illegal call sequence"], f.name());
            tested += 1;
        }
    }
    assert!(
        tested > 0,
        "{} has no forbidden reachable state; remove it from this list",
        f.name()
    );
}

fn check_allowed_states(f: Function) {
    let mut tested = 0;
    for fmu in both() {
        for state in State::REACHABLE {
            let allowed = f.allowed_in(state);
            if allowed == Allowed::No {
                continue;
            }
            let mut inst = fresh(fmu, state);
            let status = f.call_well_formed(&mut inst).expect("takes an instance");
            let context = format!("{}: {} in {state:?}", who(&inst), f.name());
            let refused_for_state = find_error_line(&inst, &["illegal call sequence"]).is_some();
            if allowed == Allowed::Either && status == Status::ERROR && refused_for_state {
                assert_eq!(inst.probe_state(), Some(state), "{context}: refusal changed the state");
                tested += 1;
                continue;
            }
            assert!(
                !refused_for_state,
                "{context}: refused as an illegal call sequence: {:#?}",
                inst.log().records()
            );
            let after = match f.outcome_when_allowed() {
                Outcome::Ok => {
                    assert_eq!(status, Status::OK, "{context}; log: {:#?}", inst.log().records());
                    f.state_after_success(state)
                }
                Outcome::Discard => {
                    assert_eq!(status, Status::DISCARD, "{context}");
                    assert!(
                        inst.log().records().iter().any(|r| r.status == Status::DISCARD),
                        "{context}: Discard without a log line"
                    );
                    state
                }
                Outcome::Unsupported(capability) => {
                    assert_eq!(status, Status::ERROR, "{context}");
                    assert!(
                        find_error_line(&inst, &[f.name(), capability]).is_some(),
                        "{context}: no error line naming {capability}: {:#?}",
                        inst.log().records()
                    );
                    state
                }
            };
            assert_eq!(inst.probe_state(), Some(after), "{context}: wrong state afterwards");
            if after.allows_get() {
                assert_finite_after(&inst, &context);
            }
            assert_log_well_formed(&inst);
            tested += 1;
        }
    }
    assert!(
        tested > 0,
        "{} is allowed in no reachable state; remove it from this list",
        f.name()
    );
}

macro_rules! per_function {
    ($module:ident, $check:ident, [$($test:ident => $f:ident),* $(,)?]) => {
        #[allow(non_snake_case)]
        mod $module {
            use super::*;
            $(
                #[test]
                fn $test() {
                    $check(Function::$f)
                }
            )*
        }
    };
}

per_function!(null_instance, check_null_instance, [
    fmi2SetDebugLogging => SetDebugLogging,
    fmi2FreeInstance => FreeInstance,
    fmi2SetupExperiment => SetupExperiment,
    fmi2EnterInitializationMode => EnterInitializationMode,
    fmi2ExitInitializationMode => ExitInitializationMode,
    fmi2Terminate => Terminate,
    fmi2Reset => Reset,
    fmi2GetReal => GetReal,
    fmi2GetInteger => GetInteger,
    fmi2GetBoolean => GetBoolean,
    fmi2GetString => GetString,
    fmi2SetReal => SetReal,
    fmi2SetInteger => SetInteger,
    fmi2SetBoolean => SetBoolean,
    fmi2SetString => SetString,
    fmi2GetFMUstate => GetFmuState,
    fmi2SetFMUstate => SetFmuState,
    fmi2FreeFMUstate => FreeFmuState,
    fmi2SerializedFMUstateSize => SerializedFmuStateSize,
    fmi2SerializeFMUstate => SerializeFmuState,
    fmi2DeSerializeFMUstate => DeSerializeFmuState,
    fmi2GetDirectionalDerivative => GetDirectionalDerivative,
    fmi2SetRealInputDerivatives => SetRealInputDerivatives,
    fmi2GetRealOutputDerivatives => GetRealOutputDerivatives,
    fmi2DoStep => DoStep,
    fmi2CancelStep => CancelStep,
    fmi2GetStatus => GetStatus,
    fmi2GetRealStatus => GetRealStatus,
    fmi2GetIntegerStatus => GetIntegerStatus,
    fmi2GetBooleanStatus => GetBooleanStatus,
    fmi2GetStringStatus => GetStringStatus,
]);

per_function!(wrong_state, check_wrong_states, [
    fmi2SetupExperiment => SetupExperiment,
    fmi2EnterInitializationMode => EnterInitializationMode,
    fmi2ExitInitializationMode => ExitInitializationMode,
    fmi2Terminate => Terminate,
    fmi2GetReal => GetReal,
    fmi2GetInteger => GetInteger,
    fmi2GetBoolean => GetBoolean,
    fmi2GetString => GetString,
    fmi2SetReal => SetReal,
    fmi2SetInteger => SetInteger,
    fmi2SetBoolean => SetBoolean,
    fmi2SetString => SetString,
    fmi2GetDirectionalDerivative => GetDirectionalDerivative,
    fmi2SetRealInputDerivatives => SetRealInputDerivatives,
    fmi2GetRealOutputDerivatives => GetRealOutputDerivatives,
    fmi2DoStep => DoStep,
    fmi2CancelStep => CancelStep,
    fmi2GetStatus => GetStatus,
    fmi2GetRealStatus => GetRealStatus,
    fmi2GetIntegerStatus => GetIntegerStatus,
    fmi2GetBooleanStatus => GetBooleanStatus,
    fmi2GetStringStatus => GetStringStatus,
]);

per_function!(allowed_state, check_allowed_states, [
    fmi2SetDebugLogging => SetDebugLogging,
    fmi2SetupExperiment => SetupExperiment,
    fmi2EnterInitializationMode => EnterInitializationMode,
    fmi2ExitInitializationMode => ExitInitializationMode,
    fmi2Terminate => Terminate,
    fmi2Reset => Reset,
    fmi2GetReal => GetReal,
    fmi2GetInteger => GetInteger,
    fmi2GetBoolean => GetBoolean,
    fmi2GetString => GetString,
    fmi2SetReal => SetReal,
    fmi2SetInteger => SetInteger,
    fmi2SetBoolean => SetBoolean,
    fmi2SetString => SetString,
    fmi2GetFMUstate => GetFmuState,
    fmi2SetFMUstate => SetFmuState,
    fmi2FreeFMUstate => FreeFmuState,
    fmi2SerializedFMUstateSize => SerializedFmuStateSize,
    fmi2SerializeFMUstate => SerializeFmuState,
    fmi2DeSerializeFMUstate => DeSerializeFmuState,
    fmi2GetDirectionalDerivative => GetDirectionalDerivative,
    fmi2SetRealInputDerivatives => SetRealInputDerivatives,
    fmi2GetRealOutputDerivatives => GetRealOutputDerivatives,
    fmi2DoStep => DoStep,
    fmi2GetStatus => GetStatus,
    fmi2GetRealStatus => GetRealStatus,
    fmi2GetIntegerStatus => GetIntegerStatus,
    fmi2GetBooleanStatus => GetBooleanStatus,
    fmi2GetStringStatus => GetStringStatus,
]);

#[test]
fn every_co_simulation_function_is_covered_by_the_state_table_lists() {
    // The lists above name 31, 22 and 29 functions; this guards against a function
    // silently missing from the table itself.
    assert_eq!(Function::ALL.len(), 34);
    let names: std::collections::HashSet<&str> = Function::ALL.iter().map(|f| f.name()).collect();
    assert_eq!(names.len(), 34, "duplicate names in Function::ALL");
}

#[test]
fn get_types_platform_and_version_answer_default_and_2_0() {
    for fmu in both() {
        // SAFETY: no arguments; the FMU returns static strings.
        let (platform, version) = unsafe {
            (
                std::ffi::CStr::from_ptr(fmu.api.fmi2GetTypesPlatform()),
                std::ffi::CStr::from_ptr(fmu.api.fmi2GetVersion()),
            )
        };
        assert_eq!(platform.to_str(), Ok("default"), "{}", fmu.model_identifier);
        assert_eq!(version.to_str(), Ok("2.0"), "{}", fmu.model_identifier);
    }
}

#[test]
fn free_instance_in_every_reachable_state_returns() {
    for fmu in both() {
        for state in State::REACHABLE {
            let inst = fresh(fmu, state);
            let (s, _) = inst.get_fmu_state();
            assert!(s == Status::OK || state == State::Error, "{}", who(&inst));
            drop(inst); // fmi2FreeInstance, with an FMU state still held by the instance
        }
    }
}

// ---------------------------------------------------------------------------------------
// NULL arrays and pointers with n > 0
// ---------------------------------------------------------------------------------------

#[test]
fn null_value_reference_array_with_nvr_above_zero_is_refused() {
    for fmu in both() {
        let inst = fresh(fmu, State::StepComplete);
        let (c, api) = (inst.c(), inst.api());
        let real = std::cell::RefCell::new([0.0; 2]);
        let int = std::cell::RefCell::new([0; 2]);
        let string = std::cell::RefCell::new([ptr::null::<std::ffi::c_char>(); 2]);
        let empty = [c"".as_ptr(); 2];
        let needles = |f| vec![f, "vr", "NULL"];
        // SAFETY (every case): vr is NULL on purpose; the value arrays hold nvr = 2 elements.
        let cases: Vec<Case> = vec![
            (
                "fmi2GetReal",
                needles("fmi2GetReal"),
                Box::new(|| unsafe { api.fmi2GetReal(c, ptr::null(), 2, real.borrow_mut().as_mut_ptr()) }),
            ),
            (
                "fmi2GetInteger",
                needles("fmi2GetInteger"),
                Box::new(|| unsafe { api.fmi2GetInteger(c, ptr::null(), 2, int.borrow_mut().as_mut_ptr()) }),
            ),
            (
                "fmi2GetBoolean",
                needles("fmi2GetBoolean"),
                Box::new(|| unsafe { api.fmi2GetBoolean(c, ptr::null(), 2, int.borrow_mut().as_mut_ptr()) }),
            ),
            (
                "fmi2GetString",
                needles("fmi2GetString"),
                Box::new(|| unsafe { api.fmi2GetString(c, ptr::null(), 2, string.borrow_mut().as_mut_ptr()) }),
            ),
            (
                "fmi2SetReal",
                needles("fmi2SetReal"),
                Box::new(|| unsafe { api.fmi2SetReal(c, ptr::null(), 2, real.borrow().as_ptr()) }),
            ),
            (
                "fmi2SetInteger",
                needles("fmi2SetInteger"),
                Box::new(|| unsafe { api.fmi2SetInteger(c, ptr::null(), 2, int.borrow().as_ptr()) }),
            ),
            (
                "fmi2SetBoolean",
                needles("fmi2SetBoolean"),
                Box::new(|| unsafe { api.fmi2SetBoolean(c, ptr::null(), 2, int.borrow().as_ptr()) }),
            ),
            (
                "fmi2SetString",
                needles("fmi2SetString"),
                Box::new(|| unsafe { api.fmi2SetString(c, ptr::null(), 2, empty.as_ptr()) }),
            ),
        ];
        assert_each_refused(&inst, State::StepComplete, cases);
    }
}

#[test]
fn null_value_array_with_nvr_above_zero_is_refused() {
    for fmu in both() {
        let inst = fresh(fmu, State::StepComplete);
        let (c, api) = (inst.c(), inst.api());
        let md = inst.md();
        let real_vr = [md.value_references(Kind::Real)[0]];
        let int_vr = [md.value_references(Kind::Integer)[0]];
        let any_vr = [0u32];
        let needles = |f| vec![f, "value", "NULL"];
        // SAFETY (every case): value is NULL on purpose; vr holds nvr = 1 element.
        let cases: Vec<Case> = vec![
            (
                "fmi2GetReal",
                needles("fmi2GetReal"),
                Box::new(|| unsafe { api.fmi2GetReal(c, real_vr.as_ptr(), 1, ptr::null_mut()) }),
            ),
            (
                "fmi2GetInteger",
                needles("fmi2GetInteger"),
                Box::new(|| unsafe { api.fmi2GetInteger(c, int_vr.as_ptr(), 1, ptr::null_mut()) }),
            ),
            (
                "fmi2GetBoolean",
                needles("fmi2GetBoolean"),
                Box::new(|| unsafe { api.fmi2GetBoolean(c, any_vr.as_ptr(), 1, ptr::null_mut()) }),
            ),
            (
                "fmi2GetString",
                needles("fmi2GetString"),
                Box::new(|| unsafe { api.fmi2GetString(c, any_vr.as_ptr(), 1, ptr::null_mut()) }),
            ),
            (
                "fmi2SetReal",
                needles("fmi2SetReal"),
                Box::new(|| unsafe { api.fmi2SetReal(c, real_vr.as_ptr(), 1, ptr::null()) }),
            ),
            (
                "fmi2SetInteger",
                needles("fmi2SetInteger"),
                Box::new(|| unsafe { api.fmi2SetInteger(c, int_vr.as_ptr(), 1, ptr::null()) }),
            ),
            (
                "fmi2SetBoolean",
                needles("fmi2SetBoolean"),
                Box::new(|| unsafe { api.fmi2SetBoolean(c, any_vr.as_ptr(), 1, ptr::null()) }),
            ),
            (
                "fmi2SetString",
                needles("fmi2SetString"),
                Box::new(|| unsafe { api.fmi2SetString(c, any_vr.as_ptr(), 1, ptr::null()) }),
            ),
        ];
        assert_each_refused(&inst, State::StepComplete, cases);
    }
}

#[test]
fn impossible_array_length_with_null_arrays_is_refused() {
    for fmu in both() {
        let inst = fresh(fmu, State::StepComplete);
        // SAFETY: NULL arrays with an absurd length; the FMU must refuse before reading.
        let status = unsafe {
            inst.api()
                .fmi2GetReal(inst.c(), ptr::null(), usize::MAX, ptr::null_mut())
        };
        assert_refused(
            &inst,
            Status(status),
            State::StepComplete,
            &["fmi2GetReal"],
            "nvr = usize::MAX",
        );
    }
}

#[test]
fn null_categories_with_n_above_zero_are_refused() {
    for fmu in both() {
        let inst = fresh(fmu, State::StepComplete);
        // SAFETY: categories is NULL on purpose.
        let status = unsafe { inst.api().fmi2SetDebugLogging(inst.c(), 1, 2, ptr::null()) };
        assert_refused(
            &inst,
            Status(status),
            State::StepComplete,
            &["fmi2SetDebugLogging", "NULL"],
            "NULL categories",
        );
        inst.log().clear();
        let with_null_entry: [h::fmi2String; 2] = [c"logEvents".as_ptr(), ptr::null()];
        // SAFETY: a valid array of two pointers, the second NULL on purpose.
        let status = unsafe { inst.api().fmi2SetDebugLogging(inst.c(), 1, 2, with_null_entry.as_ptr()) };
        assert_refused(
            &inst,
            Status(status),
            State::StepComplete,
            &["fmi2SetDebugLogging", "NULL"],
            "a NULL category",
        );
    }
}

#[test]
fn null_fmu_state_slots_and_buffers_are_refused() {
    for fmu in both() {
        let inst = fresh(fmu, State::StepComplete);
        let (c, api) = (inst.c(), inst.api());
        let (s, state) = inst.get_fmu_state();
        assert_eq!(s, Status::OK);
        let (_, bytes) = inst.serialize_fmu_state(state);
        let slot = std::cell::Cell::new(ptr::null_mut::<std::ffi::c_void>());
        let needles = |f| vec![f, "NULL"];
        // SAFETY (every case): the NULL pointers are on purpose; everything else is valid.
        let cases: Vec<Case> = vec![
            (
                "fmi2GetFMUstate",
                needles("fmi2GetFMUstate"),
                Box::new(|| unsafe { api.fmi2GetFMUstate(c, ptr::null_mut()) }),
            ),
            (
                "fmi2FreeFMUstate",
                needles("fmi2FreeFMUstate"),
                Box::new(|| unsafe { api.fmi2FreeFMUstate(c, ptr::null_mut()) }),
            ),
            (
                "fmi2SerializedFMUstateSize",
                needles("fmi2SerializedFMUstateSize"),
                Box::new(|| unsafe { api.fmi2SerializedFMUstateSize(c, state, ptr::null_mut()) }),
            ),
            (
                "fmi2SerializeFMUstate",
                needles("fmi2SerializeFMUstate"),
                Box::new(|| unsafe { api.fmi2SerializeFMUstate(c, state, ptr::null_mut(), bytes.len()) }),
            ),
            (
                "fmi2DeSerializeFMUstate with a NULL buffer",
                needles("fmi2DeSerializeFMUstate"),
                Box::new(|| unsafe { api.fmi2DeSerializeFMUstate(c, ptr::null(), bytes.len(), slot.as_ptr()) }),
            ),
            (
                "fmi2DeSerializeFMUstate with a NULL state slot",
                needles("fmi2DeSerializeFMUstate"),
                Box::new(|| unsafe {
                    api.fmi2DeSerializeFMUstate(c, bytes.as_ptr() as *const h::fmi2Byte, bytes.len(), ptr::null_mut())
                }),
            ),
        ];
        assert_each_refused(&inst, State::StepComplete, cases);
        assert!(
            slot.get().is_null(),
            "{}: a refused fmi2DeSerializeFMUstate wrote a state",
            who(&inst)
        );
    }
}

#[test]
fn null_status_value_pointers_are_refused() {
    for fmu in both() {
        let inst = fresh(fmu, State::StepComplete);
        let (c, api) = (inst.c(), inst.api());
        let needles = |f| vec![f, "NULL"];
        // SAFETY (every case): the value pointers are NULL on purpose.
        let cases: Vec<Case> = vec![
            (
                "fmi2GetStatus",
                needles("fmi2GetStatus"),
                Box::new(|| unsafe { api.fmi2GetStatus(c, h::fmi2StatusKind_fmi2DoStepStatus, ptr::null_mut()) }),
            ),
            (
                "fmi2GetRealStatus",
                needles("fmi2GetRealStatus"),
                Box::new(|| unsafe {
                    api.fmi2GetRealStatus(c, h::fmi2StatusKind_fmi2LastSuccessfulTime, ptr::null_mut())
                }),
            ),
            (
                "fmi2GetIntegerStatus",
                needles("fmi2GetIntegerStatus"),
                Box::new(|| unsafe {
                    api.fmi2GetIntegerStatus(c, h::fmi2StatusKind_fmi2DoStepStatus, ptr::null_mut())
                }),
            ),
            (
                "fmi2GetBooleanStatus",
                needles("fmi2GetBooleanStatus"),
                Box::new(|| unsafe { api.fmi2GetBooleanStatus(c, h::fmi2StatusKind_fmi2Terminated, ptr::null_mut()) }),
            ),
            (
                "fmi2GetStringStatus",
                needles("fmi2GetStringStatus"),
                Box::new(|| unsafe {
                    api.fmi2GetStringStatus(c, h::fmi2StatusKind_fmi2PendingStatus, ptr::null_mut())
                }),
            ),
        ];
        assert_each_refused(&inst, State::StepComplete, cases);
    }
}

// ---------------------------------------------------------------------------------------
// Value references and what may be set
// ---------------------------------------------------------------------------------------

#[test]
fn unknown_value_references_are_refused_by_every_getter_and_setter() {
    for fmu in both() {
        let inst = fresh(fmu, State::StepComplete);
        let md = inst.md();
        let (c, api) = (inst.c(), inst.api());
        let number = |kind| md.unknown_value_reference(kind).to_string();
        let (real_vr, int_vr, bool_vr, string_vr) = (
            [md.unknown_value_reference(Kind::Real)],
            [md.unknown_value_reference(Kind::Integer)],
            [md.unknown_value_reference(Kind::Boolean)],
            [md.unknown_value_reference(Kind::String)],
        );
        let (nr, ni, nb, ns) = (
            number(Kind::Real),
            number(Kind::Integer),
            number(Kind::Boolean),
            number(Kind::String),
        );
        let real = std::cell::RefCell::new([0.0]);
        let int = std::cell::RefCell::new([0]);
        let string = std::cell::RefCell::new([ptr::null::<std::ffi::c_char>()]);
        let empty = [c"".as_ptr()];
        // SAFETY (every case): valid one-element arrays; the value reference is the misuse.
        let cases: Vec<Case> = vec![
            (
                "fmi2GetReal",
                vec!["fmi2GetReal", &nr],
                Box::new(|| unsafe { api.fmi2GetReal(c, real_vr.as_ptr(), 1, real.borrow_mut().as_mut_ptr()) }),
            ),
            (
                "fmi2SetReal",
                vec!["fmi2SetReal", &nr],
                Box::new(|| unsafe { api.fmi2SetReal(c, real_vr.as_ptr(), 1, real.borrow().as_ptr()) }),
            ),
            (
                "fmi2GetInteger",
                vec!["fmi2GetInteger", &ni],
                Box::new(|| unsafe { api.fmi2GetInteger(c, int_vr.as_ptr(), 1, int.borrow_mut().as_mut_ptr()) }),
            ),
            (
                "fmi2SetInteger",
                vec!["fmi2SetInteger", &ni],
                Box::new(|| unsafe { api.fmi2SetInteger(c, int_vr.as_ptr(), 1, int.borrow().as_ptr()) }),
            ),
            (
                "fmi2GetBoolean",
                vec!["fmi2GetBoolean", &nb],
                Box::new(|| unsafe { api.fmi2GetBoolean(c, bool_vr.as_ptr(), 1, int.borrow_mut().as_mut_ptr()) }),
            ),
            (
                "fmi2SetBoolean",
                vec!["fmi2SetBoolean", &nb],
                Box::new(|| unsafe { api.fmi2SetBoolean(c, bool_vr.as_ptr(), 1, int.borrow().as_ptr()) }),
            ),
            (
                "fmi2GetString",
                vec!["fmi2GetString", &ns],
                Box::new(|| unsafe { api.fmi2GetString(c, string_vr.as_ptr(), 1, string.borrow_mut().as_mut_ptr()) }),
            ),
            (
                "fmi2SetString",
                vec!["fmi2SetString", &ns],
                Box::new(|| unsafe { api.fmi2SetString(c, string_vr.as_ptr(), 1, empty.as_ptr()) }),
            ),
        ];
        assert_each_refused(&inst, State::StepComplete, cases);
    }
}

#[test]
fn a_value_reference_of_another_type_is_refused() {
    for fmu in both() {
        let inst = fresh(fmu, State::StepComplete);
        let md = inst.md();
        let integers = md.value_references(Kind::Integer);
        // A Real value reference that no Integer has.
        let vr = md
            .value_references(Kind::Real)
            .into_iter()
            .find(|vr| !integers.contains(vr))
            .expect("a Real-only value reference");
        let (s, _) = inst.get_integer(&[vr]);
        assert_refused(
            &inst,
            s,
            State::StepComplete,
            &["fmi2GetInteger", &vr.to_string()],
            "GetInteger of a Real",
        );
    }
}

#[test]
fn a_set_with_one_unknown_value_reference_changes_nothing() {
    for fmu in both() {
        let inst = fresh(fmu, State::StepComplete);
        let md = inst.md();
        let input = md.of_kind(Kind::Real).find(|v| v.is_input()).expect("a Real input");
        let unknown = md.unknown_value_reference(Kind::Real);
        let (_, before) = inst.get_real(&[input.value_reference]);
        let s = inst.set_real(&[input.value_reference, unknown], &[0.125, 1.0]);
        assert_refused(
            &inst,
            s,
            State::StepComplete,
            &["fmi2SetReal", &unknown.to_string()],
            "partial SetReal",
        );
        let (_, after) = inst.get_real(&[input.value_reference]);
        assert_eq!(
            before[0].to_bits(),
            after[0].to_bits(),
            "{}: {} was changed",
            who(&inst),
            input.name
        );
    }
}

#[test]
fn fixed_parameters_cannot_be_set_after_initialization() {
    for fmu in both() {
        let inst = fresh(fmu, State::StepComplete);
        let md = inst.md();
        let mut checked = 0;
        for v in md.variables.iter().filter(|v| v.is_fixed_parameter()) {
            let (status, before, after) = match v.kind {
                Kind::Real => {
                    let (_, before) = inst.get_real(&[v.value_reference]);
                    let s = inst.set_real(&[v.value_reference], &[before[0] * 1.5 + 1.0]);
                    let (_, after) = inst.get_real(&[v.value_reference]);
                    (s, before[0].to_bits(), after[0].to_bits())
                }
                Kind::Integer => {
                    let (_, before) = inst.get_integer(&[v.value_reference]);
                    let candidate = if before[0] == v.min.unwrap_or(0.0) as i32 {
                        before[0] + 1
                    } else {
                        before[0] - 1
                    };
                    let s = inst.set_integer(&[v.value_reference], &[candidate]);
                    let (_, after) = inst.get_integer(&[v.value_reference]);
                    (s, before[0] as u64, after[0] as u64)
                }
                Kind::Boolean => {
                    let (_, before) = inst.get_boolean(&[v.value_reference]);
                    let s = inst.set_boolean(&[v.value_reference], &[1 - before[0]]);
                    let (_, after) = inst.get_boolean(&[v.value_reference]);
                    (s, before[0] as u64, after[0] as u64)
                }
                _ => continue,
            };
            assert_refused(
                &inst,
                status,
                State::StepComplete,
                &[&v.name, "after initialization"],
                &v.name,
            );
            assert_eq!(before, after, "{}: {} changed although refused", who(&inst), v.name);
            inst.log().clear();
            checked += 1;
        }
        assert!(checked > 10, "{}: only {checked} fixed parameters", who(&inst));
    }
}

#[test]
fn outputs_and_calculated_parameters_cannot_be_set() {
    for fmu in both() {
        for state in [State::Instantiated, State::StepComplete] {
            let inst = fresh(fmu, state);
            let md = inst.md();
            for v in md
                .of_kind(Kind::Real)
                .filter(|v| v.is_output() || v.causality == "calculatedParameter")
                .take(6)
            {
                let s = inst.set_real(&[v.value_reference], &[0.5]);
                assert_refused(&inst, s, state, &["fmi2SetReal", &v.name, "cannot be set"], &v.name);
                inst.log().clear();
            }
        }
    }
}

// ---------------------------------------------------------------------------------------
// Communication steps and points
// ---------------------------------------------------------------------------------------

fn check_bad_step_size(h: f64) {
    for fmu in both() {
        let mut inst = fresh(fmu, State::StepComplete);
        let t = inst.time;
        let s = inst.do_step(h);
        assert_refused(
            &inst,
            s,
            State::StepComplete,
            &["fmi2DoStep", "communicationStepSize"],
            &format!("h = {h}"),
        );
        assert_eq!(inst.time, t);
        assert_eq!(
            inst.do_step(STEP),
            Status::OK,
            "{}: a good step after h = {h}",
            who(&inst)
        );
    }
}

#[test]
fn do_step_with_zero_h_is_refused() {
    check_bad_step_size(0.0);
}

#[test]
fn do_step_with_negative_h_is_refused() {
    check_bad_step_size(-STEP);
}

#[test]
fn do_step_with_nan_h_is_refused() {
    check_bad_step_size(f64::NAN);
}

#[test]
fn do_step_with_infinite_h_is_refused() {
    check_bad_step_size(f64::INFINITY);
}

/// Error or completion, never a hang: the call runs under a 60 s guard.
fn check_extreme_step_size(h: f64) {
    for fmu in both() {
        let inst = fresh(fmu, State::StepComplete);
        let t = inst.time;
        let inst = within(
            Duration::from_secs(60),
            &format!("{} fmi2DoStep(h = {h:e})", fmu.model_identifier),
            move || {
                let s = inst.do_step_at(t, h);
                (inst, s)
            },
        );
        let (inst, status) = inst;
        match status {
            Status::OK => assert_eq!(inst.probe_state(), Some(State::StepComplete)),
            Status::ERROR => {
                assert!(
                    find_error_line(&inst, &["fmi2DoStep"]).is_some(),
                    "{}: h = {h:e} refused without a log line: {:#?}",
                    who(&inst),
                    inst.log().records()
                );
                let state = inst.probe_state();
                assert!(
                    matches!(state, Some(State::StepComplete | State::Error)),
                    "{}: h = {h:e} left {state:?}",
                    who(&inst)
                );
            }
            other => panic!("{}: h = {h:e} returned {other:?}", who(&inst)),
        }
        assert_finite_after(&inst, &format!("h = {h:e}"));
        assert_log_well_formed(&inst);
    }
}

#[test]
fn do_step_with_h_of_1e9_s_errors_or_completes_without_hanging() {
    check_extreme_step_size(1e9);
}

#[test]
fn do_step_with_h_below_the_time_resolution_errors_or_completes() {
    check_extreme_step_size(1e-300);
}

#[test]
fn do_step_at_a_communication_point_that_does_not_match_is_refused() {
    for fmu in both() {
        for offset in [0.5, -STEP, 1e-6] {
            let mut inst = fresh(fmu, State::StepComplete);
            let s = inst.do_step_at(inst.time + offset, STEP);
            assert_refused(
                &inst,
                s,
                State::StepComplete,
                &["fmi2DoStep", "does not match"],
                &format!("t + {offset}"),
            );
            assert_eq!(
                inst.do_step(STEP),
                Status::OK,
                "{}: the right point afterwards",
                who(&inst)
            );
        }
        let inst = fresh(fmu, State::StepComplete);
        let s = inst.do_step_at(f64::NAN, STEP);
        assert_refused(
            &inst,
            s,
            State::StepComplete,
            &["fmi2DoStep", "currentCommunicationPoint"],
            "t = NaN",
        );
    }
}

#[test]
fn do_step_accepts_a_communication_point_off_by_rounding() {
    for fmu in both() {
        let mut inst = fresh(fmu, State::StepComplete);
        // 0.003 accumulated as 0.001 + 0.001 + 0.001 versus 3 * 0.001: a few ulps apart.
        let t = inst.time * (1.0 + 4.0 * f64::EPSILON);
        assert_eq!(
            inst.do_step_at(t, STEP),
            Status::OK,
            "{}: {:#?}",
            who(&inst),
            inst.log().records()
        );
        inst.time = t + STEP;
        assert_eq!(inst.do_step(STEP), Status::OK, "{}", who(&inst));
    }
}

#[test]
fn do_step_past_the_stop_time_is_refused() {
    for fmu in both() {
        let mut inst = fmu.instantiate("stop time");
        assert_eq!(inst.setup_experiment(0.0, Some(2.5 * STEP)), Status::OK);
        assert_eq!(inst.enter_initialization_mode(), Status::OK);
        assert_eq!(inst.exit_initialization_mode(), Status::OK);
        assert_eq!(inst.do_step(STEP), Status::OK);
        assert_eq!(inst.do_step(STEP), Status::OK);
        inst.log().clear();
        let s = inst.do_step(STEP);
        assert_refused(
            &inst,
            s,
            State::StepComplete,
            &["fmi2DoStep", "stop time"],
            "a step past stopTime",
        );
    }
}

#[test]
fn setup_experiment_with_inconsistent_times_is_refused() {
    for fmu in both() {
        let inst = fresh(fmu, State::Instantiated);
        let (c, api) = (inst.c(), inst.api());
        // SAFETY (every case): a live component and plain values.
        let cases: Vec<Case> = vec![
            (
                "stop before start",
                vec!["fmi2SetupExperiment", "stopTime"],
                Box::new(|| unsafe { api.fmi2SetupExperiment(c, 0, 0.0, 1.0, 1, 0.5) }),
            ),
            (
                "NaN start",
                vec!["fmi2SetupExperiment", "startTime"],
                Box::new(|| unsafe { api.fmi2SetupExperiment(c, 0, 0.0, f64::NAN, 0, 0.0) }),
            ),
            (
                "infinite start",
                vec!["fmi2SetupExperiment", "startTime"],
                Box::new(|| unsafe { api.fmi2SetupExperiment(c, 0, 0.0, f64::INFINITY, 0, 0.0) }),
            ),
            (
                "NaN stop",
                vec!["fmi2SetupExperiment", "stopTime"],
                Box::new(|| unsafe { api.fmi2SetupExperiment(c, 0, 0.0, 0.0, 1, f64::NAN) }),
            ),
            (
                "negative tolerance",
                vec!["fmi2SetupExperiment", "tolerance"],
                Box::new(|| unsafe { api.fmi2SetupExperiment(c, 1, -1e-6, 0.0, 0, 0.0) }),
            ),
        ];
        assert_each_refused(&inst, State::Instantiated, cases);
    }
}

// ---------------------------------------------------------------------------------------
// Non-finite inputs and out-of-range parameters
// ---------------------------------------------------------------------------------------

#[test]
fn nan_and_infinite_inputs_are_refused_and_change_nothing() {
    for fmu in both() {
        let mut inst = fresh(fmu, State::StepComplete);
        let inputs: Vec<Variable> = inst
            .md()
            .of_kind(Kind::Real)
            .filter(|v| v.is_input())
            .cloned()
            .collect();
        assert!(!inputs.is_empty());
        for v in &inputs {
            for bad in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
                let (_, before) = inst.get_real(&[v.value_reference]);
                let s = inst.set_real(&[v.value_reference], &[bad]);
                assert_refused(
                    &inst,
                    s,
                    State::StepComplete,
                    &[&v.name, "not a finite number"],
                    &format!("{} = {bad}", v.name),
                );
                let (_, after) = inst.get_real(&[v.value_reference]);
                assert_eq!(
                    before[0].to_bits(),
                    after[0].to_bits(),
                    "{}: {} changed",
                    who(&inst),
                    v.name
                );
                inst.log().clear();
            }
        }
        assert_eq!(
            inst.do_step(STEP),
            Status::OK,
            "{}: a step after the refused inputs",
            who(&inst)
        );
        assert_finite_after(&inst, "the refused inputs and a step");
    }
}

#[test]
fn nan_parameters_are_refused_before_initialization() {
    for fmu in both() {
        let inst = fresh(fmu, State::Instantiated);
        let name = if fmu.is_plant() { "body.mass" } else { "nominal.mass" };
        let s = inst.set_real_by_name(name, f64::NAN);
        assert_refused(
            &inst,
            s,
            State::Instantiated,
            &[name, "not a finite number"],
            "NaN parameter",
        );
    }
}

/// An out-of-range parameter is refused either by the setter (when the variable declares
/// min/max) or at fmi2ExitInitializationMode, which then leaves the instance in
/// Initialization Mode so that the master can correct the value and retry.
fn check_out_of_range_parameter(fmu: &'static Fmu, name: &str, bad: f64) {
    let mut inst = fresh(fmu, State::InitializationMode);
    let v = inst.md().variable(name).clone();
    let set = |inst: &Instance, x: f64| match v.kind {
        Kind::Real => inst.set_real(&[v.value_reference], &[x]),
        Kind::Integer => inst.set_integer(&[v.value_reference], &[x as i32]),
        _ => unreachable!("numeric parameters only"),
    };
    let s = set(&inst, bad);
    if s == Status::ERROR {
        assert_refused(&inst, s, State::InitializationMode, &[name], &format!("{name} = {bad}"));
    } else {
        assert_eq!(s, Status::OK, "{}: {name} = {bad}", who(&inst));
        let s = inst.exit_initialization_mode();
        assert_refused(
            &inst,
            s,
            State::InitializationMode,
            &["fmi2ExitInitializationMode", name],
            &format!("ExitInitializationMode with {name} = {bad}"),
        );
        let start = match v.kind {
            Kind::Real => v.start_real(),
            _ => v.start_integer().map(f64::from),
        }
        .expect("parameters carry a start value");
        assert_eq!(set(&inst, start), Status::OK, "{}: restore {name}", who(&inst));
    }
    assert_eq!(
        inst.exit_initialization_mode(),
        Status::OK,
        "{}: ExitInitializationMode after correcting {name}: {:#?}",
        who(&inst),
        inst.log().records()
    );
    assert_eq!(inst.do_step(STEP), Status::OK);
    assert_finite_after(&inst, name);
}

#[test]
fn plant_negative_mass_is_refused() {
    check_out_of_range_parameter(plant(), "body.mass", -1000.0);
}

#[test]
fn plant_zero_mass_is_refused() {
    check_out_of_range_parameter(plant(), "body.mass", 0.0);
}

#[test]
fn plant_road_correlation_above_one_is_refused() {
    check_out_of_range_parameter(plant(), "road.correlation", 1.5);
    check_out_of_range_parameter(plant(), "road.correlation", -1.01);
}

#[test]
fn plant_zero_solver_step_is_refused() {
    check_out_of_range_parameter(plant(), "solver.step", 0.0);
    check_out_of_range_parameter(plant(), "solver.step", -1e-3);
}

#[test]
fn plant_bad_road_source_is_refused() {
    check_out_of_range_parameter(plant(), "road.source", 5.0);
    check_out_of_range_parameter(plant(), "road.source", -1.0);
}

#[test]
fn plant_load_ratio_of_minus_one_is_refused() {
    check_out_of_range_parameter(plant(), "load.ratio", -1.0);
}

#[test]
fn controller_bad_mode_is_refused() {
    check_out_of_range_parameter(controller(), "mode", 7.0);
    check_out_of_range_parameter(controller(), "mode", -1.0);
    check_out_of_range_parameter(controller(), "reference.mode", 3.0);
}

#[test]
fn controller_zero_step_is_refused() {
    check_out_of_range_parameter(controller(), "controller.step", 0.0);
}

#[test]
fn controller_negative_nominal_mass_is_refused() {
    check_out_of_range_parameter(controller(), "nominal.mass", -1.0);
}

#[test]
fn controller_zero_rbf_nodes_is_refused() {
    check_out_of_range_parameter(controller(), "rbf.nodesPerAxis", 0.0);
}

// ---------------------------------------------------------------------------------------
// Instantiation
// ---------------------------------------------------------------------------------------

fn assert_instantiation_refused(fmu: &'static Fmu, options: &InstantiateOptions, needles: &[&str], what: &str) {
    match fmu.instantiate_with(options) {
        Ok(_) => panic!("{}: {what} was accepted", fmu.model_identifier),
        Err(log) => {
            let found = log.iter().any(|r| {
                let m = r.message.to_lowercase();
                r.status == Status::ERROR && r.format == "%s" && needles.iter().all(|n| m.contains(&n.to_lowercase()))
            });
            assert!(
                found,
                "{}: {what}: no error line containing {needles:?}: {log:#?}",
                fmu.model_identifier
            );
        }
    }
    assert!(stray_records().is_empty(), "{:#?}", stray_records());
}

#[test]
fn instantiate_with_a_wrong_guid_returns_null_and_logs() {
    for fmu in both() {
        let mut options = fmu.options("wrong guid");
        options.guid = Some("{00000000-0000-0000-0000-000000000000}".into());
        assert_instantiation_refused(fmu, &options, &["fmi2Instantiate", "GUID"], "a wrong GUID");
        options.guid = Some(String::new());
        assert_instantiation_refused(fmu, &options, &["fmi2Instantiate", "GUID"], "an empty GUID");
        options.guid = None;
        assert_instantiation_refused(fmu, &options, &["fmi2Instantiate", "GUID"], "a NULL GUID");
        // The GUID of the other FMU.
        let other = if fmu.is_plant() { controller() } else { plant() };
        options.guid = Some(other.guid().to_string());
        assert_instantiation_refused(fmu, &options, &["fmi2Instantiate", "GUID"], "the other FMU's GUID");
    }
}

#[test]
fn instantiate_for_model_exchange_returns_null_and_logs() {
    for fmu in both() {
        let mut options = fmu.options("model exchange");
        options.fmu_type = h::fmi2Type_fmi2ModelExchange;
        assert_instantiation_refused(
            fmu,
            &options,
            &["fmi2Instantiate", "Co-Simulation"],
            "fmuType ModelExchange",
        );
        options.fmu_type = 77;
        assert_instantiation_refused(fmu, &options, &["fmi2Instantiate", "fmuType"], "fmuType 77");
    }
}

#[test]
fn instantiate_with_a_null_instance_name_returns_null_and_logs() {
    for fmu in both() {
        let mut options = fmu.options("");
        options.name = None;
        assert_instantiation_refused(
            fmu,
            &options,
            &["fmi2Instantiate", "instanceName"],
            "a NULL instanceName",
        );
    }
}

/// A master without a logger: instantiation works and every misuse still returns the
/// right status without a crash.
fn check_without_logger(callbacks: Callbacks) {
    for fmu in both() {
        let mut options = fmu.options("no logger");
        options.callbacks = callbacks;
        let mut inst = fmu.instantiate_with(&options).unwrap_or_else(|_| {
            panic!(
                "{}: instantiation without logger ({callbacks:?}) failed",
                fmu.model_identifier
            )
        });
        assert_eq!(inst.do_step(STEP), Status::ERROR, "illegal call sequence");
        inst.drive_to(State::StepComplete);
        assert_eq!(inst.do_step(0.0), Status::ERROR);
        assert_eq!(inst.do_step_at(inst.time + 1.0, STEP), Status::ERROR);
        assert_eq!(
            inst.set_real(&[inst.md().unknown_value_reference(Kind::Real)], &[1.0]),
            Status::ERROR
        );
        let input = inst
            .md()
            .of_kind(Kind::Real)
            .find(|v| v.is_input())
            .expect("an input")
            .value_reference;
        assert_eq!(inst.set_real(&[input], &[f64::NAN]), Status::ERROR);
        assert_eq!(inst.set_debug_logging(true, &["noSuchCategory"]), Status::ERROR);
        assert_eq!(inst.do_step(STEP), Status::OK);
        inst.check_getters_finite()
            .unwrap_or_else(|e| panic!("{}: {e}", fmu.model_identifier));
        assert!(
            inst.log().is_empty(),
            "{callbacks:?}: the FMU found a logger: {:#?}",
            inst.log().records()
        );
        // A failing instantiation without a logger.
        options.guid = Some("{wrong}".into());
        assert!(
            fmu.instantiate_with(&options).is_err(),
            "{}: wrong GUID accepted",
            fmu.model_identifier
        );
    }
    assert!(stray_records().is_empty(), "{:#?}", stray_records());
}

#[test]
fn a_null_logger_never_crashes_the_fmu() {
    check_without_logger(Callbacks::NullLogger);
}

#[test]
fn a_null_functions_pointer_never_crashes_the_fmu() {
    check_without_logger(Callbacks::NullFunctions);
}

fn resource_log_line_names(inst: &Instance, dir: &std::path::Path) -> bool {
    let expected = dir.to_string_lossy().to_string();
    inst.log()
        .records()
        .iter()
        .any(|r| r.message.contains("fmi2Instantiate") && r.message.contains(&expected))
}

#[test]
fn resource_locations_with_1_3_and_4_slashes_spaces_and_braces_are_understood() {
    for fmu in both() {
        let dir = fmu.resources_dir();
        let text = dir.to_string_lossy().to_string();
        assert!(
            text.contains(' ') && text.contains('{'),
            "the unpack directory has spaces and braces: {text}"
        );
        let locations = [
            file_uri(&dir, 1),
            file_uri(&dir, 3),
            file_uri(&dir, 4),
            format!("file://localhost{}", file_uri(&dir, 1).trim_start_matches("file:")),
            format!("file://{text}"),
            text.clone(),
        ];
        for location in locations {
            let mut options = fmu.options("resource uri");
            options.resource_location = Some(location.clone());
            let mut inst = fmu
                .instantiate_with(&options)
                .unwrap_or_else(|log| panic!("{}: {location}: {log:#?}", fmu.model_identifier));
            assert!(
                resource_log_line_names(&inst, &dir),
                "{}: {location} was not decoded to {text}: {:#?}",
                fmu.model_identifier,
                inst.log().records()
            );
            inst.drive_to(State::StepComplete);
            assert_log_well_formed(&inst);
        }
    }
}

#[test]
fn a_missing_or_foreign_resource_location_does_not_prevent_instantiation() {
    for fmu in both() {
        for location in [
            None,
            Some("http://example.com/resources".to_string()),
            Some(String::new()),
        ] {
            let mut options = fmu.options("no resources");
            options.resource_location = location.clone();
            let mut inst = fmu
                .instantiate_with(&options)
                .unwrap_or_else(|log| panic!("{}: {location:?}: {log:#?}", fmu.model_identifier));
            inst.drive_to(State::StepComplete);
        }
    }
}

#[test]
fn an_instance_name_with_spaces_and_braces_is_kept_verbatim() {
    for fmu in both() {
        let name = "my plant {front axle} instance 1";
        let mut inst = fmu.instantiate(name);
        inst.drive_to(State::StepComplete);
        assert_eq!(inst.do_step(-1.0), Status::ERROR);
        let records = inst.log().records();
        assert!(records.len() >= 2, "{}: {records:#?}", who(&inst));
        assert!(records.iter().all(|r| r.instance_name == name), "{records:#?}");
        assert_log_well_formed(&inst);
    }
}

// ---------------------------------------------------------------------------------------
// Logging
// ---------------------------------------------------------------------------------------

#[test]
fn a_percent_sign_in_a_message_is_passed_through_not_interpreted() {
    for fmu in both() {
        let inst = fresh(fmu, State::StepComplete);
        let category = "%s%n%x%%";
        let s = inst.set_debug_logging(true, &[category]);
        assert_refused(
            &inst,
            s,
            State::StepComplete,
            &["fmi2SetDebugLogging", category],
            "an unknown category",
        );
    }
}

#[test]
fn errors_are_logged_even_with_logging_off_and_events_are_not() {
    for fmu in both() {
        let mut options = fmu.options("quiet");
        options.logging_on = false;
        let mut inst = fmu.instantiate_with(&options).expect("instantiate");
        inst.drive_to(State::StepComplete);
        assert!(
            inst.log().records().iter().all(|r| r.status >= Status::WARNING),
            "{}: events logged with loggingOn = false: {:#?}",
            who(&inst),
            inst.log().records()
        );
        let s = inst.do_step(-1.0);
        assert_refused(
            &inst,
            s,
            State::StepComplete,
            &["fmi2DoStep"],
            "h = -1 with logging off",
        );
        inst.log().clear();
        assert_eq!(inst.set_debug_logging(false, &[]), Status::OK);
        assert_eq!(inst.do_step(-1.0), Status::ERROR);
        // Whether errors stay on after switching everything off is the FMU's choice; the
        // call must not crash either way.
        assert_log_well_formed(&inst);
    }
}

#[test]
fn unavailable_status_kinds_answer_discard_with_a_log_line() {
    for fmu in both() {
        let inst = fresh(fmu, State::StepComplete);
        let (s, v) = inst.get_status(h::fmi2StatusKind_fmi2DoStepStatus);
        assert_eq!((s, v), (Status::OK, Status::OK), "{}", who(&inst));
        let (s, t) = inst.get_real_status(h::fmi2StatusKind_fmi2LastSuccessfulTime);
        assert_eq!(s, Status::OK);
        assert_eq!(t.to_bits(), inst.time.to_bits(), "{}: lastSuccessfulTime", who(&inst));
        let (s, terminated) = inst.get_boolean_status(h::fmi2StatusKind_fmi2Terminated);
        assert_eq!((s, terminated), (Status::OK, 0));
        let (s, _) = inst.get_status(h::fmi2StatusKind_fmi2PendingStatus);
        assert_eq!(s, Status::DISCARD, "{}: GetStatus(fmi2PendingStatus)", who(&inst));
        let (s, _) = inst.get_real_status(77);
        assert_eq!(s, Status::DISCARD, "{}: GetRealStatus(77)", who(&inst));
        let discards = inst
            .log()
            .records()
            .iter()
            .filter(|r| r.status == Status::DISCARD)
            .count();
        assert_eq!(discards, 2, "{}: {:#?}", who(&inst), inst.log().records());
        assert_log_well_formed(&inst);
    }
}

// ---------------------------------------------------------------------------------------
// FMU states
// ---------------------------------------------------------------------------------------

#[test]
fn a_made_up_or_freed_fmu_state_is_refused() {
    for fmu in both() {
        let inst = fresh(fmu, State::StepComplete);
        let bogus = 0xdead_beef_usize as h::fmi2FMUstate;
        let s = inst.set_fmu_state(bogus);
        assert_refused(
            &inst,
            s,
            State::StepComplete,
            &["fmi2SetFMUstate", "not an FMU state"],
            "a made-up state",
        );
        inst.log().clear();
        let (s, mut state) = inst.get_fmu_state();
        assert_eq!(s, Status::OK);
        let stale = state;
        assert_eq!(inst.free_fmu_state(&mut state), Status::OK);
        assert!(state.is_null(), "fmi2FreeFMUstate sets *FMUstate to NULL");
        let mut again = stale;
        let s = inst.free_fmu_state(&mut again);
        assert_refused(&inst, s, State::StepComplete, &["fmi2FreeFMUstate"], "a double free");
        inst.log().clear();
        let s = inst.set_fmu_state(stale);
        assert_refused(&inst, s, State::StepComplete, &["fmi2SetFMUstate"], "a freed state");
    }
}

#[test]
fn an_fmu_state_of_another_instance_is_refused() {
    for fmu in both() {
        let a = fresh(fmu, State::StepComplete);
        let b = fresh(fmu, State::StepComplete);
        let (s, state) = a.get_fmu_state();
        assert_eq!(s, Status::OK);
        let s = b.set_fmu_state(state);
        assert_refused(
            &b,
            s,
            State::StepComplete,
            &["fmi2SetFMUstate"],
            "another instance's state",
        );
    }
}

#[test]
fn a_serialized_state_of_the_other_fmu_is_refused() {
    let p = fresh(plant(), State::StepComplete);
    let c = fresh(controller(), State::StepComplete);
    for (from, to) in [(&p, &c), (&c, &p)] {
        let (s, bytes) = from.serialize_fmu_state(from.some_fmu_state());
        assert_eq!(s, Status::OK);
        let (s, state) = to.deserialize_fmu_state(&bytes);
        assert_refused(
            to,
            s,
            State::StepComplete,
            &["fmi2DeSerializeFMUstate", from.fmu.model_identifier],
            "a foreign state",
        );
        assert!(state.is_null());
        to.log().clear();
    }
}

#[test]
fn corrupt_serialized_states_are_refused() {
    for fmu in both() {
        let inst = fresh(fmu, State::StepComplete);
        let (s, bytes) = inst.serialize_fmu_state(inst.some_fmu_state());
        assert_eq!(s, Status::OK);
        let mut bad_magic = bytes.clone();
        bad_magic[0] ^= 0xff;
        let mut bad_version = bytes.clone();
        bad_version[8] ^= 0x01;
        let mut bad_guid = bytes.clone();
        let guid_at = bytes
            .windows(fmu.guid().len())
            .position(|w| w == fmu.guid().as_bytes())
            .expect("GUID inside");
        bad_guid[guid_at + 3] ^= 0x01;
        let mut trailing = bytes.clone();
        trailing.push(0);
        let cases: [(&str, &[u8]); 7] = [
            ("empty", &[]),
            ("truncated", &bytes[..bytes.len() / 2]),
            ("one byte short", &bytes[..bytes.len() - 1]),
            ("bad magic", &bad_magic),
            ("bad version", &bad_version),
            ("bad GUID", &bad_guid),
            ("trailing byte", &trailing),
        ];
        for (what, data) in cases {
            let (s, state) = inst.deserialize_fmu_state(data);
            assert_refused(&inst, s, State::StepComplete, &["fmi2DeSerializeFMUstate"], what);
            assert!(state.is_null(), "{}: {what}", who(&inst));
            inst.log().clear();
        }
    }
}

#[test]
fn serialize_into_a_buffer_too_small_is_refused() {
    for fmu in both() {
        let inst = fresh(fmu, State::StepComplete);
        let state = inst.some_fmu_state();
        let (_, bytes) = inst.serialize_fmu_state(state);
        let mut small = vec![0u8; bytes.len() - 1];
        // SAFETY: `small` holds small.len() writable bytes, the size passed.
        let s = unsafe {
            inst.api()
                .fmi2SerializeFMUstate(inst.c(), state, small.as_mut_ptr() as *mut h::fmi2Byte, small.len())
        };
        assert_refused(
            &inst,
            Status(s),
            State::StepComplete,
            &["fmi2SerializeFMUstate", "buffer"],
            "a short buffer",
        );
    }
}

// ---------------------------------------------------------------------------------------
// Recovery from the Error state
// ---------------------------------------------------------------------------------------

#[test]
fn reset_recovers_from_the_error_state() {
    for fmu in both() {
        let mut inst = fresh(fmu, State::Error);
        assert_eq!(inst.reset(), Status::OK);
        assert_eq!(inst.probe_state(), Some(State::Instantiated));
        inst.drive_to(State::StepComplete);
        assert_finite_after(&inst, "reset after Error");
    }
}

#[test]
fn set_fmu_state_recovers_from_the_error_state() {
    for fmu in both() {
        let mut inst = fmu.instantiate("recover");
        inst.drive_to(State::StepComplete);
        let (s, good) = inst.get_fmu_state();
        assert_eq!(s, Status::OK);
        let t = inst.time;
        assert_eq!(inst.do_step_at(t, 1e9), Status::ERROR);
        assert_eq!(inst.probe_state(), Some(State::Error));
        assert_eq!(
            inst.set_fmu_state(good),
            Status::OK,
            "{}: {:#?}",
            who(&inst),
            inst.log().records()
        );
        assert_eq!(inst.probe_state(), Some(State::StepComplete));
        assert_eq!(inst.do_step_at(t, STEP), Status::OK);
        assert_finite_after(&inst, "SetFMUstate after Error");
    }
}

// ---------------------------------------------------------------------------------------
// Corrupt serialized states that pass the framing checks
// ---------------------------------------------------------------------------------------

/// Every plausible f64 field of a valid serialized state overwritten with 1e30 and with
/// 1e-30 (magic, version, model identifier and GUID intact): fmi2DeSerializeFMUstate and
/// fmi2SetFMUstate may accept or refuse it, but the next fmi2DoStep must return within
/// 10 s and the getters must never hand out NaN with fmi2OK.
fn check_corrupt_states(fmu: &'static Fmu) {
    let mut inst = fmu.instantiate("corrupt states");
    inst.drive_to(State::StepComplete);
    let (s, good) = inst.get_fmu_state();
    assert_eq!(s, Status::OK);
    let (_, bytes) = inst.serialize_fmu_state(good);
    let t = inst.time;
    let offsets: Vec<usize> = (0..bytes.len().saturating_sub(8))
        .filter(|&i| {
            let x = f64::from_le_bytes(bytes[i..i + 8].try_into().expect("8 bytes"));
            x.is_finite() && (1e-12..1e12).contains(&x.abs())
        })
        .collect();
    assert!(
        offsets.len() > 20,
        "{}: only {} f64 fields found",
        fmu.model_identifier,
        offsets.len()
    );
    let (progress, report) = std::sync::mpsc::channel::<Result<usize, String>>();
    let cases: Vec<(usize, f64)> = offsets.iter().flat_map(|&i| [(i, 1e30), (i, 1e-30)]).collect();
    let total = cases.len();
    let model = fmu.model_identifier;
    // The handle as an address: an FMU state is an opaque key, used on the worker thread only.
    let good = good as usize;
    let worker = std::thread::spawn(move || {
        let good = good as h::fmi2FMUstate;
        for (n, (at, value)) in cases.into_iter().enumerate() {
            let mut corrupt = bytes.clone();
            corrupt[at..at + 8].copy_from_slice(&f64::to_le_bytes(value));
            let (s, mut state) = inst.deserialize_fmu_state(&corrupt);
            let mut outcome = Ok(n);
            if s == Status::OK && inst.set_fmu_state(state) == Status::OK {
                let step = inst.do_step_at(t, STEP);
                let (g, values) = inst.get_real(&inst.md().value_references(Kind::Real));
                if g == Status::OK && values.iter().any(|x| !x.is_finite()) {
                    outcome = Err(format!(
                        "byte {at} = {value:e}: fmi2OK with a non-finite output (step {step:?})"
                    ));
                }
            }
            if !state.is_null() {
                inst.free_fmu_state(&mut state);
            }
            assert_eq!(inst.set_fmu_state(good), Status::OK, "restore the good state");
            inst.log().clear();
            if progress.send(outcome).is_err() {
                return;
            }
        }
    });
    for n in 0..total {
        match report.recv_timeout(Duration::from_secs(10)) {
            Ok(Ok(_)) => {}
            Ok(Err(e)) => panic!("{model}: {e}"),
            Err(_) => {
                let (at, value) = (offsets[n / 2], if n % 2 == 0 { 1e30 } else { 1e-30 });
                panic!(
                    "{model}: with the f64 at byte {at} of the serialized state set to {value:e}, \
                     fmi2DeSerializeFMUstate and fmi2SetFMUstate accept it and fmi2DoStep(h = {STEP}) \
                     does not return within 10 s"
                );
            }
        }
    }
    worker.join().expect("the corrupt-state worker");
}

// Once a bug: a deserialized plant kept its derived road-generator coefficients as
// stored, and a corrupted one made the next fmi2DoStep loop for up to 2^64 grid steps.
// Plant::restored now rebuilds them and checks the track positions against the time.
#[test]
fn a_corrupt_but_well_framed_plant_state_never_hangs_or_yields_nan() {
    check_corrupt_states(plant());
}

#[test]
fn a_corrupt_but_well_framed_controller_state_never_hangs_or_yields_nan() {
    check_corrupt_states(controller());
}

/// Every byte of a valid serialized state overwritten with each small value 0..=8 (the
/// encodings of enum tags such as the machine state): whatever fmi2DeSerializeFMUstate and
/// fmi2SetFMUstate accept, fmi2Reset must still bring the instance back.
fn check_corrupt_states_stay_resettable(fmu: &'static Fmu) {
    let mut inst = fmu.instantiate("corrupt tags");
    inst.drive_to(State::StepComplete);
    let (s, good) = inst.get_fmu_state();
    assert_eq!(s, Status::OK);
    let (_, bytes) = inst.serialize_fmu_state(good);
    for at in 0..bytes.len() {
        for value in 0..=8u8 {
            if bytes[at] == value {
                continue;
            }
            let mut corrupt = bytes.clone();
            corrupt[at] = value;
            let (s, mut state) = inst.deserialize_fmu_state(&corrupt);
            if s == Status::OK && inst.set_fmu_state(state) == Status::OK {
                let reset = inst.reset();
                assert_eq!(
                    reset,
                    Status::OK,
                    "{}: byte {at} of the serialized state set to {value}: accepted by fmi2DeSerializeFMUstate and \
                     fmi2SetFMUstate, after which fmi2Reset fails: {:?}",
                    fmu.model_identifier,
                    inst.log().records().last()
                );
                assert_eq!(inst.set_fmu_state(good), Status::OK, "restore the good state");
            }
            if !state.is_null() {
                inst.free_fmu_state(&mut state);
            }
            inst.log().clear();
        }
    }
}

// Once a bug: a state saying Fatal was restored by fmi2SetFMUstate, after which every
// call, fmi2Reset included, was refused. The runtime now refuses such states.
#[test]
fn a_corrupt_plant_state_never_leaves_an_instance_that_reset_cannot_recover() {
    check_corrupt_states_stay_resettable(plant());
}

// As above, for the controller.
#[test]
fn a_corrupt_controller_state_never_leaves_an_instance_that_reset_cannot_recover() {
    check_corrupt_states_stay_resettable(controller());
}

// ---------------------------------------------------------------------------------------
// Handles of another FMU and empty steps (found in review)
// ---------------------------------------------------------------------------------------

/// Both FMUs come from the same runtime; each must still refuse the other's instance
/// instead of treating it as its own (which would be type confusion).
#[test]
fn a_component_of_the_other_fmu_is_refused() {
    let plant_inst = fresh(plant(), State::Instantiated);
    let controller_inst = fresh(controller(), State::Instantiated);
    for (api_of, foreign) in [(&plant_inst, &controller_inst), (&controller_inst, &plant_inst)] {
        // SAFETY: a live component of the other library, passed where the FMI contract
        // wants one of this library's: exactly the misuse under test.
        let status = Status(unsafe { api_of.api().fmi2EnterInitializationMode(foreign.c()) });
        assert_eq!(
            status,
            Status::ERROR,
            "{} accepted {}'s component",
            who(api_of),
            who(foreign)
        );
        assert_eq!(foreign.probe_state(), Some(State::Instantiated), "{}", who(foreign));
    }
}

/// A communication step that is empty at the FMU's time resolution is refused as an
/// argument error and leaves the instance stepping.
#[test]
fn an_empty_step_at_the_time_resolution_is_refused_and_changes_nothing() {
    for fmu in both() {
        let inst = fresh(fmu, State::StepComplete);
        let (c, api) = (inst.c(), inst.api());
        let mut t = f64::NAN;
        // SAFETY: a live component and a valid out-pointer.
        let status = unsafe { api.fmi2GetRealStatus(c, h::fmi2StatusKind_fmi2LastSuccessfulTime, &mut t) };
        assert_eq!(Status(status), Status::OK, "{}", who(&inst));
        // Within the communication-point tolerance, and ending before the FMU's time.
        let current = t - 1e-17 * t.abs().max(1.0);
        // SAFETY: a live component and plain values.
        let status = Status(unsafe { api.fmi2DoStep(c, current, 1e-18, 1) });
        assert_refused(&inst, status, State::StepComplete, &["fmi2DoStep"], "an empty step");
        // SAFETY: as above; the instance still steps normally.
        assert_eq!(
            Status(unsafe { api.fmi2DoStep(c, t, 1e-3, 1) }),
            Status::OK,
            "{}",
            who(&inst)
        );
    }
}
