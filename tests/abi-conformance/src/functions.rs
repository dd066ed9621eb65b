//! The 34 functions of FMI 2.0 Co-Simulation as data: where the state table allows
//! each, what a well-formed call returns where it is allowed, and such a call.

use crate::checks::{Allowed, CallTable, Outcome};
use crate::fmu::{Fmu, Instance, STEP};
use crate::master::{AnyInstance, State};
use crate::md::Kind;
use crate::status::Status;
use fmi_sys::fmi2 as h;
use std::ptr;

#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Function {
    GetTypesPlatform,
    GetVersion,
    SetDebugLogging,
    Instantiate,
    FreeInstance,
    SetupExperiment,
    EnterInitializationMode,
    ExitInitializationMode,
    Terminate,
    Reset,
    GetReal,
    GetInteger,
    GetBoolean,
    GetString,
    SetReal,
    SetInteger,
    SetBoolean,
    SetString,
    GetFmuState,
    SetFmuState,
    FreeFmuState,
    SerializedFmuStateSize,
    SerializeFmuState,
    DeSerializeFmuState,
    GetDirectionalDerivative,
    SetRealInputDerivatives,
    GetRealOutputDerivatives,
    DoStep,
    CancelStep,
    GetStatus,
    GetRealStatus,
    GetIntegerStatus,
    GetBooleanStatus,
    GetStringStatus,
}

use Allowed::{Either as E, No as N, Yes as Y};
use Function as F;

impl Function {
    pub const ALL: [Function; 34] = [
        F::GetTypesPlatform,
        F::GetVersion,
        F::SetDebugLogging,
        F::Instantiate,
        F::FreeInstance,
        F::SetupExperiment,
        F::EnterInitializationMode,
        F::ExitInitializationMode,
        F::Terminate,
        F::Reset,
        F::GetReal,
        F::GetInteger,
        F::GetBoolean,
        F::GetString,
        F::SetReal,
        F::SetInteger,
        F::SetBoolean,
        F::SetString,
        F::GetFmuState,
        F::SetFmuState,
        F::FreeFmuState,
        F::SerializedFmuStateSize,
        F::SerializeFmuState,
        F::DeSerializeFmuState,
        F::GetDirectionalDerivative,
        F::SetRealInputDerivatives,
        F::GetRealOutputDerivatives,
        F::DoStep,
        F::CancelStep,
        F::GetStatus,
        F::GetRealStatus,
        F::GetIntegerStatus,
        F::GetBooleanStatus,
        F::GetStringStatus,
    ];

