//! The FMI 3.0 Co-Simulation C ABI: the calls FMI 2.0 does not share with it
//! (instantiation, EnterInitializationMode with the experiment, DoStep with its flags, the
//! value types without variables), each checking its pointers and handing over to the
//! shared [`Instance`] through [`guarded`]. [`export_fmi3!`](crate::export_fmi3) exports
//! every `fmi3*` function of the standard; those of capabilities the FMU does not declare
//! (event mode, clocks, Model Exchange, Scheduled Execution, configuration mode,
//! derivatives) return `fmi3Error` with a log line saying which capability is missing.

use super::{check_value_count, guarded, input_slice, into_handle, output_slice, panic_message, text};
use crate::api::{Api, Call};
use crate::logging::{Fmi3Callback, Logger};
use crate::types::*;
use crate::{FmuModel, Instance, Interface, Status};
use std::ffi::{c_char, CStr};
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::ptr;

const API: Api = Api::Fmi3;

/// Calls the master's `logMessage` callback.
fn invoke_log_message(
    callback: Fmi3Callback,
    environment: fmi3InstanceEnvironment,
    status: Status,
    category: &CStr,
    message: &CStr,
) {
    // SAFETY: the callback was supplied by the master at instantiation and stays valid for
    // the instance's lifetime (FMI 3.0 section 2.3.1); both strings are NUL-terminated and
    // outlive the call.
    unsafe { callback(environment, status.to_c(), category.as_ptr(), message.as_ptr()) }
}

pub fn get_version() -> *const c_char {
    c"3.0".as_ptr()
}

/// # Safety
/// Arguments as in `fmi3InstantiateCoSimulation` of the FMI 3.0 standard; pointers may be
/// NULL.
///
/// `expected_token` is the instantiation token of the build (see [`crate::write_tokens`]),
/// or `None` to derive it from the variable table.
#[allow(clippy::too_many_arguments)]
pub unsafe fn instantiate_co_simulation<M: FmuModel>(
    expected_token: Option<&str>,
    instance_name: fmi3String,
    instantiation_token: fmi3String,
    resource_path: fmi3String,
    _visible: bool,
    logging_on: bool,
    event_mode_used: bool,
    _early_return_allowed: bool,
    _required_intermediate_variables: *const fmi3ValueReference,
    n_required_intermediate_variables: usize,
    instance_environment: fmi3InstanceEnvironment,
    log_message: fmi3LogMessageCallback,
    _intermediate_update: fmi3IntermediateUpdateCallback,
) -> fmi3Instance {
    const F: &str = "fmi3InstantiateCoSimulation";
    let outcome = catch_unwind(AssertUnwindSafe(|| {
        // SAFETY: FMI strings, NULL handled.
        let name = unsafe { text(instance_name) };
        let logger = Logger::new_fmi3(
            log_message,
            instance_environment,
            invoke_log_message,
            name.as_deref().unwrap_or("(NULL)"),
            logging_on,
        );
        let Some(name) = name else {
            logger.status(Status::Error, &format!("{F}: instanceName is NULL"));
            return ptr::null_mut();
        };
        if event_mode_used {
            logger.status(
                Status::Error,
                &format!(
                    "{F}: eventModeUsed = true, but {} has no Event Mode (hasEventMode = false)",
                    M::MODEL_IDENTIFIER
                ),
            );
            return ptr::null_mut();
        }
        // SAFETY: FMI string, NULL handled.
        let Some(token) = (unsafe { text(instantiation_token) }) else {
            logger.status(Status::Error, &format!("{F}: instantiationToken is NULL"));
            return ptr::null_mut();
        };
        // SAFETY: FMI string, NULL handled (an FMU without resources may get NULL).
        let resources = unsafe { text(resource_path) };
        match Instance::<M>::with_expected_token(API, expected_token, &name, &token, resources.as_deref(), logger) {
            Ok(instance) => {
                if n_required_intermediate_variables > 0 {
                    // Early return is never taken and intermediate update never called
                    // (providesIntermediateUpdate = false), so the list has no use.
                    instance.logger().event(&format!(
                        "{F}: {n_required_intermediate_variables} requiredIntermediateVariables ignored: the FMU provides no intermediate update"
                    ));
                }
                into_handle(instance)
            }
            Err(_) => ptr::null_mut(),
        }
    }));
    outcome.unwrap_or_else(|payload| {
        Logger::new_fmi3(
            log_message,
            instance_environment,
            invoke_log_message,
            M::MODEL_IDENTIFIER,
            true,
        )
        .status(
            Status::Error,
            &format!("{F}: internal error (panic: {})", panic_message(&*payload)),
        );
        ptr::null_mut()
    })
}

/// # Safety
/// Arguments as in `fmi3InstantiateModelExchange` of the FMI 3.0 standard; pointers may
/// be NULL. Refused, with the reason logged, unless the model offers Model Exchange in
/// its FMI 3.0 description.
#[allow(clippy::too_many_arguments)]
pub unsafe fn instantiate_model_exchange<M: FmuModel>(
    expected_token: Option<&str>,
    instance_name: fmi3String,
    instantiation_token: fmi3String,
    resource_path: fmi3String,
    _visible: bool,
    logging_on: bool,
    instance_environment: fmi3InstanceEnvironment,
    log_message: fmi3LogMessageCallback,
) -> fmi3Instance {
    const F: &str = "fmi3InstantiateModelExchange";
    if !(M::MODEL_EXCHANGE && M::MODEL_EXCHANGE_FMI3) {
        return instantiate_other::<M>(F, "Model Exchange", instance_environment, log_message);
    }
    let outcome = catch_unwind(AssertUnwindSafe(|| {
        // SAFETY: FMI strings, NULL handled.
        let name = unsafe { text(instance_name) };
        let logger = Logger::new_fmi3(
            log_message,
            instance_environment,
            invoke_log_message,
            name.as_deref().unwrap_or("(NULL)"),
            logging_on,
        );
        let Some(name) = name else {
            logger.status(Status::Error, &format!("{F}: instanceName is NULL"));
            return ptr::null_mut();
        };
        // SAFETY: FMI string, NULL handled.
        let Some(token) = (unsafe { text(instantiation_token) }) else {
            logger.status(Status::Error, &format!("{F}: instantiationToken is NULL"));
            return ptr::null_mut();
        };
        // SAFETY: FMI string, NULL handled.
        let resources = unsafe { text(resource_path) };
        match Instance::<M>::with_interface(
            API,
            Interface::ModelExchange,
            expected_token,
            &name,
            &token,
            resources.as_deref(),
            logger,
        ) {
            Ok(instance) => into_handle(instance),
            Err(_) => ptr::null_mut(),
        }
    }));
    outcome.unwrap_or_else(|payload| {
        Logger::new_fmi3(
            log_message,
            instance_environment,
            invoke_log_message,
            M::MODEL_IDENTIFIER,
            true,
        )
        .status(
            Status::Error,
            &format!("{F}: internal error (panic: {})", panic_message(&*payload)),
        );
        ptr::null_mut()
    })
}

