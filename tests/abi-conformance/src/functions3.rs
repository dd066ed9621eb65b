//! The 75 functions of FMI 3.0 as data, for the Co-Simulation FMUs of this project
//! (hasEventMode = false, no clocks, no Model Exchange or Scheduled Execution): where the
//! state table allows each, what a well-formed call returns there, and such a call.
//!
//! The state table is FMI 3.0's for Co-Simulation (section 4.3; the Reference FMUs'
//! masks agree) restricted to the states these FMUs reach: Instantiated, Initialization
//! Mode, Step Mode (`State::StepComplete`), Terminated, and Error after a failed step.
//! The functions of capabilities the FMUs do not declare (Event Mode, clocks,
//! configuration mode, derivatives, Model Exchange, Scheduled Execution) are answered
//! with fmi3Error and a log line naming the missing capability in every state.

use crate::checks::{Allowed, CallTable, Outcome};
use crate::fmu3::{Fmu3, Instance3, FUNCTIONS};
use crate::master::{AnyInstance, State};
use crate::md::Kind;
use crate::status::Status;
use crate::STEP;
use fmi_sys::fmi3 as h;
use std::ffi::c_void;
use std::ptr;

#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Function3 {
    GetVersion,
    SetDebugLogging,
    InstantiateModelExchange,
    InstantiateCoSimulation,
    InstantiateScheduledExecution,
    FreeInstance,
    EnterInitializationMode,
    ExitInitializationMode,
    EnterEventMode,
    Terminate,
    Reset,
    GetFloat32,
    GetFloat64,
    GetInt8,
    GetUInt8,
    GetInt16,
    GetUInt16,
    GetInt32,
    GetUInt32,
    GetInt64,
    GetUInt64,
    GetBoolean,
    GetString,
    GetBinary,
    GetClock,
    SetFloat32,
    SetFloat64,
    SetInt8,
    SetUInt8,
    SetInt16,
    SetUInt16,
    SetInt32,
    SetUInt32,
    SetInt64,
    SetUInt64,
    SetBoolean,
    SetString,
    SetBinary,
    SetClock,
    GetNumberOfVariableDependencies,
    GetVariableDependencies,
    GetFmuState,
    SetFmuState,
    FreeFmuState,
    SerializedFmuStateSize,
    SerializeFmuState,
    DeserializeFmuState,
    GetDirectionalDerivative,
    GetAdjointDerivative,
    EnterConfigurationMode,
    ExitConfigurationMode,
    GetIntervalDecimal,
    GetIntervalFraction,
    GetShiftDecimal,
    GetShiftFraction,
    SetIntervalDecimal,
    SetIntervalFraction,
    SetShiftDecimal,
    SetShiftFraction,
    EvaluateDiscreteStates,
    UpdateDiscreteStates,
    EnterContinuousTimeMode,
    CompletedIntegratorStep,
    SetTime,
    SetContinuousStates,
    GetContinuousStateDerivatives,
    GetEventIndicators,
    GetContinuousStates,
    GetNominalsOfContinuousStates,
    GetNumberOfEventIndicators,
    GetNumberOfContinuousStates,
    EnterStepMode,
    GetOutputDerivatives,
    DoStep,
    ActivateModelPartition,
}

use Allowed::{Either as E, No as N, Yes as Y};
use Function3 as F;

