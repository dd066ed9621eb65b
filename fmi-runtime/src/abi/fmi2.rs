//! The FMI 2.0 C ABI: each function checks its pointers, converts C arguments and hands
//! over to the shared [`Instance`] through [`guarded`], which catches panics.
//! [`export_fmi2!`](crate::export_fmi2) generates the 34 exported symbols that call these.

use super::{guarded as guarded_any, into_handle, output_slice, panic_message, text};
use crate::api::Api;
use crate::logging::{Fmi2Callback, Logger};
use crate::types::*;
use crate::{FmiError, FmuModel, Instance, Interface};
use std::ffi::{c_char, CStr};
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::ptr;

const API: Api = Api::Fmi2;

/// # Safety
/// `c` is NULL or a pointer returned by [`instantiate`] for the same `M`.
unsafe fn guarded<M: FmuModel>(
    c: fmi2Component,
    function: &'static str,
    body: impl FnOnce(&mut Instance<M>) -> Result<Status, FmiError>,
) -> fmi2Status {
    // SAFETY: forwarded contract.
    unsafe { guarded_any::<M>(API, c, function, body) }
}

/// Calls the master's logger with the format "%s" and the message as its only argument.
fn invoke_logger(
    callback: Fmi2Callback,
    environment: fmi2ComponentEnvironment,
    instance_name: &CStr,
    status: Status,
    category: &CStr,
    message: &CStr,
) {
    // SAFETY: the callback was supplied by the master in fmi2CallbackFunctions and stays
    // valid for the instance's lifetime (FMI 2.0 section 2.1.5); every string passed is
    // NUL-terminated and outlives the call, and "%s" consumes exactly the one string
    // argument that follows it.
    unsafe {
        callback(
            environment,
            instance_name.as_ptr(),
            status.to_c(),
            category.as_ptr(),
            c"%s".as_ptr(),
            message.as_ptr(),
        );
    }
}

/// FMI 2.0's Boolean is a C int: 1 for true.
pub fn to_fmi2_boolean(value: bool) -> fmi2Boolean {
    if value {
        fmi2True
    } else {
        fmi2False
    }
}

pub fn get_types_platform() -> *const c_char {
    c"default".as_ptr()
}

pub fn get_version() -> *const c_char {
    c"2.0".as_ptr()
}

/// `expected_guid` is the GUID of the build (see [`crate::write_tokens`]), or `None` to
/// derive it from the variable table.
///
/// # Safety
/// Arguments as in `fmi2Instantiate` of the FMI 2.0 standard; pointers may be NULL.
#[allow(clippy::too_many_arguments)]
pub unsafe fn instantiate<M: FmuModel>(
    expected_guid: Option<&str>,
    instance_name: fmi2String,
    fmu_type: fmi2Type,
    guid: fmi2String,
    resource_location: fmi2String,
    functions: *const fmi2CallbackFunctions,
    _visible: fmi2Boolean,
    logging_on: fmi2Boolean,
) -> fmi2Component {
    // Copy the callbacks: the struct is only valid during this call. Outside the panic
    // guard, so that a panic can still be reported through them.
    let callbacks = if functions.is_null() {
        None
    } else {
        // SAFETY: non-NULL, points to the master's fmi2CallbackFunctions for this call.
        Some(unsafe { *functions })
    };
    let (callback, environment) = callbacks.map_or((None, ptr::null_mut()), |f| (f.logger, f.componentEnvironment));
    let outcome = catch_unwind(AssertUnwindSafe(|| {
        // SAFETY: FMI strings, NULL handled.
        let name = unsafe { text(instance_name) };
        let logger = Logger::new(
            callback,
            environment,
            invoke_logger,
            name.as_deref().unwrap_or("(NULL)"),
            logging_on != 0,
        );
        let Some(name) = name else {
            logger.status(Status::Error, "fmi2Instantiate: instanceName is NULL");
            return ptr::null_mut();
        };
        let interface = match fmu_type {
            t if t == fmi2CoSimulation => Interface::CoSimulation,
            t if t == fmi2ModelExchange && M::MODEL_EXCHANGE => Interface::ModelExchange,
            _ => {
                let offered = if M::MODEL_EXCHANGE {
                    "Model Exchange (0) and Co-Simulation (1)"
                } else {
                    "Co-Simulation (1) only"
                };
                logger.status(
                    Status::Error,
                    &format!(
                        "fmi2Instantiate: fmuType {fmu_type} requested; {} supports {offered}",
                        M::MODEL_IDENTIFIER
                    ),
                );
                return ptr::null_mut();
            }
        };
        // SAFETY: FMI strings, NULL handled.
        let Some(guid) = (unsafe { text(guid) }) else {
            logger.status(Status::Error, "fmi2Instantiate: fmuGUID is NULL");
            return ptr::null_mut();
        };
        // SAFETY: FMI string, NULL handled.
        let resources = unsafe { text(resource_location) };
        match Instance::<M>::with_interface(
            API,
            interface,
            expected_guid,
            &name,
            &guid,
            resources.as_deref(),
            logger,
        ) {
            Ok(instance) => into_handle(instance),
            Err(_) => ptr::null_mut(),
        }
    }));
    outcome.unwrap_or_else(|payload| {
        Logger::new(callback, environment, invoke_logger, M::MODEL_IDENTIFIER, true).status(
            Status::Error,
            &format!("fmi2Instantiate: internal error (panic: {})", panic_message(&*payload)),
        );
        ptr::null_mut()
    })
}