/// # Safety
/// FMI 3.0 contract for `fmi3UpdateDiscreteStates`: six writable out-arguments.
#[allow(clippy::too_many_arguments)]
pub unsafe fn update_discrete_states<M: FmuModel>(
    c: fmi3Instance,
    discrete_states_need_update: *mut bool,
    terminate_simulation: *mut bool,
    nominals_changed: *mut bool,
    values_changed: *mut bool,
    next_event_time_defined: *mut bool,
    next_event_time: *mut f64,
) -> fmi3Status {
    const F: &str = "fmi3UpdateDiscreteStates";
    let flags = [
        (discrete_states_need_update, "discreteStatesNeedUpdate"),
        (terminate_simulation, "terminateSimulation"),
        (nominals_changed, "nominalsOfContinuousStatesChanged"),
        (values_changed, "valuesOfContinuousStatesChanged"),
        (next_event_time_defined, "nextEventTimeDefined"),
    ];
    let check = || {
        for (p, argument) in flags {
            if p.is_null() {
                return Err(crate::FmiError::NullArgument { function: F, argument });
            }
        }
        if next_event_time.is_null() {
            return Err(crate::FmiError::NullArgument {
                function: F,
                argument: "nextEventTime",
            });
        }
        Ok(())
    };
    let write = |info: crate::EventInfo| {
        // SAFETY: every pointer was checked non-NULL before the call; the master passes
        // writable out-arguments valid for the call (FMI 3.0 section 3.2.2).
        unsafe {
            for (p, _) in flags {
                *p = false;
            }
            *next_event_time_defined = info.next_event_time.is_some();
            *next_event_time = info.next_event_time.unwrap_or(0.0);
        }
    };
    // SAFETY: forwarded contract.
    unsafe { super::new_discrete_states::<M>(API, c, F, check, write) }
}

/// # Safety
/// FMI 3.0 contract for `fmi3GetNumberOfContinuousStates` / `fmi3GetNumberOfEventIndicators`.
pub unsafe fn get_number_of<M: FmuModel>(
    c: fmi3Instance,
    function: &'static str,
    states: bool,
    n: *mut usize,
) -> fmi3Status {
    // SAFETY: forwarded contract.
    unsafe {
        guarded::<M>(API, c, function, |i| {
            let out = output_slice(n, 1, function, "n")?;
            out[0] = i.number_of(function, states)?;
            Ok(Status::Ok)
        })
    }
}

/// `fmi3InstantiateScheduledExecution`, and `fmi3InstantiateModelExchange` of a model
/// without it: refused, with the reason sent to the master's logger.
pub fn instantiate_other<M: FmuModel>(
    function: &'static str,
    interface: &'static str,
    instance_environment: fmi3InstanceEnvironment,
    log_message: fmi3LogMessageCallback,
) -> fmi3Instance {
    let _ = catch_unwind(AssertUnwindSafe(|| {
        Logger::new_fmi3(log_message, instance_environment, invoke_log_message, M::MODEL_IDENTIFIER, true).status(
            Status::Error,
            &format!(
                "{function}: {} does not implement {interface}; it is a Co-Simulation FMU (fmi3InstantiateCoSimulation)",
                M::MODEL_IDENTIFIER
            ),
        );
    }));
    ptr::null_mut()
}

/// # Safety
/// `c` is NULL or a live FMI 3.0 instance of `M`.
pub unsafe fn enter_initialization_mode<M: FmuModel>(
    c: fmi3Instance,
    tolerance_defined: bool,
    tolerance: f64,
    start: f64,
    stop_defined: bool,
    stop: f64,
) -> fmi3Status {
    // SAFETY: forwarded contract.
    unsafe {
        guarded::<M>(API, c, Call::EnterInitializationMode.name(API), |i| {
            i.enter_initialization_mode_with(
                tolerance_defined.then_some(tolerance),
                start,
                stop_defined.then_some(stop),
            )
        })
    }
}

/// # Safety
/// The FMI 3.0 contract of `fmi3DoStep`: the four output pointers must be valid; NULL is
/// refused before the step is taken.
#[allow(clippy::too_many_arguments)]
pub unsafe fn do_step<M: FmuModel>(
    c: fmi3Instance,
    current: f64,
    h: f64,
    _no_set_prior: bool,
    event_handling_needed: *mut bool,
    terminate_simulation: *mut bool,
    early_return: *mut bool,
    last_successful_time: *mut f64,
) -> fmi3Status {
    let f = Call::DoStep.name(API);
    // SAFETY: forwarded contract.
    unsafe {
        guarded::<M>(API, c, f, |i| {
            let event = output_slice(event_handling_needed, 1, f, "eventHandlingNeeded")?;
            let terminate = output_slice(terminate_simulation, 1, f, "terminateSimulation")?;
            let early = output_slice(early_return, 1, f, "earlyReturn")?;
            let last = output_slice(last_successful_time, 1, f, "lastSuccessfulTime")?;
            let result = i.do_step(current, h);
            // Steps are synchronous, never end early and raise no events: the flags are
            // false whatever happened, and the time is where the FMU now is.
            event[0] = false;
            terminate[0] = false;
            early[0] = false;
            last[0] = i.last_successful_time();
            result
        })
    }
}