    pub fn name(self) -> &'static str {
        let index = Function::ALL.iter().position(|&f| f == self).unwrap_or(0);
        crate::fmu::CO_SIMULATION_FUNCTIONS[index]
    }

    /// Whether the function takes an `fmi2Component`.
    pub fn takes_instance(self) -> bool {
        !matches!(self, F::GetTypesPlatform | F::GetVersion | F::Instantiate)
    }

    /// The FMI 2.0 Co-Simulation state table (section 4.2.4), restricted to the states a
    /// master can reach with these FMUs.
    pub fn allowed_in(self, state: State) -> Allowed {
        let row: [Allowed; 5] = match self {
            //                              Inst Init SC  Term Error
            F::GetTypesPlatform | F::GetVersion => [Y, Y, Y, Y, Y],
            F::SetDebugLogging | F::Reset | F::FreeInstance => [Y, Y, Y, Y, Y],
            F::Instantiate => [N, N, N, N, N],
            F::SetupExperiment | F::EnterInitializationMode => [Y, N, N, N, N],
            F::ExitInitializationMode => [N, Y, N, N, N],
            F::Terminate => [N, N, Y, N, N],
            F::GetReal | F::GetInteger | F::GetBoolean | F::GetString => [N, Y, Y, Y, Y],
            F::SetReal | F::SetInteger | F::SetBoolean | F::SetString => [Y, Y, Y, N, N],
            F::SetFmuState => [Y, Y, Y, Y, Y],
            F::GetFmuState
            | F::FreeFmuState
            | F::SerializedFmuStateSize
            | F::SerializeFmuState
            | F::DeSerializeFmuState => [Y, Y, Y, Y, E],
            F::GetDirectionalDerivative => [N, Y, Y, Y, E],
            F::SetRealInputDerivatives => [Y, Y, Y, N, N],
            F::GetRealOutputDerivatives => [N, N, Y, Y, E],
            F::DoStep => [N, N, Y, N, N],
            F::CancelStep => [N, N, N, N, N],
            F::GetStatus | F::GetRealStatus | F::GetIntegerStatus | F::GetBooleanStatus | F::GetStringStatus => {
                [N, N, Y, Y, E]
            }
        };
        row[State::REACHABLE.iter().position(|&s| s == state).unwrap_or(0)]
    }

    pub fn outcome_when_allowed(self) -> Outcome {
        match self {
            F::GetIntegerStatus | F::GetStringStatus => Outcome::Discard,
            F::GetDirectionalDerivative => Outcome::Unsupported("providesDirectionalDerivative"),
            F::SetRealInputDerivatives => Outcome::Unsupported("canInterpolateInputs"),
            F::GetRealOutputDerivatives => Outcome::Unsupported("maxOutputDerivativeOrder"),
            _ => Outcome::Ok,
        }
    }

    /// The state after a successful well-formed call in `before`.
    pub fn state_after_success(self, before: State) -> State {
        match self {
            F::EnterInitializationMode => State::InitializationMode,
            F::ExitInitializationMode => State::StepComplete,
            F::Terminate => State::Terminated,
            F::Reset => State::Instantiated,
            _ => before,
        }
    }

    /// A well-formed call on `inst` (valid arrays, known value references, the master's
    /// time, a state of this instance); `None` for the functions without an instance
    /// argument and for fmi2FreeInstance.
    pub fn call_well_formed(self, inst: &mut Instance) -> Option<Status> {
        let md = inst.md();
        let c = inst.c();
        let api = inst.api();
        let output = md
            .of_kind(Kind::Real)
            .find(|v| v.is_output())
            .map_or(0, |v| v.value_reference);
        let input = md
            .of_kind(Kind::Real)
            .find(|v| v.is_input())
            .map_or(0, |v| v.value_reference);
        let integer = md.value_references(Kind::Integer).first().copied();
        let boolean = md.value_references(Kind::Boolean).first().copied();
        let status = match self {
            F::GetTypesPlatform | F::GetVersion | F::Instantiate | F::FreeInstance => return None,
            F::SetDebugLogging => inst.set_debug_logging(true, &["logEvents", "logStatusError"]),
            F::SetupExperiment => inst.setup_experiment(0.0, None),
            F::EnterInitializationMode => inst.enter_initialization_mode(),
            F::ExitInitializationMode => inst.exit_initialization_mode(),
            F::Terminate => inst.terminate(),
            F::Reset => inst.reset(),
            F::GetReal => inst.get_real(&[output]).0,
            F::GetInteger => inst.get_integer(integer.as_slice()).0,
            F::GetBoolean => inst.get_boolean(boolean.as_slice()).0,
            F::GetString => {
                let vr = [0u32];
                let mut value: [h::fmi2String; 1] = [ptr::null()];
                // SAFETY: valid arrays; nvr = 0 (the FMUs have no String variables).
                Status(unsafe { api.fmi2GetString(c, vr.as_ptr(), 0, value.as_mut_ptr()) })
            }
            F::SetReal => inst.set_real(&[input], &[0.0]),
            F::SetInteger => inst.set_integer(&[], &[]),
            F::SetBoolean => inst.set_boolean(&[], &[]),
            F::SetString => {
                let vr = [0u32];
                let value: [h::fmi2String; 1] = [c"".as_ptr()];
                // SAFETY: valid arrays; nvr = 0.
                Status(unsafe { api.fmi2SetString(c, vr.as_ptr(), 0, value.as_ptr()) })
            }
            F::GetFmuState => {
                let (s, mut state) = inst.get_fmu_state();
                if s == Status::OK {
                    assert_eq!(inst.free_fmu_state(&mut state), Status::OK, "fmi2FreeFMUstate");
                }
                s
            }
            F::SetFmuState => {
                let state = inst.some_fmu_state();
                inst.set_fmu_state(state)
            }
            F::FreeFmuState => {
                let mut state = inst.some_fmu_state();
                inst.free_fmu_state(&mut state)
            }
            F::SerializedFmuStateSize => {
                let state = inst.some_fmu_state();
                let mut size = 0usize;
                // SAFETY: a writable slot; `state` is a state of this instance.
                Status(unsafe { api.fmi2SerializedFMUstateSize(c, state, &mut size) })
            }
            F::SerializeFmuState => {
                let state = inst.some_fmu_state();
                let mut size = 0usize;
                // SAFETY: a writable slot.
                unsafe { api.fmi2SerializedFMUstateSize(c, state, &mut size) };
                let mut buffer = vec![0u8; size.max(1)];
                // SAFETY: `buffer` holds at least `size` writable bytes.
                Status(unsafe { api.fmi2SerializeFMUstate(c, state, buffer.as_mut_ptr() as *mut h::fmi2Byte, size) })
            }
            F::DeSerializeFmuState => {
                let (_, bytes) = inst.serialize_fmu_state(inst.some_fmu_state());
                let (s, mut state) = inst.deserialize_fmu_state(&bytes);
                if s == Status::OK {
                    assert_eq!(inst.free_fmu_state(&mut state), Status::OK, "fmi2FreeFMUstate");
                }
                s
            }
            F::GetDirectionalDerivative => {
                let (unknown, known, dv_known) = ([output], [input], [1.0]);
                let mut dv_unknown = [0.0];
                // SAFETY: all four arrays hold one element.
                Status(unsafe {
                    api.fmi2GetDirectionalDerivative(
                        c,
                        unknown.as_ptr(),
                        1,
                        known.as_ptr(),
                        1,
                        dv_known.as_ptr(),
                        dv_unknown.as_mut_ptr(),
                    )
                })
            }
            F::SetRealInputDerivatives => {
                let (vr, order, value) = ([input], [1], [0.0]);
                // SAFETY: all arrays hold one element.
                Status(unsafe { api.fmi2SetRealInputDerivatives(c, vr.as_ptr(), 1, order.as_ptr(), value.as_ptr()) })
            }
            F::GetRealOutputDerivatives => {
                let (vr, order) = ([output], [1]);
                let mut value = [0.0];
                // SAFETY: all arrays hold one element.
                Status(unsafe {
                    api.fmi2GetRealOutputDerivatives(c, vr.as_ptr(), 1, order.as_ptr(), value.as_mut_ptr())
                })
            }
            F::DoStep => inst.do_step(STEP),
            // SAFETY: a live component.
            F::CancelStep => Status(unsafe { api.fmi2CancelStep(c) }),
            F::GetStatus => inst.get_status(h::fmi2StatusKind_fmi2DoStepStatus).0,
            F::GetRealStatus => inst.get_real_status(h::fmi2StatusKind_fmi2LastSuccessfulTime).0,
            F::GetIntegerStatus => {
                let mut value = 0;
                // SAFETY: a writable slot.
                Status(unsafe { api.fmi2GetIntegerStatus(c, h::fmi2StatusKind_fmi2DoStepStatus, &mut value) })
            }
            F::GetBooleanStatus => inst.get_boolean_status(h::fmi2StatusKind_fmi2Terminated).0,
            F::GetStringStatus => {
                let mut value: h::fmi2String = ptr::null();
                // SAFETY: a writable slot.
                Status(unsafe { api.fmi2GetStringStatus(c, h::fmi2StatusKind_fmi2PendingStatus, &mut value) })
            }
        };
        Some(status)
    }

    /// The call with `c = NULL` and otherwise valid arguments. `None` for the functions
    /// without an instance argument; fmi2FreeInstance(NULL) returns nothing and gives
    /// `Some(Status::OK)` if it returns at all.
    pub fn call_with_null_instance(self, fmu: &Fmu) -> Option<Status> {
        let api = &fmu.api;
        let c: h::fmi2Component = ptr::null_mut();
        let vr = [fmu.md.variables.first().map_or(0, |v| v.value_reference)];
        let mut real = [0.0f64];
        let mut int = [0 as h::fmi2Integer];
        let mut string: [h::fmi2String; 1] = [c"".as_ptr()];
        let category: [h::fmi2String; 1] = [c"logEvents".as_ptr()];
        let mut bytes = [0u8; 16];
        let mut size = 0usize;
        let mut state: h::fmi2FMUstate = ptr::null_mut();
        let mut status_value = 0;
        let order = [1];
        // SAFETY: every array is valid for one element; the FMU must refuse the NULL
        // component before looking at anything else.
        let s = unsafe {
            match self {
                F::GetTypesPlatform | F::GetVersion | F::Instantiate => return None,
                F::FreeInstance => {
                    api.fmi2FreeInstance(c);
                    h::fmi2Status_fmi2OK
                }
                F::SetDebugLogging => api.fmi2SetDebugLogging(c, 1, 1, category.as_ptr()),
                F::SetupExperiment => api.fmi2SetupExperiment(c, 0, 0.0, 0.0, 0, 0.0),
                F::EnterInitializationMode => api.fmi2EnterInitializationMode(c),
                F::ExitInitializationMode => api.fmi2ExitInitializationMode(c),
                F::Terminate => api.fmi2Terminate(c),
                F::Reset => api.fmi2Reset(c),
                F::GetReal => api.fmi2GetReal(c, vr.as_ptr(), 1, real.as_mut_ptr()),
                F::GetInteger => api.fmi2GetInteger(c, vr.as_ptr(), 1, int.as_mut_ptr()),
                F::GetBoolean => api.fmi2GetBoolean(c, vr.as_ptr(), 1, int.as_mut_ptr()),
                F::GetString => api.fmi2GetString(c, vr.as_ptr(), 1, string.as_mut_ptr()),
                F::SetReal => api.fmi2SetReal(c, vr.as_ptr(), 1, real.as_ptr()),
                F::SetInteger => api.fmi2SetInteger(c, vr.as_ptr(), 1, int.as_ptr()),
                F::SetBoolean => api.fmi2SetBoolean(c, vr.as_ptr(), 1, int.as_ptr()),
                F::SetString => api.fmi2SetString(c, vr.as_ptr(), 1, string.as_ptr()),
                F::GetFmuState => api.fmi2GetFMUstate(c, &mut state),
                F::SetFmuState => api.fmi2SetFMUstate(c, bytes.as_mut_ptr() as h::fmi2FMUstate),
                F::FreeFmuState => api.fmi2FreeFMUstate(c, &mut state),
                F::SerializedFmuStateSize => {
                    api.fmi2SerializedFMUstateSize(c, bytes.as_mut_ptr() as h::fmi2FMUstate, &mut size)
                }
                F::SerializeFmuState => {
                    api.fmi2SerializeFMUstate(c, ptr::null_mut(), bytes.as_mut_ptr() as *mut h::fmi2Byte, bytes.len())
                }
                F::DeSerializeFmuState => {
                    api.fmi2DeSerializeFMUstate(c, bytes.as_ptr() as *const h::fmi2Byte, bytes.len(), &mut state)
                }
                F::GetDirectionalDerivative => api.fmi2GetDirectionalDerivative(
                    c,
                    vr.as_ptr(),
                    1,
                    vr.as_ptr(),
                    1,
                    real.as_ptr(),
                    real.as_mut_ptr(),
                ),
                F::SetRealInputDerivatives => {
                    api.fmi2SetRealInputDerivatives(c, vr.as_ptr(), 1, order.as_ptr(), real.as_ptr())
                }
                F::GetRealOutputDerivatives => {
                    api.fmi2GetRealOutputDerivatives(c, vr.as_ptr(), 1, order.as_ptr(), real.as_mut_ptr())
                }
                F::DoStep => api.fmi2DoStep(c, 0.0, STEP, 1),
                F::CancelStep => api.fmi2CancelStep(c),
                F::GetStatus => api.fmi2GetStatus(c, h::fmi2StatusKind_fmi2DoStepStatus, &mut status_value),
                F::GetRealStatus => {
                    api.fmi2GetRealStatus(c, h::fmi2StatusKind_fmi2LastSuccessfulTime, real.as_mut_ptr())
                }
                F::GetIntegerStatus => {
                    api.fmi2GetIntegerStatus(c, h::fmi2StatusKind_fmi2DoStepStatus, int.as_mut_ptr())
                }
                F::GetBooleanStatus => api.fmi2GetBooleanStatus(c, h::fmi2StatusKind_fmi2Terminated, int.as_mut_ptr()),
                F::GetStringStatus => {
                    api.fmi2GetStringStatus(c, h::fmi2StatusKind_fmi2PendingStatus, string.as_mut_ptr())
                }
            }
        };
        assert!(
            state.is_null(),
            "{}: wrote an FMU state for a NULL instance",
            self.name()
        );
        Some(Status(s))
    }
}

impl CallTable for Function {
    type Fmu = Fmu;

    fn name(self) -> &'static str {
        Function::name(self)
    }

    fn returns_nothing(self) -> bool {
        self == F::FreeInstance
    }

    fn allowed_in(self, state: State) -> Allowed {
        Function::allowed_in(self, state)
    }

    fn outcome_when_allowed(self) -> Outcome {
        Function::outcome_when_allowed(self)
    }

    fn outcome_for(self, md: &crate::md::ModelDescription) -> Outcome {
        match self {
            F::GetDirectionalDerivative if md.directional_derivatives => Outcome::Ok,
            _ => Function::outcome_when_allowed(self),
        }
    }

    fn state_after_success(self, before: State) -> State {
        Function::state_after_success(self, before)
    }

    fn call_well_formed(self, inst: &mut Instance) -> Option<Status> {
        Function::call_well_formed(self, inst)
    }

    fn call_with_null_instance(self, fmu: &'static Fmu) -> Option<Status> {
        Function::call_with_null_instance(self, fmu)
    }
}