/// # Safety
/// FMI 2.0 contract for `fmi2SetupExperiment`.
pub unsafe fn setup_experiment<M: FmuModel>(
    c: fmi2Component,
    tolerance_defined: fmi2Boolean,
    tolerance: f64,
    start: f64,
    stop_defined: fmi2Boolean,
    stop: f64,
) -> fmi2Status {
    // SAFETY: forwarded contract.
    unsafe {
        guarded::<M>(c, "fmi2SetupExperiment", |i| {
            i.setup_experiment(
                (tolerance_defined != 0).then_some(tolerance),
                start,
                (stop_defined != 0).then_some(stop),
            )
        })
    }
}

/// # Safety
/// `c` is NULL or a live instance of `M`.
pub unsafe fn enter_initialization_mode<M: FmuModel>(c: fmi2Component) -> fmi2Status {
    // SAFETY: forwarded contract.
    unsafe { guarded::<M>(c, "fmi2EnterInitializationMode", |i| i.enter_initialization_mode()) }
}

/// # Safety
/// `c` is NULL or a live instance of `M`.
pub unsafe fn do_step<M: FmuModel>(c: fmi2Component, current: f64, h: f64, _no_set_prior: fmi2Boolean) -> fmi2Status {
    // SAFETY: forwarded contract.
    unsafe { guarded::<M>(c, "fmi2DoStep", |i| i.do_step(current, h)) }
}

/// # Safety
/// `c` is NULL or a live instance of `M`.
pub unsafe fn cancel_step<M: FmuModel>(c: fmi2Component) -> fmi2Status {
    // SAFETY: forwarded contract.
    unsafe { guarded::<M>(c, "fmi2CancelStep", |i| i.cancel_step()) }
}

/// # Safety
/// FMI 2.0 contract for `fmi2GetStatus`.
pub unsafe fn get_status<M: FmuModel>(c: fmi2Component, kind: fmi2StatusKind, value: *mut fmi2Status) -> fmi2Status {
    const F: &str = "fmi2GetStatus";
    // SAFETY: forwarded contract.
    unsafe {
        guarded::<M>(c, F, |i| {
            let out = output_slice(value, 1, F, "value")?;
            let (status, answer) = i.get_status(kind)?;
            out[0] = answer.to_c();
            Ok(status)
        })
    }
}

/// # Safety
/// FMI 2.0 contract for `fmi2GetRealStatus`.
pub unsafe fn get_real_status<M: FmuModel>(c: fmi2Component, kind: fmi2StatusKind, value: *mut f64) -> fmi2Status {
    const F: &str = "fmi2GetRealStatus";
    // SAFETY: forwarded contract.
    unsafe {
        guarded::<M>(c, F, |i| {
            let out = output_slice(value, 1, F, "value")?;
            let (status, answer) = i.get_real_status(kind)?;
            out[0] = answer;
            Ok(status)
        })
    }
}

/// # Safety
/// FMI 2.0 contract for `fmi2GetIntegerStatus`.
pub unsafe fn get_integer_status<M: FmuModel>(
    c: fmi2Component,
    kind: fmi2StatusKind,
    value: *mut fmi2Integer,
) -> fmi2Status {
    const F: &str = "fmi2GetIntegerStatus";
    // SAFETY: forwarded contract.
    unsafe {
        guarded::<M>(c, F, |i| {
            output_slice(value, 1, F, "value")?;
            i.get_integer_status(kind)
        })
    }
}