impl Function3 {
    /// In the order of [`FUNCTIONS`] (that of fmi3FunctionTypes.h).
    pub const ALL: [Function3; 75] = [
        F::GetVersion,
        F::SetDebugLogging,
        F::InstantiateModelExchange,
        F::InstantiateCoSimulation,
        F::InstantiateScheduledExecution,
        F::FreeInstance,
        F::EnterInitializationMode,
        F::ExitInitializationMode,
        F::EnterEventMode,
        F::Terminate,
        F::Reset,
        F::GetFloat32,
        F::GetFloat64,
        F::GetInt8,
        F::GetUInt8,
        F::GetInt16,
        F::GetUInt16,
        F::GetInt32,
        F::GetUInt32,
        F::GetInt64,
        F::GetUInt64,
        F::GetBoolean,
        F::GetString,
        F::GetBinary,
        F::GetClock,
        F::SetFloat32,
        F::SetFloat64,
        F::SetInt8,
        F::SetUInt8,
        F::SetInt16,
        F::SetUInt16,
        F::SetInt32,
        F::SetUInt32,
        F::SetInt64,
        F::SetUInt64,
        F::SetBoolean,
        F::SetString,
        F::SetBinary,
        F::SetClock,
        F::GetNumberOfVariableDependencies,
        F::GetVariableDependencies,
        F::GetFmuState,
        F::SetFmuState,
        F::FreeFmuState,
        F::SerializedFmuStateSize,
        F::SerializeFmuState,
        F::DeserializeFmuState,
        F::GetDirectionalDerivative,
        F::GetAdjointDerivative,
        F::EnterConfigurationMode,
        F::ExitConfigurationMode,
        F::GetIntervalDecimal,
        F::GetIntervalFraction,
        F::GetShiftDecimal,
        F::GetShiftFraction,
        F::SetIntervalDecimal,
        F::SetIntervalFraction,
        F::SetShiftDecimal,
        F::SetShiftFraction,
        F::EvaluateDiscreteStates,
        F::UpdateDiscreteStates,
        F::EnterContinuousTimeMode,
        F::CompletedIntegratorStep,
        F::SetTime,
        F::SetContinuousStates,
        F::GetContinuousStateDerivatives,
        F::GetEventIndicators,
        F::GetContinuousStates,
        F::GetNominalsOfContinuousStates,
        F::GetNumberOfEventIndicators,
        F::GetNumberOfContinuousStates,
        F::EnterStepMode,
        F::GetOutputDerivatives,
        F::DoStep,
        F::ActivateModelPartition,
    ];

    /// The getters and setters of the value types none of the FMUs' variables has.
    pub const ABSENT_GETTERS: [Function3; 9] = [
        F::GetFloat32,
        F::GetInt8,
        F::GetUInt8,
        F::GetInt16,
        F::GetUInt16,
        F::GetUInt32,
        F::GetInt64,
        F::GetUInt64,
        F::GetBinary,
    ];
    pub const ABSENT_SETTERS: [Function3; 9] = [
        F::SetFloat32,
        F::SetInt8,
        F::SetUInt8,
        F::SetInt16,
        F::SetUInt16,
        F::SetUInt32,
        F::SetInt64,
        F::SetUInt64,
        F::SetBinary,
    ];