/// Get of a value type none of the FMU's variables has.
///
/// # Safety
/// The FMI 3.0 contract of `fmi3Get<Type>`; the value array is checked, never written.
pub unsafe fn get_absent<M: FmuModel, T>(
    c: fmi3Instance,
    function: &'static str,
    kind: &'static str,
    vr: *const fmi3ValueReference,
    n: usize,
    values: *mut T,
    n_values: usize,
) -> fmi3Status {
    // SAFETY: forwarded contract.
    unsafe {
        guarded::<M>(API, c, function, |i| {
            check_value_count(function, n, n_values)?;
            let refs = input_slice(vr, n, function, "valueReferences")?;
            output_slice(values, n_values, function, "values")?;
            i.get_absent(function, kind, refs)
        })
    }
}

/// Set of a value type none of the FMU's variables has.
///
/// # Safety
/// The FMI 3.0 contract of `fmi3Set<Type>`; the value array is checked, never read.
pub unsafe fn set_absent<M: FmuModel, T>(
    c: fmi3Instance,
    function: &'static str,
    kind: &'static str,
    vr: *const fmi3ValueReference,
    n: usize,
    values: *const T,
    n_values: usize,
) -> fmi3Status {
    // SAFETY: forwarded contract.
    unsafe {
        guarded::<M>(API, c, function, |i| {
            check_value_count(function, n, n_values)?;
            let refs = input_slice(vr, n, function, "valueReferences")?;
            input_slice(values, n_values, function, "values")?;
            i.set_absent(function, kind, refs)
        })
    }
}

/// # Safety
/// `c` is NULL or a live FMI 3.0 instance of `M`; no array is read or written.
pub unsafe fn unsupported<M: FmuModel>(c: fmi3Instance, function: &'static str, why: &'static str) -> fmi3Status {
    // SAFETY: forwarded contract.
    unsafe { super::unsupported::<M>(API, c, function, why) }
}