/// # Safety
/// FMI 2.0 contract for `fmi2GetBooleanStatus`.
pub unsafe fn get_boolean_status<M: FmuModel>(
    c: fmi2Component,
    kind: fmi2StatusKind,
    value: *mut fmi2Boolean,
) -> fmi2Status {
    const F: &str = "fmi2GetBooleanStatus";
    // SAFETY: forwarded contract.
    unsafe {
        guarded::<M>(c, F, |i| {
            let out = output_slice(value, 1, F, "value")?;
            let (status, answer) = i.get_boolean_status(kind)?;
            out[0] = if answer { fmi2True } else { fmi2False };
            Ok(status)
        })
    }
}

/// # Safety
/// FMI 2.0 contract for `fmi2GetStringStatus`.
pub unsafe fn get_string_status<M: FmuModel>(
    c: fmi2Component,
    kind: fmi2StatusKind,
    value: *mut fmi2String,
) -> fmi2Status {
    const F: &str = "fmi2GetStringStatus";
    // SAFETY: forwarded contract.
    unsafe {
        guarded::<M>(c, F, |i| {
            output_slice(value, 1, F, "value")?;
            i.get_string_status(kind)
        })
    }
}

/// # Safety
/// FMI 2.0 contract for `fmi2NewDiscreteStates`.
pub unsafe fn new_discrete_states<M: FmuModel>(c: fmi2Component, info: *mut fmi2EventInfo) -> fmi2Status {
    const F: &str = "fmi2NewDiscreteStates";
    let check = || {
        if info.is_null() {
            Err(FmiError::NullArgument {
                function: F,
                argument: "fmi2eventInfo",
            })
        } else {
            Ok(())
        }
    };
    let write = |answer: crate::EventInfo| {
        // SAFETY: non-NULL (checked before the call), the master's fmi2EventInfo for this call.
        let out = unsafe { &mut *info };
        *out = fmi2EventInfo {
            newDiscreteStatesNeeded: fmi2False,
            terminateSimulation: fmi2False,
            nominalsOfContinuousStatesChanged: fmi2False,
            valuesOfContinuousStatesChanged: fmi2False,
            nextEventTimeDefined: to_fmi2_boolean(answer.next_event_time.is_some()),
            nextEventTime: answer.next_event_time.unwrap_or(0.0),
        };
    };
    // SAFETY: forwarded contract.
    unsafe { super::new_discrete_states::<M>(API, c, F, check, write) }
}