    pub fn name(self) -> &'static str {
        let index = Function3::ALL.iter().position(|&f| f == self).unwrap_or(0);
        FUNCTIONS[index]
    }

    /// Whether the function takes an `fmi3Instance`.
    pub fn takes_instance(self) -> bool {
        !matches!(
            self,
            F::GetVersion | F::InstantiateModelExchange | F::InstantiateCoSimulation | F::InstantiateScheduledExecution
        )
    }

    /// The text the log line of a function whose capability the FMUs lack must contain,
    /// or `None` for the functions they implement.
    pub fn missing_capability(self) -> Option<&'static str> {
        Some(match self {
            F::EnterEventMode | F::EnterStepMode | F::EvaluateDiscreteStates | F::UpdateDiscreteStates => {
                "hasEventMode"
            }
            F::GetClock
            | F::SetClock
            | F::GetIntervalDecimal
            | F::GetIntervalFraction
            | F::GetShiftDecimal
            | F::GetShiftFraction
            | F::SetIntervalDecimal
            | F::SetIntervalFraction
            | F::SetShiftDecimal
            | F::SetShiftFraction => "no clocks",
            F::GetNumberOfVariableDependencies | F::GetVariableDependencies => "providesPerElementDependencies",
            F::GetDirectionalDerivative => "providesDirectionalDerivatives",
            F::GetAdjointDerivative => "providesAdjointDerivatives",
            F::EnterConfigurationMode | F::ExitConfigurationMode => "Configuration Mode",
            F::EnterContinuousTimeMode
            | F::CompletedIntegratorStep
            | F::SetTime
            | F::SetContinuousStates
            | F::GetContinuousStateDerivatives
            | F::GetEventIndicators
            | F::GetContinuousStates
            | F::GetNominalsOfContinuousStates
            | F::GetNumberOfEventIndicators
            | F::GetNumberOfContinuousStates => "Model Exchange",
            F::GetOutputDerivatives => "maxOutputDerivativeOrder",
            F::ActivateModelPartition => "Scheduled Execution",
            _ => return None,
        })
    }

    /// [`Function3::missing_capability`] for an FMU whose description is `md`: none for the
    /// directional derivatives of an FMU that provides them.
    pub fn missing_capability_of(self, md: &crate::md::ModelDescription) -> Option<&'static str> {
        match self {
            F::GetDirectionalDerivative if md.directional_derivatives => None,
            _ => self.missing_capability(),
        }
    }

    /// The FMI 3.0 Co-Simulation state table for the states these FMUs reach.
    pub fn allowed_in(self, state: State) -> Allowed {
        if self == F::GetDirectionalDerivative {
            // Its states come first, then the capability: the plant provides it, the
            // controller says it does not.
            //                      Inst Init Step Term Error
            let row: [Allowed; 5] = [N, Y, Y, Y, E];
            return row[State::REACHABLE.iter().position(|&s| s == state).unwrap_or(0)];
        }
        if self.missing_capability().is_some() {
            return Y; // answered with the missing capability wherever it is called
        }
        let row: [Allowed; 5] = match self {
            //                                    Inst Init Step Term Error
            F::GetVersion => [Y, Y, Y, Y, Y],
            F::InstantiateModelExchange | F::InstantiateCoSimulation | F::InstantiateScheduledExecution => {
                [N, N, N, N, N]
            }
            F::SetDebugLogging | F::Reset | F::FreeInstance | F::SetFmuState => [Y, Y, Y, Y, Y],
            F::EnterInitializationMode => [Y, N, N, N, N],
            F::ExitInitializationMode => [N, Y, N, N, N],
            F::Terminate | F::DoStep => [N, N, Y, N, N],
            F::GetFmuState
            | F::FreeFmuState
            | F::SerializedFmuStateSize
            | F::SerializeFmuState
            | F::DeserializeFmuState => [Y, Y, Y, Y, E],
            f if f.is_getter() => [N, Y, Y, Y, Y],
            _ => [Y, Y, Y, N, N], // the setters
        };
        row[State::REACHABLE.iter().position(|&s| s == state).unwrap_or(0)]
    }

    fn is_getter(self) -> bool {
        matches!(self, F::GetFloat64 | F::GetInt32 | F::GetBoolean | F::GetString)
            || Self::ABSENT_GETTERS.contains(&self)
    }

    pub fn outcome_when_allowed(self) -> Outcome {
        self.missing_capability().map_or(Outcome::Ok, Outcome::Unsupported)
    }

    pub fn state_after_success(self, before: State) -> State {
        match self {
            F::EnterInitializationMode => State::InitializationMode,
            F::ExitInitializationMode => State::StepComplete,
            F::Terminate => State::Terminated,
            F::Reset => State::Instantiated,
            _ => before,
        }
    }

    /// A well-formed call on `inst`; `None` for the functions without an instance and for
    /// fmi3FreeInstance.
    pub fn call_well_formed(self, inst: &mut Instance3) -> Option<Status> {
        let md = inst.md();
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
            F::FreeInstance => return None,
            f if !f.takes_instance() => return None,
            F::SetDebugLogging => inst.set_debug_logging(true, &["logEvents", "logStatusError"]),
            F::EnterInitializationMode => inst.enter_initialization_mode(None, 0.0, None),
            F::ExitInitializationMode => inst.exit_initialization_mode(),
            F::Terminate => inst.terminate(),
            F::Reset => inst.reset(),
            F::GetFloat64 => inst.get_real(&[output]).0,
            F::GetInt32 => inst.get_integer(integer.as_slice()).0,
            F::GetBoolean => inst.get_boolean(boolean.as_slice()).0,
            F::SetFloat64 => inst.set_real(&[input], &[0.0]),
            F::SetInt32 => inst.set_integer(&[], &[]),
            F::SetBoolean => inst.set_boolean(&[], &[]),
            F::GetFmuState => {
                let (s, mut state) = inst.get_fmu_state();
                if s == Status::OK {
                    assert_eq!(inst.free_fmu_state(&mut state), Status::OK, "fmi3FreeFMUState");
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
                let mut size = 0usize;
                // SAFETY: a writable slot.
                unsafe { inst.serialized_size_into(inst.some_fmu_state(), &mut size) }
            }
            F::SerializeFmuState => inst.serialize_fmu_state(inst.some_fmu_state()).0,
            F::DeserializeFmuState => {
                let (_, bytes) = inst.serialize_fmu_state(inst.some_fmu_state());
                let (s, mut state) = inst.deserialize_fmu_state(&bytes);
                if s == Status::OK {
                    assert_eq!(inst.free_fmu_state(&mut state), Status::OK, "fmi3FreeFMUState");
                }
                s
            }
            F::DoStep => inst.do_step(STEP),
            // The String and absent-type getters and setters with empty lists, and the
            // functions of missing capabilities with valid arrays.
            // SAFETY: a live instance of this FMU.
            other => Status(unsafe { other.raw(inst.fmu, inst.c(), 0) }),
        };
        Some(status)
    }

    /// The call with a NULL instance and otherwise valid one-element arrays; `None` for the
    /// functions without an instance. fmi3FreeInstance(NULL) returns nothing and gives
    /// `Some(Status::OK)` if it returns at all.
    pub fn call_with_null_instance(self, fmu: &Fmu3) -> Option<Status> {
        if !self.takes_instance() {
            return None;
        }
        if self == F::FreeInstance {
            // SAFETY: NULL must be ignored.
            unsafe { fmu.api.fmi3FreeInstance(ptr::null_mut()) };
            return Some(Status::OK);
        }
        // SAFETY: a NULL instance.
        Some(Status(unsafe { self.raw(fmu, ptr::null_mut(), 1) }))
    }

    /// This getter or setter of a type without variables ([`Function3::ABSENT_GETTERS`],
    /// [`Function3::ABSENT_SETTERS`]) on `c` with `n` references at `vr` and `n_values`
    /// values at `values` (8-byte elements, enough for any of these types; NULL allowed)
    /// and Binary's value sizes at `sizes`.
    ///
    /// # Safety
    /// `c` is NULL or a live instance of `api`'s FMU; `vr` is NULL or holds `n`
    /// references; `values` and `sizes` are NULL or hold max(n, n_values) elements.
    #[allow(clippy::too_many_arguments)] // the C function's arguments, and which one
    pub unsafe fn call_absent(
        self,
        api: &h::Fmi3Binding,
        c: h::fmi3Instance,
        vr: *const u32,
        n: usize,
        values: *mut u64,
        sizes: *mut usize,
        n_values: usize,
    ) -> u32 {
        let (v, m) = (values, n_values);
        // SAFETY: per this function's contract.
        unsafe {
            match self {
                F::GetFloat32 => api.fmi3GetFloat32(c, vr, n, v as *mut f32, m),
                F::GetInt8 => api.fmi3GetInt8(c, vr, n, v as *mut i8, m),
                F::GetUInt8 => api.fmi3GetUInt8(c, vr, n, v as *mut u8, m),
                F::GetInt16 => api.fmi3GetInt16(c, vr, n, v as *mut i16, m),
                F::GetUInt16 => api.fmi3GetUInt16(c, vr, n, v as *mut u16, m),
                F::GetUInt32 => api.fmi3GetUInt32(c, vr, n, v as *mut u32, m),
                F::GetInt64 => api.fmi3GetInt64(c, vr, n, v as *mut i64, m),
                F::GetUInt64 => api.fmi3GetUInt64(c, vr, n, v, m),
                F::GetBinary => api.fmi3GetBinary(c, vr, n, sizes, v as *mut h::fmi3Binary, m),
                F::SetFloat32 => api.fmi3SetFloat32(c, vr, n, v as *const f32, m),
                F::SetInt8 => api.fmi3SetInt8(c, vr, n, v as *const i8, m),
                F::SetUInt8 => api.fmi3SetUInt8(c, vr, n, v as *const u8, m),
                F::SetInt16 => api.fmi3SetInt16(c, vr, n, v as *const i16, m),
                F::SetUInt16 => api.fmi3SetUInt16(c, vr, n, v as *const u16, m),
                F::SetUInt32 => api.fmi3SetUInt32(c, vr, n, v as *const u32, m),
                F::SetInt64 => api.fmi3SetInt64(c, vr, n, v as *const i64, m),
                F::SetUInt64 => api.fmi3SetUInt64(c, vr, n, v, m),
                F::SetBinary => api.fmi3SetBinary(c, vr, n, sizes, v as *const h::fmi3Binary, m),
                other => panic!("{other:?} is not a getter or setter of a type without variables"),
            }
        }
    }

    /// The raw call of this function on `c` with `n` (0 or 1) value references and values
    /// and otherwise valid arrays and slots (a valid-looking but unknown FMU state). Used
    /// with a NULL instance, for the functions the well-formed calls make raw, and by the
    /// fuzzer for the functions of missing capabilities. Not for the functions without an
    /// instance and FreeInstance.
    ///
    /// # Safety
    /// `c` is NULL or a live instance of `fmu`.
    pub unsafe fn raw(self, fmu: &Fmu3, c: h::fmi3Instance, n: usize) -> u32 {
        let api = &fmu.api;
        let vr = [fmu.md.variables.first().map_or(0, |v| v.value_reference)];
        let vr = vr.as_ptr();
        let mut float64 = [0.0f64];
        let (mut i32v, mut u32v, mut u64v) = ([0i32], [0u32], [0u64]);
        let mut boolean = [false];
        let mut string: [h::fmi3String; 1] = [c"".as_ptr()];
        let mut size = [0usize];
        let mut qualifier = [0 as h::fmi3IntervalQualifier];
        let mut kind = [0 as h::fmi3DependencyKind];
        let category: [h::fmi3String; 1] = [c"logEvents".as_ptr()];
        let mut bytes = [0u8; 16];
        let mut state: h::fmi3FMUState = ptr::null_mut();
        let made_up = bytes.as_mut_ptr() as *mut c_void;
        let (mut b1, mut b2, mut b3, mut b4, mut b5) = (false, false, false, false, false);
        let mut t = 0.0f64;
        let p64 = float64.as_mut_ptr();
        // SAFETY: `c` is NULL or live (this function's contract); every array is valid for
        // one element and every slot is writable; the FMU must refuse a NULL instance before
        // it looks at anything else.
        let status = unsafe {
            match self {
                F::GetVersion
                | F::InstantiateModelExchange
                | F::InstantiateCoSimulation
                | F::InstantiateScheduledExecution
                | F::FreeInstance => unreachable!("{self:?} is not called raw"),
                F::SetDebugLogging => api.fmi3SetDebugLogging(c, true, n, category.as_ptr()),
                F::EnterInitializationMode => api.fmi3EnterInitializationMode(c, false, 0.0, 0.0, false, 0.0),
                F::ExitInitializationMode => api.fmi3ExitInitializationMode(c),
                F::EnterEventMode => api.fmi3EnterEventMode(c),
                F::Terminate => api.fmi3Terminate(c),
                F::Reset => api.fmi3Reset(c),
                F::GetFloat32
                | F::GetInt8
                | F::GetUInt8
                | F::GetInt16
                | F::GetUInt16
                | F::GetUInt32
                | F::GetInt64
                | F::GetUInt64
                | F::GetBinary
                | F::SetFloat32
                | F::SetInt8
                | F::SetUInt8
                | F::SetInt16
                | F::SetUInt16
                | F::SetUInt32
                | F::SetInt64
                | F::SetUInt64
                | F::SetBinary => self.call_absent(api, c, vr, n, u64v.as_mut_ptr(), size.as_mut_ptr(), n),
                F::GetFloat64 => api.fmi3GetFloat64(c, vr, n, p64, n),
                F::GetInt32 => api.fmi3GetInt32(c, vr, n, i32v.as_mut_ptr(), n),
                F::GetBoolean => api.fmi3GetBoolean(c, vr, n, boolean.as_mut_ptr(), n),
                F::GetString => api.fmi3GetString(c, vr, n, string.as_mut_ptr(), n),
                F::GetClock => api.fmi3GetClock(c, vr, n, boolean.as_mut_ptr()),
                F::SetFloat64 => api.fmi3SetFloat64(c, vr, n, float64.as_ptr(), n),
                F::SetInt32 => api.fmi3SetInt32(c, vr, n, i32v.as_ptr(), n),
                F::SetBoolean => api.fmi3SetBoolean(c, vr, n, boolean.as_ptr(), n),
                F::SetString => api.fmi3SetString(c, vr, n, string.as_ptr(), n),
                F::SetClock => api.fmi3SetClock(c, vr, n, boolean.as_ptr()),
                F::GetNumberOfVariableDependencies => {
                    api.fmi3GetNumberOfVariableDependencies(c, *vr, size.as_mut_ptr())
                }
                F::GetVariableDependencies => api.fmi3GetVariableDependencies(
                    c,
                    *vr,
                    size.as_mut_ptr(),
                    u32v.as_mut_ptr(),
                    size.as_mut_ptr(),
                    kind.as_mut_ptr(),
                    n,
                ),
                F::GetFmuState => api.fmi3GetFMUState(c, &mut state),
                F::SetFmuState => api.fmi3SetFMUState(c, made_up),
                F::FreeFmuState => api.fmi3FreeFMUState(c, &mut state),
                F::SerializedFmuStateSize => api.fmi3SerializedFMUStateSize(c, made_up, size.as_mut_ptr()),
                F::SerializeFmuState => api.fmi3SerializeFMUState(c, ptr::null_mut(), bytes.as_mut_ptr(), bytes.len()),
                F::DeserializeFmuState => api.fmi3DeserializeFMUState(c, bytes.as_ptr(), bytes.len(), &mut state),
                F::GetDirectionalDerivative => api.fmi3GetDirectionalDerivative(c, vr, n, vr, n, p64, n, p64, n),
                F::GetAdjointDerivative => api.fmi3GetAdjointDerivative(c, vr, n, vr, n, p64, n, p64, n),
                F::EnterConfigurationMode => api.fmi3EnterConfigurationMode(c),
                F::ExitConfigurationMode => api.fmi3ExitConfigurationMode(c),
                F::GetIntervalDecimal => api.fmi3GetIntervalDecimal(c, vr, n, p64, qualifier.as_mut_ptr()),
                F::GetIntervalFraction => {
                    api.fmi3GetIntervalFraction(c, vr, n, u64v.as_mut_ptr(), u64v.as_mut_ptr(), qualifier.as_mut_ptr())
                }
                F::GetShiftDecimal => api.fmi3GetShiftDecimal(c, vr, n, p64),
                F::GetShiftFraction => api.fmi3GetShiftFraction(c, vr, n, u64v.as_mut_ptr(), u64v.as_mut_ptr()),
                F::SetIntervalDecimal => api.fmi3SetIntervalDecimal(c, vr, n, float64.as_ptr()),
                F::SetIntervalFraction => api.fmi3SetIntervalFraction(c, vr, n, u64v.as_ptr(), u64v.as_ptr()),
                F::SetShiftDecimal => api.fmi3SetShiftDecimal(c, vr, n, float64.as_ptr()),
                F::SetShiftFraction => api.fmi3SetShiftFraction(c, vr, n, u64v.as_ptr(), u64v.as_ptr()),
                F::EvaluateDiscreteStates => api.fmi3EvaluateDiscreteStates(c),
                F::UpdateDiscreteStates => {
                    api.fmi3UpdateDiscreteStates(c, &mut b1, &mut b2, &mut b3, &mut b4, &mut b5, &mut t)
                }
                F::EnterContinuousTimeMode => api.fmi3EnterContinuousTimeMode(c),
                F::CompletedIntegratorStep => api.fmi3CompletedIntegratorStep(c, true, &mut b1, &mut b2),
                F::SetTime => api.fmi3SetTime(c, 0.0),
                F::SetContinuousStates => api.fmi3SetContinuousStates(c, float64.as_ptr(), n),
                F::GetContinuousStateDerivatives => api.fmi3GetContinuousStateDerivatives(c, p64, n),
                F::GetEventIndicators => api.fmi3GetEventIndicators(c, p64, n),
                F::GetContinuousStates => api.fmi3GetContinuousStates(c, p64, n),
                F::GetNominalsOfContinuousStates => api.fmi3GetNominalsOfContinuousStates(c, p64, n),
                F::GetNumberOfEventIndicators => api.fmi3GetNumberOfEventIndicators(c, size.as_mut_ptr()),
                F::GetNumberOfContinuousStates => api.fmi3GetNumberOfContinuousStates(c, size.as_mut_ptr()),
                F::EnterStepMode => api.fmi3EnterStepMode(c),
                F::GetOutputDerivatives => api.fmi3GetOutputDerivatives(c, vr, n, i32v.as_ptr(), p64, n),
                F::DoStep => api.fmi3DoStep(c, 0.0, STEP, false, &mut b1, &mut b2, &mut b3, &mut t),
                F::ActivateModelPartition => api.fmi3ActivateModelPartition(c, *vr, 0.0),
            }
        };
        if c.is_null() {
            assert!(
                state.is_null(),
                "{}: wrote an FMU state for a NULL instance",
                self.name()
            );
        }
        status
    }
}

impl CallTable for Function3 {
    type Fmu = Fmu3;

    fn name(self) -> &'static str {
        Function3::name(self)
    }

    fn returns_nothing(self) -> bool {
        self == F::FreeInstance
    }

    fn allowed_in(self, state: State) -> Allowed {
        Function3::allowed_in(self, state)
    }

    fn outcome_when_allowed(self) -> Outcome {
        Function3::outcome_when_allowed(self)
    }

    fn outcome_for(self, md: &crate::md::ModelDescription) -> Outcome {
        if self.missing_capability_of(md).is_none() {
            return Outcome::Ok;
        }
        Function3::outcome_when_allowed(self)
    }

    fn state_after_success(self, before: State) -> State {
        Function3::state_after_success(self, before)
    }

    fn call_well_formed(self, inst: &mut Instance3) -> Option<Status> {
        Function3::call_well_formed(self, inst)
    }

    fn call_with_null_instance(self, fmu: &'static Fmu3) -> Option<Status> {
        Function3::call_with_null_instance(self, fmu)
    }
}