/// Exports every function of the FMI 3.0 standard for the model type given, each a thin
/// call into [`crate::abi`]. Use once per cdylib, beside [`export_fmi2!`](crate::export_fmi2):
/// the symbols of the two versions do not collide, so one binary serves both FMUs.
#[macro_export]
macro_rules! export_fmi3 {
    ($model:ty) => {
        $crate::export_fmi3!(@exports $model, ::core::option::Option::None);
    };
    ($model:ty, token = $token:expr) => {
        $crate::export_fmi3!(@exports $model, ::core::option::Option::Some($token));
    };
    (@exports $model:ty, $expected_token:expr) => {
        pub mod fmi3_exports {
            #![allow(non_snake_case, clippy::missing_safety_doc, clippy::too_many_arguments)]
            use super::*;
            use $crate::abi;
            use $crate::abi::fmi3;
            use $crate::types::*;
            const API: $crate::Api = $crate::Api::Fmi3;

            #[no_mangle]
            pub extern "C" fn fmi3GetVersion() -> *const ::std::ffi::c_char {
                fmi3::get_version()
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3SetDebugLogging(
                c: fmi3Instance,
                logging_on: fmi3Boolean,
                n: usize,
                categories: *const fmi3String,
            ) -> fmi3Status {
                // SAFETY: the master's FMI 3.0 contract is forwarded unchanged.
                unsafe { abi::set_debug_logging::<$model>(API, c, logging_on, n, categories) }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3InstantiateModelExchange(
                name: fmi3String,
                token: fmi3String,
                resources: fmi3String,
                visible: fmi3Boolean,
                logging_on: fmi3Boolean,
                environment: fmi3InstanceEnvironment,
                log_message: fmi3LogMessageCallback,
            ) -> fmi3Instance {
                // SAFETY: the master's FMI 3.0 contract is forwarded unchanged.
                unsafe {
                    fmi3::instantiate_model_exchange::<$model>(
                        $expected_token,
                        name,
                        token,
                        resources,
                        visible,
                        logging_on,
                        environment,
                        log_message,
                    )
                }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3InstantiateCoSimulation(
                name: fmi3String,
                token: fmi3String,
                resources: fmi3String,
                visible: fmi3Boolean,
                logging_on: fmi3Boolean,
                event_mode_used: fmi3Boolean,
                early_return_allowed: fmi3Boolean,
                required_intermediate: *const fmi3ValueReference,
                n_required_intermediate: usize,
                environment: fmi3InstanceEnvironment,
                log_message: fmi3LogMessageCallback,
                intermediate_update: fmi3IntermediateUpdateCallback,
            ) -> fmi3Instance {
                // SAFETY: the master's FMI 3.0 contract is forwarded unchanged.
                unsafe {
                    fmi3::instantiate_co_simulation::<$model>(
                        $expected_token,
                        name,
                        token,
                        resources,
                        visible,
                        logging_on,
                        event_mode_used,
                        early_return_allowed,
                        required_intermediate,
                        n_required_intermediate,
                        environment,
                        log_message,
                        intermediate_update,
                    )
                }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3InstantiateScheduledExecution(
                _name: fmi3String,
                _token: fmi3String,
                _resources: fmi3String,
                _visible: fmi3Boolean,
                _logging_on: fmi3Boolean,
                environment: fmi3InstanceEnvironment,
                log_message: fmi3LogMessageCallback,
                _clock_update: fmi3ClockUpdateCallback,
                _lock_preemption: fmi3LockPreemptionCallback,
                _unlock_preemption: fmi3UnlockPreemptionCallback,
            ) -> fmi3Instance {
                fmi3::instantiate_other::<$model>(
                    "fmi3InstantiateScheduledExecution",
                    "Scheduled Execution",
                    environment,
                    log_message,
                )
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3FreeInstance(c: fmi3Instance) {
                // SAFETY: the master's FMI 3.0 contract is forwarded unchanged.
                unsafe { abi::free_instance::<$model>(API, c) }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3EnterInitializationMode(
                c: fmi3Instance,
                tolerance_defined: fmi3Boolean,
                tolerance: fmi3Float64,
                start: fmi3Float64,
                stop_defined: fmi3Boolean,
                stop: fmi3Float64,
            ) -> fmi3Status {
                // SAFETY: the master's FMI 3.0 contract is forwarded unchanged.
                unsafe {
                    fmi3::enter_initialization_mode::<$model>(c, tolerance_defined, tolerance, start, stop_defined, stop)
                }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3ExitInitializationMode(c: fmi3Instance) -> fmi3Status {
                // SAFETY: the master's FMI 3.0 contract is forwarded unchanged.
                unsafe { abi::exit_initialization_mode::<$model>(API, c) }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3Terminate(c: fmi3Instance) -> fmi3Status {
                // SAFETY: the master's FMI 3.0 contract is forwarded unchanged.
                unsafe { abi::terminate::<$model>(API, c) }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3Reset(c: fmi3Instance) -> fmi3Status {
                // SAFETY: the master's FMI 3.0 contract is forwarded unchanged.
                unsafe { abi::reset::<$model>(API, c) }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3GetFloat64(
                c: fmi3Instance,
                vr: *const fmi3ValueReference,
                n: usize,
                values: *mut fmi3Float64,
                n_values: usize,
            ) -> fmi3Status {
                // SAFETY: the master's FMI 3.0 contract is forwarded unchanged.
                unsafe { abi::get_values::<$model, fmi3Float64>(API, c, vr, n, values, n_values) }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3SetFloat64(
                c: fmi3Instance,
                vr: *const fmi3ValueReference,
                n: usize,
                values: *const fmi3Float64,
                n_values: usize,
            ) -> fmi3Status {
                // SAFETY: the master's FMI 3.0 contract is forwarded unchanged.
                unsafe { abi::set_values::<$model, fmi3Float64>(API, c, vr, n, values, n_values) }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3GetInt32(
                c: fmi3Instance,
                vr: *const fmi3ValueReference,
                n: usize,
                values: *mut fmi3Int32,
                n_values: usize,
            ) -> fmi3Status {
                // SAFETY: the master's FMI 3.0 contract is forwarded unchanged.
                unsafe { abi::get_values::<$model, fmi3Int32>(API, c, vr, n, values, n_values) }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3SetInt32(
                c: fmi3Instance,
                vr: *const fmi3ValueReference,
                n: usize,
                values: *const fmi3Int32,
                n_values: usize,
            ) -> fmi3Status {
                // SAFETY: the master's FMI 3.0 contract is forwarded unchanged.
                unsafe { abi::set_values::<$model, fmi3Int32>(API, c, vr, n, values, n_values) }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3GetBoolean(
                c: fmi3Instance,
                vr: *const fmi3ValueReference,
                n: usize,
                values: *mut fmi3Boolean,
                n_values: usize,
            ) -> fmi3Status {
                // SAFETY: the master's FMI 3.0 contract is forwarded unchanged.
                unsafe { abi::get_booleans::<$model, fmi3Boolean>(API, c, vr, n, values, n_values, |b| b) }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3SetBoolean(
                c: fmi3Instance,
                vr: *const fmi3ValueReference,
                n: usize,
                values: *const fmi3Boolean,
                n_values: usize,
            ) -> fmi3Status {
                // SAFETY: the master's FMI 3.0 contract is forwarded; the bools are read as
                // bytes, which any bit pattern a C master writes is.
                unsafe { abi::set_booleans::<$model, u8>(API, c, vr, n, values as *const u8, n_values) }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3GetString(
                c: fmi3Instance,
                vr: *const fmi3ValueReference,
                n: usize,
                values: *mut fmi3String,
                n_values: usize,
            ) -> fmi3Status {
                // SAFETY: the master's FMI 3.0 contract is forwarded unchanged.
                unsafe { abi::get_strings::<$model>(API, c, vr, n, values, n_values) }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3SetString(
                c: fmi3Instance,
                vr: *const fmi3ValueReference,
                n: usize,
                values: *const fmi3String,
                n_values: usize,
            ) -> fmi3Status {
                // SAFETY: the master's FMI 3.0 contract is forwarded unchanged.
                unsafe { abi::set_strings::<$model>(API, c, vr, n, values, n_values) }
            }
            $crate::__fmi3_absent_types!($model;
                fmi3GetFloat32 / fmi3SetFloat32: fmi3Float32 = "Float32",
                fmi3GetInt8 / fmi3SetInt8: fmi3Int8 = "Int8",
                fmi3GetUInt8 / fmi3SetUInt8: fmi3UInt8 = "UInt8",
                fmi3GetInt16 / fmi3SetInt16: fmi3Int16 = "Int16",
                fmi3GetUInt16 / fmi3SetUInt16: fmi3UInt16 = "UInt16",
                fmi3GetUInt32 / fmi3SetUInt32: fmi3UInt32 = "UInt32",
                fmi3GetInt64 / fmi3SetInt64: fmi3Int64 = "Int64",
                fmi3GetUInt64 / fmi3SetUInt64: fmi3UInt64 = "UInt64",
            );
            #[no_mangle]
            pub unsafe extern "C" fn fmi3GetBinary(
                c: fmi3Instance,
                vr: *const fmi3ValueReference,
                n: usize,
                _value_sizes: *mut usize,
                values: *mut fmi3Binary,
                n_values: usize,
            ) -> fmi3Status {
                // SAFETY: the master's FMI 3.0 contract is forwarded unchanged.
                unsafe { fmi3::get_absent::<$model, fmi3Binary>(c, "fmi3GetBinary", "Binary", vr, n, values, n_values) }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3SetBinary(
                c: fmi3Instance,
                vr: *const fmi3ValueReference,
                n: usize,
                _value_sizes: *const usize,
                values: *const fmi3Binary,
                n_values: usize,
            ) -> fmi3Status {
                // SAFETY: the master's FMI 3.0 contract is forwarded unchanged.
                unsafe { fmi3::set_absent::<$model, fmi3Binary>(c, "fmi3SetBinary", "Binary", vr, n, values, n_values) }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3GetFMUState(c: fmi3Instance, state: *mut fmi3FMUState) -> fmi3Status {
                // SAFETY: the master's FMI 3.0 contract is forwarded unchanged.
                unsafe { abi::get_fmu_state::<$model>(API, c, state) }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3SetFMUState(c: fmi3Instance, state: fmi3FMUState) -> fmi3Status {
                // SAFETY: the master's FMI 3.0 contract is forwarded unchanged.
                unsafe { abi::set_fmu_state::<$model>(API, c, state) }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3FreeFMUState(c: fmi3Instance, state: *mut fmi3FMUState) -> fmi3Status {
                // SAFETY: the master's FMI 3.0 contract is forwarded unchanged.
                unsafe { abi::free_fmu_state::<$model>(API, c, state) }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3SerializedFMUStateSize(
                c: fmi3Instance,
                state: fmi3FMUState,
                size: *mut usize,
            ) -> fmi3Status {
                // SAFETY: the master's FMI 3.0 contract is forwarded unchanged.
                unsafe { abi::serialized_fmu_state_size::<$model>(API, c, state, size) }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3SerializeFMUState(
                c: fmi3Instance,
                state: fmi3FMUState,
                buffer: *mut fmi3Byte,
                size: usize,
            ) -> fmi3Status {
                // SAFETY: the master's FMI 3.0 contract is forwarded unchanged.
                unsafe { abi::serialize_fmu_state::<$model>(API, c, state, buffer, size) }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3DeserializeFMUState(
                c: fmi3Instance,
                buffer: *const fmi3Byte,
                size: usize,
                state: *mut fmi3FMUState,
            ) -> fmi3Status {
                // SAFETY: the master's FMI 3.0 contract is forwarded unchanged.
                unsafe { abi::deserialize_fmu_state::<$model>(API, c, buffer, size, state) }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3DoStep(
                c: fmi3Instance,
                current: fmi3Float64,
                h: fmi3Float64,
                no_set_prior: fmi3Boolean,
                event_handling_needed: *mut fmi3Boolean,
                terminate_simulation: *mut fmi3Boolean,
                early_return: *mut fmi3Boolean,
                last_successful_time: *mut fmi3Float64,
            ) -> fmi3Status {
                // SAFETY: the master's FMI 3.0 contract is forwarded unchanged.
                unsafe {
                    fmi3::do_step::<$model>(
                        c,
                        current,
                        h,
                        no_set_prior,
                        event_handling_needed,
                        terminate_simulation,
                        early_return,
                        last_successful_time,
                    )
                }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3EnterEventMode(c: fmi3Instance) -> fmi3Status {
                // SAFETY: the master's FMI 3.0 contract is forwarded unchanged.
                unsafe { abi::enter_event_mode::<$model>(API, c, "fmi3EnterEventMode") }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3UpdateDiscreteStates(
                c: fmi3Instance,
                discrete_states_need_update: *mut fmi3Boolean,
                terminate: *mut fmi3Boolean,
                nominals_changed: *mut fmi3Boolean,
                values_changed: *mut fmi3Boolean,
                next_event_time_defined: *mut fmi3Boolean,
                next_event_time: *mut fmi3Float64,
            ) -> fmi3Status {
                // SAFETY: the master's FMI 3.0 contract is forwarded unchanged.
                unsafe {
                    fmi3::update_discrete_states::<$model>(
                        c,
                        discrete_states_need_update,
                        terminate,
                        nominals_changed,
                        values_changed,
                        next_event_time_defined,
                        next_event_time,
                    )
                }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3EnterContinuousTimeMode(c: fmi3Instance) -> fmi3Status {
                // SAFETY: the master's FMI 3.0 contract is forwarded unchanged.
                unsafe { abi::enter_continuous_time_mode::<$model>(API, c, "fmi3EnterContinuousTimeMode") }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3CompletedIntegratorStep(
                c: fmi3Instance,
                _no_set_prior: fmi3Boolean,
                enter_event_mode: *mut fmi3Boolean,
                terminate: *mut fmi3Boolean,
            ) -> fmi3Status {
                // SAFETY: the master's FMI 3.0 contract is forwarded unchanged.
                unsafe {
                    abi::completed_integrator_step::<$model, fmi3Boolean>(
                        API,
                        c,
                        "fmi3CompletedIntegratorStep",
                        enter_event_mode,
                        terminate,
                        |b| b,
                    )
                }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3SetTime(c: fmi3Instance, time: fmi3Float64) -> fmi3Status {
                // SAFETY: the master's FMI 3.0 contract is forwarded unchanged.
                unsafe { abi::set_time::<$model>(API, c, "fmi3SetTime", time) }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3SetContinuousStates(
                c: fmi3Instance,
                x: *const fmi3Float64,
                nx: usize,
            ) -> fmi3Status {
                // SAFETY: the master's FMI 3.0 contract is forwarded unchanged.
                unsafe { abi::set_continuous_states::<$model>(API, c, "fmi3SetContinuousStates", x, nx) }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3GetContinuousStateDerivatives(
                c: fmi3Instance,
                dx: *mut fmi3Float64,
                nx: usize,
            ) -> fmi3Status {
                // SAFETY: the master's FMI 3.0 contract is forwarded unchanged.
                unsafe {
                    abi::get_state_vector::<$model>(
                        API,
                        c,
                        "fmi3GetContinuousStateDerivatives",
                        abi::StateVector::Derivatives,
                        dx,
                        nx,
                    )
                }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3GetEventIndicators(
                c: fmi3Instance,
                z: *mut fmi3Float64,
                n: usize,
            ) -> fmi3Status {
                // SAFETY: the master's FMI 3.0 contract is forwarded unchanged.
                unsafe { abi::get_event_indicators::<$model>(API, c, "fmi3GetEventIndicators", z, n) }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3GetContinuousStates(
                c: fmi3Instance,
                x: *mut fmi3Float64,
                nx: usize,
            ) -> fmi3Status {
                // SAFETY: the master's FMI 3.0 contract is forwarded unchanged.
                unsafe {
                    abi::get_state_vector::<$model>(API, c, "fmi3GetContinuousStates", abi::StateVector::States, x, nx)
                }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3GetNominalsOfContinuousStates(
                c: fmi3Instance,
                x: *mut fmi3Float64,
                nx: usize,
            ) -> fmi3Status {
                // SAFETY: the master's FMI 3.0 contract is forwarded unchanged.
                unsafe {
                    abi::get_state_vector::<$model>(
                        API,
                        c,
                        "fmi3GetNominalsOfContinuousStates",
                        abi::StateVector::Nominals,
                        x,
                        nx,
                    )
                }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3GetNumberOfEventIndicators(c: fmi3Instance, n: *mut usize) -> fmi3Status {
                // SAFETY: the master's FMI 3.0 contract is forwarded unchanged.
                unsafe { fmi3::get_number_of::<$model>(c, "fmi3GetNumberOfEventIndicators", false, n) }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3GetNumberOfContinuousStates(c: fmi3Instance, n: *mut usize) -> fmi3Status {
                // SAFETY: the master's FMI 3.0 contract is forwarded unchanged.
                unsafe { fmi3::get_number_of::<$model>(c, "fmi3GetNumberOfContinuousStates", true, n) }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3GetDirectionalDerivative(
                c: fmi3Instance,
                unknowns: *const fmi3ValueReference,
                n_unknowns: usize,
                knowns: *const fmi3ValueReference,
                n_knowns: usize,
                seed: *const fmi3Float64,
                n_seed: usize,
                sensitivity: *mut fmi3Float64,
                n_sensitivity: usize,
            ) -> fmi3Status {
                // SAFETY: the master's FMI 3.0 contract is forwarded unchanged.
                unsafe {
                    abi::directional_derivative::<$model>(
                        API,
                        c,
                        "fmi3GetDirectionalDerivative",
                        unknowns,
                        n_unknowns,
                        knowns,
                        n_knowns,
                        seed,
                        n_seed,
                        sensitivity,
                        n_sensitivity,
                    )
                }
            }
            $crate::__fmi3_unsupported!($model;
                fmi3EnterStepMode(
                ) => "the FMU has no Event Mode (hasEventMode = false): it is in Step Mode after fmi3ExitInitializationMode";
                fmi3GetClock(
                    _vr: *const fmi3ValueReference,
                    _n: usize,
                    _values: *mut fmi3Clock,
                ) => "the FMU has no clocks";
                fmi3SetClock(
                    _vr: *const fmi3ValueReference,
                    _n: usize,
                    _values: *const fmi3Clock,
                ) => "the FMU has no clocks";
                fmi3GetNumberOfVariableDependencies(
                    _vr: fmi3ValueReference,
                    _n: *mut usize,
                ) => "providesPerElementDependencies is false; the dependencies are in modelDescription.xml";
                fmi3GetVariableDependencies(
                    _dependent: fmi3ValueReference,
                    _element_of_dependent: *mut usize,
                    _independents: *mut fmi3ValueReference,
                    _element_of_independents: *mut usize,
                    _kinds: *mut fmi3DependencyKind,
                    _n: usize,
                ) => "providesPerElementDependencies is false; the dependencies are in modelDescription.xml";
                fmi3GetAdjointDerivative(
                    _unknowns: *const fmi3ValueReference,
                    _n_unknowns: usize,
                    _knowns: *const fmi3ValueReference,
                    _n_knowns: usize,
                    _seed: *const fmi3Float64,
                    _n_seed: usize,
                    _sensitivity: *mut fmi3Float64,
                    _n_sensitivity: usize,
                ) => "providesAdjointDerivatives is false";
                fmi3EnterConfigurationMode() => "the FMU has no structural parameters, so no Configuration Mode";
                fmi3ExitConfigurationMode() => "the FMU has no structural parameters, so no Configuration Mode";
                fmi3GetIntervalDecimal(
                    _vr: *const fmi3ValueReference,
                    _n: usize,
                    _intervals: *mut fmi3Float64,
                    _qualifiers: *mut fmi3IntervalQualifier,
                ) => "the FMU has no clocks";
                fmi3GetIntervalFraction(
                    _vr: *const fmi3ValueReference,
                    _n: usize,
                    _counters: *mut fmi3UInt64,
                    _resolutions: *mut fmi3UInt64,
                    _qualifiers: *mut fmi3IntervalQualifier,
                ) => "the FMU has no clocks";
                fmi3GetShiftDecimal(
                    _vr: *const fmi3ValueReference,
                    _n: usize,
                    _shifts: *mut fmi3Float64,
                ) => "the FMU has no clocks";
                fmi3GetShiftFraction(
                    _vr: *const fmi3ValueReference,
                    _n: usize,
                    _counters: *mut fmi3UInt64,
                    _resolutions: *mut fmi3UInt64,
                ) => "the FMU has no clocks";
                fmi3SetIntervalDecimal(
                    _vr: *const fmi3ValueReference,
                    _n: usize,
                    _intervals: *const fmi3Float64,
                ) => "the FMU has no clocks";
                fmi3SetIntervalFraction(
                    _vr: *const fmi3ValueReference,
                    _n: usize,
                    _counters: *const fmi3UInt64,
                    _resolutions: *const fmi3UInt64,
                ) => "the FMU has no clocks";
                fmi3SetShiftDecimal(
                    _vr: *const fmi3ValueReference,
                    _n: usize,
                    _shifts: *const fmi3Float64,
                ) => "the FMU has no clocks";
                fmi3SetShiftFraction(
                    _vr: *const fmi3ValueReference,
                    _n: usize,
                    _counters: *const fmi3UInt64,
                    _resolutions: *const fmi3UInt64,
                ) => "the FMU has no clocks";
                fmi3EvaluateDiscreteStates() => "providesEvaluateDiscreteStates is false, and hasEventMode is false: Co-Simulation updates discrete states within fmi3DoStep";
                fmi3GetOutputDerivatives(
                    _vr: *const fmi3ValueReference,
                    _n: usize,
                    _orders: *const fmi3Int32,
                    _values: *mut fmi3Float64,
                    _n_values: usize,
                ) => "maxOutputDerivativeOrder is 0";
                fmi3ActivateModelPartition(
                    _clock: fmi3ValueReference,
                    _activation_time: fmi3Float64,
                ) => "Scheduled Execution is not implemented; this is a Co-Simulation FMU";
            );

            /// Compile-time proof that every exported function has the exact type of the
            /// FMI 3.0 header's typedef (fmi-sys generates those from the headers). The
            /// crate using this macro needs fmi-sys (feature fmi3) as a dev-dependency.
            #[cfg(test)]
            mod header_signatures {
                use ::fmi_sys::fmi3 as h;
                const _: h::fmi3GetVersionTYPE = Some(super::fmi3GetVersion);
                const _: h::fmi3SetDebugLoggingTYPE = Some(super::fmi3SetDebugLogging);
                const _: h::fmi3InstantiateModelExchangeTYPE = Some(super::fmi3InstantiateModelExchange);
                const _: h::fmi3InstantiateCoSimulationTYPE = Some(super::fmi3InstantiateCoSimulation);
                const _: h::fmi3InstantiateScheduledExecutionTYPE = Some(super::fmi3InstantiateScheduledExecution);
                const _: h::fmi3FreeInstanceTYPE = Some(super::fmi3FreeInstance);
                const _: h::fmi3EnterInitializationModeTYPE = Some(super::fmi3EnterInitializationMode);
                const _: h::fmi3ExitInitializationModeTYPE = Some(super::fmi3ExitInitializationMode);
                const _: h::fmi3TerminateTYPE = Some(super::fmi3Terminate);
                const _: h::fmi3ResetTYPE = Some(super::fmi3Reset);
                const _: h::fmi3GetFloat64TYPE = Some(super::fmi3GetFloat64);
                const _: h::fmi3SetFloat64TYPE = Some(super::fmi3SetFloat64);
                const _: h::fmi3GetInt32TYPE = Some(super::fmi3GetInt32);
                const _: h::fmi3SetInt32TYPE = Some(super::fmi3SetInt32);
                const _: h::fmi3GetBooleanTYPE = Some(super::fmi3GetBoolean);
                const _: h::fmi3SetBooleanTYPE = Some(super::fmi3SetBoolean);
                const _: h::fmi3GetStringTYPE = Some(super::fmi3GetString);
                const _: h::fmi3SetStringTYPE = Some(super::fmi3SetString);
                const _: h::fmi3GetFloat32TYPE = Some(super::fmi3GetFloat32);
                const _: h::fmi3SetFloat32TYPE = Some(super::fmi3SetFloat32);
                const _: h::fmi3GetInt8TYPE = Some(super::fmi3GetInt8);
                const _: h::fmi3SetInt8TYPE = Some(super::fmi3SetInt8);
                const _: h::fmi3GetUInt8TYPE = Some(super::fmi3GetUInt8);
                const _: h::fmi3SetUInt8TYPE = Some(super::fmi3SetUInt8);
                const _: h::fmi3GetInt16TYPE = Some(super::fmi3GetInt16);
                const _: h::fmi3SetInt16TYPE = Some(super::fmi3SetInt16);
                const _: h::fmi3GetUInt16TYPE = Some(super::fmi3GetUInt16);
                const _: h::fmi3SetUInt16TYPE = Some(super::fmi3SetUInt16);
                const _: h::fmi3GetUInt32TYPE = Some(super::fmi3GetUInt32);
                const _: h::fmi3SetUInt32TYPE = Some(super::fmi3SetUInt32);
                const _: h::fmi3GetInt64TYPE = Some(super::fmi3GetInt64);
                const _: h::fmi3SetInt64TYPE = Some(super::fmi3SetInt64);
                const _: h::fmi3GetUInt64TYPE = Some(super::fmi3GetUInt64);
                const _: h::fmi3SetUInt64TYPE = Some(super::fmi3SetUInt64);
                const _: h::fmi3GetBinaryTYPE = Some(super::fmi3GetBinary);
                const _: h::fmi3SetBinaryTYPE = Some(super::fmi3SetBinary);
                const _: h::fmi3GetFMUStateTYPE = Some(super::fmi3GetFMUState);
                const _: h::fmi3SetFMUStateTYPE = Some(super::fmi3SetFMUState);
                const _: h::fmi3FreeFMUStateTYPE = Some(super::fmi3FreeFMUState);
                const _: h::fmi3SerializedFMUStateSizeTYPE = Some(super::fmi3SerializedFMUStateSize);
                const _: h::fmi3SerializeFMUStateTYPE = Some(super::fmi3SerializeFMUState);
                const _: h::fmi3DeserializeFMUStateTYPE = Some(super::fmi3DeserializeFMUState);
                const _: h::fmi3DoStepTYPE = Some(super::fmi3DoStep);
                const _: h::fmi3EnterEventModeTYPE = Some(super::fmi3EnterEventMode);
                const _: h::fmi3EnterStepModeTYPE = Some(super::fmi3EnterStepMode);
                const _: h::fmi3GetClockTYPE = Some(super::fmi3GetClock);
                const _: h::fmi3SetClockTYPE = Some(super::fmi3SetClock);
                const _: h::fmi3GetNumberOfVariableDependenciesTYPE = Some(super::fmi3GetNumberOfVariableDependencies);
                const _: h::fmi3GetVariableDependenciesTYPE = Some(super::fmi3GetVariableDependencies);
                const _: h::fmi3GetDirectionalDerivativeTYPE = Some(super::fmi3GetDirectionalDerivative);
                const _: h::fmi3GetAdjointDerivativeTYPE = Some(super::fmi3GetAdjointDerivative);
                const _: h::fmi3EnterConfigurationModeTYPE = Some(super::fmi3EnterConfigurationMode);
                const _: h::fmi3ExitConfigurationModeTYPE = Some(super::fmi3ExitConfigurationMode);
                const _: h::fmi3GetIntervalDecimalTYPE = Some(super::fmi3GetIntervalDecimal);
                const _: h::fmi3GetIntervalFractionTYPE = Some(super::fmi3GetIntervalFraction);
                const _: h::fmi3GetShiftDecimalTYPE = Some(super::fmi3GetShiftDecimal);
                const _: h::fmi3GetShiftFractionTYPE = Some(super::fmi3GetShiftFraction);
                const _: h::fmi3SetIntervalDecimalTYPE = Some(super::fmi3SetIntervalDecimal);
                const _: h::fmi3SetIntervalFractionTYPE = Some(super::fmi3SetIntervalFraction);
                const _: h::fmi3SetShiftDecimalTYPE = Some(super::fmi3SetShiftDecimal);
                const _: h::fmi3SetShiftFractionTYPE = Some(super::fmi3SetShiftFraction);
                const _: h::fmi3EvaluateDiscreteStatesTYPE = Some(super::fmi3EvaluateDiscreteStates);
                const _: h::fmi3UpdateDiscreteStatesTYPE = Some(super::fmi3UpdateDiscreteStates);
                const _: h::fmi3EnterContinuousTimeModeTYPE = Some(super::fmi3EnterContinuousTimeMode);
                const _: h::fmi3CompletedIntegratorStepTYPE = Some(super::fmi3CompletedIntegratorStep);
                const _: h::fmi3SetTimeTYPE = Some(super::fmi3SetTime);
                const _: h::fmi3SetContinuousStatesTYPE = Some(super::fmi3SetContinuousStates);
                const _: h::fmi3GetContinuousStateDerivativesTYPE = Some(super::fmi3GetContinuousStateDerivatives);
                const _: h::fmi3GetEventIndicatorsTYPE = Some(super::fmi3GetEventIndicators);
                const _: h::fmi3GetContinuousStatesTYPE = Some(super::fmi3GetContinuousStates);
                const _: h::fmi3GetNominalsOfContinuousStatesTYPE = Some(super::fmi3GetNominalsOfContinuousStates);
                const _: h::fmi3GetNumberOfEventIndicatorsTYPE = Some(super::fmi3GetNumberOfEventIndicators);
                const _: h::fmi3GetNumberOfContinuousStatesTYPE = Some(super::fmi3GetNumberOfContinuousStates);
                const _: h::fmi3GetOutputDerivativesTYPE = Some(super::fmi3GetOutputDerivatives);
                const _: h::fmi3ActivateModelPartitionTYPE = Some(super::fmi3ActivateModelPartition);

                /// The number of functions the standard's fmi3FunctionTypes.h declares.
                pub const EXPORTED: usize = 75;
            }
        }
    };
}

/// The Get/Set pairs of [`export_fmi3!`] for the value types no variable has.
#[doc(hidden)]
#[macro_export]
macro_rules! __fmi3_absent_types {
    ($model:ty; $($get:ident / $set:ident : $c_type:ty = $kind:literal,)*) => {
        $(
            #[no_mangle]
            pub unsafe extern "C" fn $get(
                c: fmi3Instance,
                vr: *const fmi3ValueReference,
                n: usize,
                values: *mut $c_type,
                n_values: usize,
            ) -> fmi3Status {
                // SAFETY: the master's FMI 3.0 contract is forwarded unchanged.
                unsafe { fmi3::get_absent::<$model, $c_type>(c, stringify!($get), $kind, vr, n, values, n_values) }
            }
            #[no_mangle]
            pub unsafe extern "C" fn $set(
                c: fmi3Instance,
                vr: *const fmi3ValueReference,
                n: usize,
                values: *const $c_type,
                n_values: usize,
            ) -> fmi3Status {
                // SAFETY: the master's FMI 3.0 contract is forwarded unchanged.
                unsafe { fmi3::set_absent::<$model, $c_type>(c, stringify!($set), $kind, vr, n, values, n_values) }
            }
        )*
    };
}

/// The functions of [`export_fmi3!`] whose capability the FMU does not declare: each
/// returns fmi3Error with a log line saying which capability is missing, and touches no
/// argument but the instance.
#[doc(hidden)]
#[macro_export]
macro_rules! __fmi3_unsupported {
    ($model:ty; $($name:ident ($($argument:ident : $c_type:ty),* $(,)?) => $why:literal;)*) => {
        $(
            #[no_mangle]
            pub unsafe extern "C" fn $name(c: fmi3Instance, $($argument: $c_type),*) -> fmi3Status {
                // SAFETY: the master's FMI 3.0 contract is forwarded; no array is touched.
                unsafe { fmi3::unsupported::<$model>(c, stringify!($name), $why) }
            }
        )*
    };
}