/// Exports the 44 functions of FMI 2.0 (the 25 common ones, the 10 of Model Exchange and
/// the 9 of Co-Simulation) for the model type given, each a thin call into
/// [`crate::abi`]. Use once per cdylib. A model without Model Exchange refuses
/// instantiation as such, so its Model Exchange functions only ever see a Co-Simulation
/// instance and say so.
#[macro_export]
macro_rules! export_fmi2 {
    ($model:ty) => {
        $crate::export_fmi2!(@exports $model, ::core::option::Option::None);
    };
    ($model:ty, guid = $guid:expr) => {
        $crate::export_fmi2!(@exports $model, ::core::option::Option::Some($guid));
    };
    (@exports $model:ty, $expected_guid:expr) => {
        pub mod fmi2_exports {
            #![allow(non_snake_case, clippy::missing_safety_doc)]
            use super::*;
            use $crate::abi;
            use $crate::abi::fmi2;
            const API: $crate::Api = $crate::Api::Fmi2;
            use $crate::types::*;

            #[no_mangle]
            pub extern "C" fn fmi2GetTypesPlatform() -> fmi2String {
                fmi2::get_types_platform()
            }
            #[no_mangle]
            pub extern "C" fn fmi2GetVersion() -> fmi2String {
                fmi2::get_version()
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi2SetDebugLogging(
                c: fmi2Component,
                logging_on: fmi2Boolean,
                n: usize,
                categories: *const fmi2String,
            ) -> fmi2Status {
                // SAFETY: the master's FMI 2.0 contract is forwarded unchanged.
                unsafe { abi::set_debug_logging::<$model>(API, c, logging_on != 0, n, categories) }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi2Instantiate(
                name: fmi2String,
                fmu_type: fmi2Type,
                guid: fmi2String,
                resources: fmi2String,
                functions: *const fmi2CallbackFunctions,
                visible: fmi2Boolean,
                logging_on: fmi2Boolean,
            ) -> fmi2Component {
                // SAFETY: the master's FMI 2.0 contract is forwarded unchanged.
                unsafe {
                    fmi2::instantiate::<$model>(
                        $expected_guid,
                        name,
                        fmu_type,
                        guid,
                        resources,
                        functions,
                        visible,
                        logging_on,
                    )
                }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi2FreeInstance(c: fmi2Component) {
                // SAFETY: the master's FMI 2.0 contract is forwarded unchanged.
                unsafe { abi::free_instance::<$model>(API, c) }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi2SetupExperiment(
                c: fmi2Component,
                tol_defined: fmi2Boolean,
                tol: fmi2Real,
                start: fmi2Real,
                stop_defined: fmi2Boolean,
                stop: fmi2Real,
            ) -> fmi2Status {
                // SAFETY: the master's FMI 2.0 contract is forwarded unchanged.
                unsafe { fmi2::setup_experiment::<$model>(c, tol_defined, tol, start, stop_defined, stop) }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi2EnterInitializationMode(c: fmi2Component) -> fmi2Status {
                // SAFETY: the master's FMI 2.0 contract is forwarded unchanged.
                unsafe { fmi2::enter_initialization_mode::<$model>(c) }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi2ExitInitializationMode(c: fmi2Component) -> fmi2Status {
                // SAFETY: the master's FMI 2.0 contract is forwarded unchanged.
                unsafe { abi::exit_initialization_mode::<$model>(API, c) }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi2Terminate(c: fmi2Component) -> fmi2Status {
                // SAFETY: the master's FMI 2.0 contract is forwarded unchanged.
                unsafe { abi::terminate::<$model>(API, c) }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi2Reset(c: fmi2Component) -> fmi2Status {
                // SAFETY: the master's FMI 2.0 contract is forwarded unchanged.
                unsafe { abi::reset::<$model>(API, c) }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi2GetReal(
                c: fmi2Component,
                vr: *const fmi2ValueReference,
                n: usize,
                value: *mut fmi2Real,
            ) -> fmi2Status {
                // SAFETY: the master's FMI 2.0 contract is forwarded unchanged.
                unsafe { abi::get_values::<$model, fmi2Real>(API, c, vr, n, value, n) }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi2GetInteger(
                c: fmi2Component,
                vr: *const fmi2ValueReference,
                n: usize,
                value: *mut fmi2Integer,
            ) -> fmi2Status {
                // SAFETY: the master's FMI 2.0 contract is forwarded unchanged.
                unsafe { abi::get_values::<$model, fmi2Integer>(API, c, vr, n, value, n) }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi2GetBoolean(
                c: fmi2Component,
                vr: *const fmi2ValueReference,
                n: usize,
                value: *mut fmi2Boolean,
            ) -> fmi2Status {
                // SAFETY: the master's FMI 2.0 contract is forwarded unchanged.
                unsafe { abi::get_booleans::<$model, fmi2Boolean>(API, c, vr, n, value, n, fmi2::to_fmi2_boolean) }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi2GetString(
                c: fmi2Component,
                vr: *const fmi2ValueReference,
                n: usize,
                value: *mut fmi2String,
            ) -> fmi2Status {
                // SAFETY: the master's FMI 2.0 contract is forwarded unchanged.
                unsafe { abi::get_strings::<$model>(API, c, vr, n, value, n) }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi2SetReal(
                c: fmi2Component,
                vr: *const fmi2ValueReference,
                n: usize,
                value: *const fmi2Real,
            ) -> fmi2Status {
                // SAFETY: the master's FMI 2.0 contract is forwarded unchanged.
                unsafe { abi::set_values::<$model, fmi2Real>(API, c, vr, n, value, n) }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi2SetInteger(
                c: fmi2Component,
                vr: *const fmi2ValueReference,
                n: usize,
                value: *const fmi2Integer,
            ) -> fmi2Status {
                // SAFETY: the master's FMI 2.0 contract is forwarded unchanged.
                unsafe { abi::set_values::<$model, fmi2Integer>(API, c, vr, n, value, n) }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi2SetBoolean(
                c: fmi2Component,
                vr: *const fmi2ValueReference,
                n: usize,
                value: *const fmi2Boolean,
            ) -> fmi2Status {
                // SAFETY: the master's FMI 2.0 contract is forwarded unchanged.
                unsafe { abi::set_booleans::<$model, fmi2Boolean>(API, c, vr, n, value, n) }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi2SetString(
                c: fmi2Component,
                vr: *const fmi2ValueReference,
                n: usize,
                value: *const fmi2String,
            ) -> fmi2Status {
                // SAFETY: the master's FMI 2.0 contract is forwarded unchanged.
                unsafe { abi::set_strings::<$model>(API, c, vr, n, value, n) }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi2GetFMUstate(c: fmi2Component, state: *mut fmi2FMUstate) -> fmi2Status {
                // SAFETY: the master's FMI 2.0 contract is forwarded unchanged.
                unsafe { abi::get_fmu_state::<$model>(API, c, state) }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi2SetFMUstate(c: fmi2Component, state: fmi2FMUstate) -> fmi2Status {
                // SAFETY: the master's FMI 2.0 contract is forwarded unchanged.
                unsafe { abi::set_fmu_state::<$model>(API, c, state) }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi2FreeFMUstate(c: fmi2Component, state: *mut fmi2FMUstate) -> fmi2Status {
                // SAFETY: the master's FMI 2.0 contract is forwarded unchanged.
                unsafe { abi::free_fmu_state::<$model>(API, c, state) }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi2SerializedFMUstateSize(
                c: fmi2Component,
                state: fmi2FMUstate,
                size: *mut usize,
            ) -> fmi2Status {
                // SAFETY: the master's FMI 2.0 contract is forwarded unchanged.
                unsafe { abi::serialized_fmu_state_size::<$model>(API, c, state, size) }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi2SerializeFMUstate(
                c: fmi2Component,
                state: fmi2FMUstate,
                buffer: *mut fmi2Byte,
                size: usize,
            ) -> fmi2Status {
                // SAFETY: the master's FMI 2.0 contract is forwarded unchanged.
                unsafe { abi::serialize_fmu_state::<$model>(API, c, state, buffer as *mut u8, size) }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi2DeSerializeFMUstate(
                c: fmi2Component,
                buffer: *const fmi2Byte,
                size: usize,
                state: *mut fmi2FMUstate,
            ) -> fmi2Status {
                // SAFETY: the master's FMI 2.0 contract is forwarded unchanged.
                unsafe { abi::deserialize_fmu_state::<$model>(API, c, buffer as *const u8, size, state) }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi2GetDirectionalDerivative(
                c: fmi2Component,
                unknown: *const fmi2ValueReference,
                n_unknown: usize,
                known: *const fmi2ValueReference,
                n_known: usize,
                dv_known: *const fmi2Real,
                dv_unknown: *mut fmi2Real,
            ) -> fmi2Status {
                // SAFETY: the master's FMI 2.0 contract is forwarded unchanged (one length per
                // pair of arrays).
                unsafe {
                    abi::directional_derivative::<$model>(
                        API,
                        c,
                        "fmi2GetDirectionalDerivative",
                        unknown,
                        n_unknown,
                        known,
                        n_known,
                        dv_known,
                        n_known,
                        dv_unknown,
                        n_unknown,
                    )
                }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi2SetRealInputDerivatives(
                c: fmi2Component,
                _vr: *const fmi2ValueReference,
                _n: usize,
                _order: *const fmi2Integer,
                _value: *const fmi2Real,
            ) -> fmi2Status {
                // SAFETY: the master's FMI 2.0 contract is forwarded unchanged; the arrays are not read.
                unsafe {
                    abi::unsupported::<$model>(
                        API,
                        c,
                        "fmi2SetRealInputDerivatives",
                        "canInterpolateInputs is false",
                    )
                }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi2GetRealOutputDerivatives(
                c: fmi2Component,
                _vr: *const fmi2ValueReference,
                _n: usize,
                _order: *const fmi2Integer,
                _value: *mut fmi2Real,
            ) -> fmi2Status {
                // SAFETY: the master's FMI 2.0 contract is forwarded unchanged; the arrays are not read.
                unsafe {
                    abi::unsupported::<$model>(
                        API,
                        c,
                        "fmi2GetRealOutputDerivatives",
                        "maxOutputDerivativeOrder is 0",
                    )
                }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi2EnterEventMode(c: fmi2Component) -> fmi2Status {
                // SAFETY: the master's FMI 2.0 contract is forwarded unchanged.
                unsafe { abi::enter_event_mode::<$model>(API, c, "fmi2EnterEventMode") }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi2NewDiscreteStates(
                c: fmi2Component,
                info: *mut fmi2EventInfo,
            ) -> fmi2Status {
                // SAFETY: the master's FMI 2.0 contract is forwarded unchanged.
                unsafe { fmi2::new_discrete_states::<$model>(c, info) }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi2EnterContinuousTimeMode(c: fmi2Component) -> fmi2Status {
                // SAFETY: the master's FMI 2.0 contract is forwarded unchanged.
                unsafe { abi::enter_continuous_time_mode::<$model>(API, c, "fmi2EnterContinuousTimeMode") }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi2CompletedIntegratorStep(
                c: fmi2Component,
                _no_set_prior: fmi2Boolean,
                enter_event_mode: *mut fmi2Boolean,
                terminate: *mut fmi2Boolean,
            ) -> fmi2Status {
                // SAFETY: the master's FMI 2.0 contract is forwarded unchanged.
                unsafe {
                    abi::completed_integrator_step::<$model, fmi2Boolean>(
                        API,
                        c,
                        "fmi2CompletedIntegratorStep",
                        enter_event_mode,
                        terminate,
                        fmi2::to_fmi2_boolean,
                    )
                }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi2SetTime(c: fmi2Component, time: fmi2Real) -> fmi2Status {
                // SAFETY: the master's FMI 2.0 contract is forwarded unchanged.
                unsafe { abi::set_time::<$model>(API, c, "fmi2SetTime", time) }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi2SetContinuousStates(
                c: fmi2Component,
                x: *const fmi2Real,
                nx: usize,
            ) -> fmi2Status {
                // SAFETY: the master's FMI 2.0 contract is forwarded unchanged.
                unsafe { abi::set_continuous_states::<$model>(API, c, "fmi2SetContinuousStates", x, nx) }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi2GetDerivatives(
                c: fmi2Component,
                dx: *mut fmi2Real,
                nx: usize,
            ) -> fmi2Status {
                // SAFETY: the master's FMI 2.0 contract is forwarded unchanged.
                unsafe {
                    abi::get_state_vector::<$model>(API, c, "fmi2GetDerivatives", abi::StateVector::Derivatives, dx, nx)
                }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi2GetEventIndicators(
                c: fmi2Component,
                z: *mut fmi2Real,
                ni: usize,
            ) -> fmi2Status {
                // SAFETY: the master's FMI 2.0 contract is forwarded unchanged.
                unsafe { abi::get_event_indicators::<$model>(API, c, "fmi2GetEventIndicators", z, ni) }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi2GetContinuousStates(
                c: fmi2Component,
                x: *mut fmi2Real,
                nx: usize,
            ) -> fmi2Status {
                // SAFETY: the master's FMI 2.0 contract is forwarded unchanged.
                unsafe {
                    abi::get_state_vector::<$model>(API, c, "fmi2GetContinuousStates", abi::StateVector::States, x, nx)
                }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi2GetNominalsOfContinuousStates(
                c: fmi2Component,
                x: *mut fmi2Real,
                nx: usize,
            ) -> fmi2Status {
                // SAFETY: the master's FMI 2.0 contract is forwarded unchanged.
                unsafe {
                    abi::get_state_vector::<$model>(
                        API,
                        c,
                        "fmi2GetNominalsOfContinuousStates",
                        abi::StateVector::Nominals,
                        x,
                        nx,
                    )
                }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi2DoStep(
                c: fmi2Component,
                current: fmi2Real,
                h: fmi2Real,
                no_set_prior: fmi2Boolean,
            ) -> fmi2Status {
                // SAFETY: the master's FMI 2.0 contract is forwarded unchanged.
                unsafe { fmi2::do_step::<$model>(c, current, h, no_set_prior) }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi2CancelStep(c: fmi2Component) -> fmi2Status {
                // SAFETY: the master's FMI 2.0 contract is forwarded unchanged.
                unsafe { fmi2::cancel_step::<$model>(c) }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi2GetStatus(
                c: fmi2Component,
                kind: fmi2StatusKind,
                value: *mut fmi2Status,
            ) -> fmi2Status {
                // SAFETY: the master's FMI 2.0 contract is forwarded unchanged.
                unsafe { fmi2::get_status::<$model>(c, kind, value) }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi2GetRealStatus(
                c: fmi2Component,
                kind: fmi2StatusKind,
                value: *mut fmi2Real,
            ) -> fmi2Status {
                // SAFETY: the master's FMI 2.0 contract is forwarded unchanged.
                unsafe { fmi2::get_real_status::<$model>(c, kind, value) }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi2GetIntegerStatus(
                c: fmi2Component,
                kind: fmi2StatusKind,
                value: *mut fmi2Integer,
            ) -> fmi2Status {
                // SAFETY: the master's FMI 2.0 contract is forwarded unchanged.
                unsafe { fmi2::get_integer_status::<$model>(c, kind, value) }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi2GetBooleanStatus(
                c: fmi2Component,
                kind: fmi2StatusKind,
                value: *mut fmi2Boolean,
            ) -> fmi2Status {
                // SAFETY: the master's FMI 2.0 contract is forwarded unchanged.
                unsafe { fmi2::get_boolean_status::<$model>(c, kind, value) }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi2GetStringStatus(
                c: fmi2Component,
                kind: fmi2StatusKind,
                value: *mut fmi2String,
            ) -> fmi2Status {
                // SAFETY: the master's FMI 2.0 contract is forwarded unchanged.
                unsafe { fmi2::get_string_status::<$model>(c, kind, value) }
            }

            /// Compile-time proof that every exported function has the exact type of the
            /// FMI 2.0 header's typedef (fmi-sys generates those from the headers). The
            /// crate using this macro needs fmi-sys as a dev-dependency.
            #[cfg(test)]
            mod header_signatures {
                use ::fmi_sys::fmi2 as h;
                const _: h::fmi2GetTypesPlatformTYPE = Some(super::fmi2GetTypesPlatform);
                const _: h::fmi2GetVersionTYPE = Some(super::fmi2GetVersion);
                const _: h::fmi2SetDebugLoggingTYPE = Some(super::fmi2SetDebugLogging);
                const _: h::fmi2FreeInstanceTYPE = Some(super::fmi2FreeInstance);
                const _: h::fmi2SetupExperimentTYPE = Some(super::fmi2SetupExperiment);
                const _: h::fmi2EnterInitializationModeTYPE = Some(super::fmi2EnterInitializationMode);
                const _: h::fmi2ExitInitializationModeTYPE = Some(super::fmi2ExitInitializationMode);
                const _: h::fmi2TerminateTYPE = Some(super::fmi2Terminate);
                const _: h::fmi2ResetTYPE = Some(super::fmi2Reset);
                const _: h::fmi2GetRealTYPE = Some(super::fmi2GetReal);
                const _: h::fmi2GetIntegerTYPE = Some(super::fmi2GetInteger);
                const _: h::fmi2GetBooleanTYPE = Some(super::fmi2GetBoolean);
                const _: h::fmi2GetStringTYPE = Some(super::fmi2GetString);
                const _: h::fmi2SetRealTYPE = Some(super::fmi2SetReal);
                const _: h::fmi2SetIntegerTYPE = Some(super::fmi2SetInteger);
                const _: h::fmi2SetBooleanTYPE = Some(super::fmi2SetBoolean);
                const _: h::fmi2SetStringTYPE = Some(super::fmi2SetString);
                const _: h::fmi2GetFMUstateTYPE = Some(super::fmi2GetFMUstate);
                const _: h::fmi2SetFMUstateTYPE = Some(super::fmi2SetFMUstate);
                const _: h::fmi2FreeFMUstateTYPE = Some(super::fmi2FreeFMUstate);
                const _: h::fmi2SerializedFMUstateSizeTYPE = Some(super::fmi2SerializedFMUstateSize);
                const _: h::fmi2SerializeFMUstateTYPE = Some(super::fmi2SerializeFMUstate);
                const _: h::fmi2DeSerializeFMUstateTYPE = Some(super::fmi2DeSerializeFMUstate);
                const _: h::fmi2GetDirectionalDerivativeTYPE = Some(super::fmi2GetDirectionalDerivative);
                const _: h::fmi2SetRealInputDerivativesTYPE = Some(super::fmi2SetRealInputDerivatives);
                const _: h::fmi2GetRealOutputDerivativesTYPE = Some(super::fmi2GetRealOutputDerivatives);
                const _: h::fmi2EnterEventModeTYPE = Some(super::fmi2EnterEventMode);
                const _: h::fmi2EnterContinuousTimeModeTYPE = Some(super::fmi2EnterContinuousTimeMode);
                const _: h::fmi2CompletedIntegratorStepTYPE = Some(super::fmi2CompletedIntegratorStep);
                const _: h::fmi2SetTimeTYPE = Some(super::fmi2SetTime);
                const _: h::fmi2SetContinuousStatesTYPE = Some(super::fmi2SetContinuousStates);
                const _: h::fmi2GetDerivativesTYPE = Some(super::fmi2GetDerivatives);
                const _: h::fmi2GetEventIndicatorsTYPE = Some(super::fmi2GetEventIndicators);
                const _: h::fmi2GetContinuousStatesTYPE = Some(super::fmi2GetContinuousStates);
                const _: h::fmi2GetNominalsOfContinuousStatesTYPE = Some(super::fmi2GetNominalsOfContinuousStates);
                const _: h::fmi2DoStepTYPE = Some(super::fmi2DoStep);
                const _: h::fmi2CancelStepTYPE = Some(super::fmi2CancelStep);
                const _: h::fmi2GetStatusTYPE = Some(super::fmi2GetStatus);
                const _: h::fmi2GetRealStatusTYPE = Some(super::fmi2GetRealStatus);
                const _: h::fmi2GetIntegerStatusTYPE = Some(super::fmi2GetIntegerStatus);
                const _: h::fmi2GetBooleanStatusTYPE = Some(super::fmi2GetBooleanStatus);
                const _: h::fmi2GetStringStatusTYPE = Some(super::fmi2GetStringStatus);

                /// fmi2NewDiscreteStates takes the runtime's own fmi2EventInfo: its layout
                /// against the header's.
                #[test]
                fn new_discrete_states_matches_the_header() {
                    use ::std::mem::{align_of, offset_of, size_of};
                    use $crate::types::fmi2EventInfo as Ours;
                    assert_eq!(size_of::<Ours>(), size_of::<h::fmi2EventInfo>());
                    assert_eq!(align_of::<Ours>(), align_of::<h::fmi2EventInfo>());
                    assert_eq!(offset_of!(Ours, newDiscreteStatesNeeded), offset_of!(h::fmi2EventInfo, newDiscreteStatesNeeded));
                    assert_eq!(offset_of!(Ours, terminateSimulation), offset_of!(h::fmi2EventInfo, terminateSimulation));
                    assert_eq!(
                        offset_of!(Ours, nominalsOfContinuousStatesChanged),
                        offset_of!(h::fmi2EventInfo, nominalsOfContinuousStatesChanged)
                    );
                    assert_eq!(
                        offset_of!(Ours, valuesOfContinuousStatesChanged),
                        offset_of!(h::fmi2EventInfo, valuesOfContinuousStatesChanged)
                    );
                    assert_eq!(offset_of!(Ours, nextEventTimeDefined), offset_of!(h::fmi2EventInfo, nextEventTimeDefined));
                    assert_eq!(offset_of!(Ours, nextEventTime), offset_of!(h::fmi2EventInfo, nextEventTime));
                    let _: unsafe extern "C" fn(h::fmi2Component, *mut Ours) -> h::fmi2Status = super::fmi2NewDiscreteStates;
                }

                /// fmi2Instantiate takes the runtime's own fmi2CallbackFunctions, so its
                /// check is on that struct's layout against the header's.
                #[test]
                fn instantiate_matches_the_header() {
                    use ::std::mem::{align_of, offset_of, size_of};
                    use $crate::types::fmi2CallbackFunctions as Ours;
                    assert_eq!(size_of::<Ours>(), size_of::<h::fmi2CallbackFunctions>());
                    assert_eq!(align_of::<Ours>(), align_of::<h::fmi2CallbackFunctions>());
                    assert_eq!(
                        offset_of!(Ours, logger),
                        offset_of!(h::fmi2CallbackFunctions, logger)
                    );
                    assert_eq!(
                        offset_of!(Ours, allocateMemory),
                        offset_of!(h::fmi2CallbackFunctions, allocateMemory)
                    );
                    assert_eq!(
                        offset_of!(Ours, freeMemory),
                        offset_of!(h::fmi2CallbackFunctions, freeMemory)
                    );
                    assert_eq!(
                        offset_of!(Ours, stepFinished),
                        offset_of!(h::fmi2CallbackFunctions, stepFinished)
                    );
                    assert_eq!(
                        offset_of!(Ours, componentEnvironment),
                        offset_of!(h::fmi2CallbackFunctions, componentEnvironment)
                    );
                    let _: unsafe extern "C" fn(
                        h::fmi2String,
                        h::fmi2Type,
                        h::fmi2String,
                        h::fmi2String,
                        *const Ours,
                        h::fmi2Boolean,
                        h::fmi2Boolean,
                    ) -> h::fmi2Component = super::fmi2Instantiate;
                }
            }
        }
    };
}
