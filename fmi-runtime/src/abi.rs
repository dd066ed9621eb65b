//! The C ABI layer: the only `unsafe` code of the runtime. Each function checks its
//! pointers, converts C arguments, catches panics and hands over to [`Instance`].
//! [`export_fmi2!`](crate::export_fmi2) generates the 34 exported symbols that call these.

use crate::logging::Logger;
use crate::types::*;
use crate::{FmiError, FmuModel, Instance, ValueType};
use std::ffi::{c_char, CStr};
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::ptr;

/// Marks a live instance of model `M`, so that a stale handle, or one of another FMU built
/// on this runtime, is refused instead of used; cleared when the instance is freed. An
/// FNV-1a hash of the model identifier, so each FMU has its own.
fn handle_magic<M: FmuModel>() -> u64 {
    M::MODEL_IDENTIFIER.bytes().fold(0xcbf2_9ce4_8422_2325_u64, |h, b| {
        (h ^ u64::from(b)).wrapping_mul(0x0100_0000_01b3)
    }) | 1
}

#[repr(C)]
struct Handle<M: FmuModel> {
    magic: u64,
    instance: Instance<M>,
}

fn panic_message(payload: &(dyn std::any::Any + Send)) -> String {
    if let Some(s) = payload.downcast_ref::<&str>() {
        s.to_string()
    } else if let Some(s) = payload.downcast_ref::<String>() {
        s.clone()
    } else {
        "unknown panic payload".to_string()
    }
}

/// Calls the master's logger with the format "%s" and the message as its only argument.
pub(crate) fn invoke_logger(
    callback: unsafe extern "C" fn(fmi2ComponentEnvironment, fmi2String, fmi2Status, fmi2String, fmi2String, ...),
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

/// # Safety
/// `c` is NULL or a pointer returned by [`instantiate`] for the same `M`.
unsafe fn handle<'a, M: FmuModel>(c: fmi2Component) -> Option<&'a mut Instance<M>> {
    if c.is_null() {
        return None;
    }
    // SAFETY: per this function's contract `c` came from Box::into_raw in `instantiate`; the
    // magic check catches a freed or foreign handle in the common cases.
    let handle = unsafe { &mut *(c as *mut Handle<M>) };
    if handle.magic != handle_magic::<M>() {
        return None;
    }
    Some(&mut handle.instance)
}

/// Runs `body` on the instance behind `c` with panics caught and errors logged.
///
/// # Safety
/// As [`handle`].
unsafe fn guarded<M: FmuModel>(
    c: fmi2Component,
    function: &'static str,
    body: impl FnOnce(&mut Instance<M>) -> Result<Status, FmiError>,
) -> fmi2Status {
    // SAFETY: forwarded contract.
    let Some(instance) = (unsafe { handle::<M>(c) }) else {
        // No instance means no logger to tell; the status is all the master gets.
        return Status::Error.to_c();
    };
    let outcome = catch_unwind(AssertUnwindSafe(|| {
        let result = body(instance);
        instance.report(result)
    }));
    match outcome {
        Ok(status) => status.to_c(),
        Err(payload) => {
            // SAFETY: same handle as above; the closure that borrowed it has ended.
            if let Some(instance) = unsafe { handle::<M>(c) } {
                instance.on_panic(function, &panic_message(&*payload));
            }
            Status::Error.to_c()
        }
    }
}

/// A C array of `n` elements as a slice; NULL is only accepted for `n == 0`.
///
/// # Safety
/// A non-NULL `p` points to `n` initialized elements valid for the call.
unsafe fn input_slice<'a, T>(
    p: *const T,
    n: usize,
    function: &'static str,
    argument: &'static str,
) -> Result<&'a [T], FmiError> {
    if n == 0 {
        return Ok(&[]);
    }
    if p.is_null() {
        return Err(FmiError::NullArgument { function, argument });
    }
    if n > isize::MAX as usize / std::mem::size_of::<T>().max(1) {
        return Err(FmiError::InvalidArgument {
            function,
            message: format!("array length {n} is impossible"),
        });
    }
    // SAFETY: the master passes arrays of n elements valid for the duration of the call
    // (FMI 2.0 section 2.1.6); NULL and impossible lengths are refused above.
    Ok(unsafe { std::slice::from_raw_parts(p, n) })
}

/// # Safety
/// A non-NULL `p` points to `n` writable elements valid for the call.
unsafe fn output_slice<'a, T>(
    p: *mut T,
    n: usize,
    function: &'static str,
    argument: &'static str,
) -> Result<&'a mut [T], FmiError> {
    if n == 0 {
        return Ok(&mut []);
    }
    if p.is_null() {
        return Err(FmiError::NullArgument { function, argument });
    }
    if n > isize::MAX as usize / std::mem::size_of::<T>().max(1) {
        return Err(FmiError::InvalidArgument {
            function,
            message: format!("array length {n} is impossible"),
        });
    }
    // SAFETY: as `input_slice`, for an array the FMU writes.
    Ok(unsafe { std::slice::from_raw_parts_mut(p, n) })
}

/// # Safety
/// A non-NULL `p` is a NUL-terminated string valid for the call.
unsafe fn text(p: fmi2String) -> Option<String> {
    if p.is_null() {
        return None;
    }
    // SAFETY: FMI strings are NUL-terminated and valid during the call; copied at once.
    Some(unsafe { CStr::from_ptr(p) }.to_string_lossy().into_owned())
}

pub fn get_types_platform() -> *const c_char {
    c"default".as_ptr()
}

pub fn get_version() -> *const c_char {
    c"2.0".as_ptr()
}

/// # Safety
/// Arguments as in `fmi2Instantiate` of the FMI 2.0 standard; pointers may be NULL.
pub unsafe fn instantiate<M: FmuModel>(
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
            name.as_deref().unwrap_or("(NULL)"),
            logging_on != 0,
        );
        let Some(name) = name else {
            logger.status(Status::Error, "fmi2Instantiate: instanceName is NULL");
            return ptr::null_mut();
        };
        if fmu_type != fmi2CoSimulation {
            logger.status(
                Status::Error,
                &format!(
                    "fmi2Instantiate: fmuType {fmu_type} requested; {} supports Co-Simulation (1) only",
                    M::MODEL_IDENTIFIER
                ),
            );
            return ptr::null_mut();
        }
        // SAFETY: FMI strings, NULL handled.
        let Some(guid) = (unsafe { text(guid) }) else {
            logger.status(Status::Error, "fmi2Instantiate: fmuGUID is NULL");
            return ptr::null_mut();
        };
        // SAFETY: FMI string, NULL handled.
        let resources = unsafe { text(resource_location) };
        match Instance::<M>::new(&name, &guid, resources.as_deref(), logger) {
            Ok(instance) => Box::into_raw(Box::new(Handle {
                magic: handle_magic::<M>(),
                instance,
            })) as fmi2Component,
            Err(_) => ptr::null_mut(),
        }
    }));
    outcome.unwrap_or_else(|payload| {
        Logger::new(callback, environment, M::MODEL_IDENTIFIER, true).status(
            Status::Error,
            &format!("fmi2Instantiate: internal error (panic: {})", panic_message(&*payload)),
        );
        ptr::null_mut()
    })
}

/// # Safety
/// `c` is NULL or a live instance of `M`.
pub unsafe fn free_instance<M: FmuModel>(c: fmi2Component) {
    // SAFETY: forwarded contract.
    if unsafe { handle::<M>(c) }.is_none() {
        return;
    }
    let _ = catch_unwind(AssertUnwindSafe(|| {
        // SAFETY: `c` is a live handle (checked above) created by Box::into_raw; clearing the
        // magic first makes a second free of the same pointer a refused no-op in most cases.
        let mut boxed = unsafe { Box::from_raw(c as *mut Handle<M>) };
        boxed.magic = 0;
        drop(boxed);
    }));
}

/// # Safety
/// FMI 2.0 contract for `fmi2SetDebugLogging`.
pub unsafe fn set_debug_logging<M: FmuModel>(
    c: fmi2Component,
    logging_on: fmi2Boolean,
    n: usize,
    categories: *const fmi2String,
) -> fmi2Status {
    const F: &str = "fmi2SetDebugLogging";
    // SAFETY: forwarded contract.
    unsafe {
        guarded::<M>(c, F, |i| {
            let pointers = input_slice(categories, n, F, "categories")?;
            let mut names = Vec::with_capacity(n);
            for &p in pointers {
                names.push(text(p).ok_or(FmiError::NullArgument {
                    function: F,
                    argument: "categories[i]",
                })?);
            }
            i.set_debug_logging(logging_on != 0, &names)
        })
    }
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
pub unsafe fn exit_initialization_mode<M: FmuModel>(c: fmi2Component) -> fmi2Status {
    // SAFETY: forwarded contract.
    unsafe { guarded::<M>(c, "fmi2ExitInitializationMode", |i| i.exit_initialization_mode()) }
}

/// # Safety
/// `c` is NULL or a live instance of `M`.
pub unsafe fn terminate<M: FmuModel>(c: fmi2Component) -> fmi2Status {
    // SAFETY: forwarded contract.
    unsafe { guarded::<M>(c, "fmi2Terminate", |i| i.terminate()) }
}

/// # Safety
/// `c` is NULL or a live instance of `M`.
pub unsafe fn reset<M: FmuModel>(c: fmi2Component) -> fmi2Status {
    // SAFETY: forwarded contract.
    unsafe { guarded::<M>(c, "fmi2Reset", |i| i.reset()) }
}

/// `fmi2GetReal` and `fmi2GetInteger`, whose C element types are the Rust value types.
///
/// # Safety
/// FMI 2.0 contract for `fmi2GetReal` / `fmi2GetInteger`.
pub unsafe fn get_values<M: FmuModel, T: ValueType>(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    n: usize,
    value: *mut T,
) -> fmi2Status {
    let f = T::GET_FUNCTION;
    // SAFETY: forwarded contract.
    unsafe {
        guarded::<M>(c, f, |i| {
            i.get(input_slice(vr, n, f, "vr")?, output_slice(value, n, f, "value")?)
        })
    }
}

/// # Safety
/// FMI 2.0 contract for `fmi2GetBoolean`.
pub unsafe fn get_boolean<M: FmuModel>(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    n: usize,
    value: *mut fmi2Boolean,
) -> fmi2Status {
    const F: &str = "fmi2GetBoolean";
    // SAFETY: forwarded contract.
    unsafe {
        guarded::<M>(c, F, |i| {
            let refs = input_slice(vr, n, F, "vr")?;
            let out = output_slice(value, n, F, "value")?;
            let mut values = vec![false; n];
            let status = i.get(refs, &mut values)?;
            for (o, v) in out.iter_mut().zip(values) {
                *o = if v { fmi2True } else { fmi2False };
            }
            Ok(status)
        })
    }
}

/// # Safety
/// FMI 2.0 contract for `fmi2GetString`.
pub unsafe fn get_string<M: FmuModel>(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    n: usize,
    value: *mut fmi2String,
) -> fmi2Status {
    const F: &str = "fmi2GetString";
    // SAFETY: forwarded contract.
    unsafe {
        guarded::<M>(c, F, |i| {
            output_slice(value, n, F, "value")?;
            i.get_string(input_slice(vr, n, F, "vr")?)
        })
    }
}

/// `fmi2SetReal` and `fmi2SetInteger`, whose C element types are the Rust value types.
///
/// # Safety
/// FMI 2.0 contract for `fmi2SetReal` / `fmi2SetInteger`.
pub unsafe fn set_values<M: FmuModel, T: ValueType>(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    n: usize,
    value: *const T,
) -> fmi2Status {
    let f = T::SET_FUNCTION;
    // SAFETY: forwarded contract.
    unsafe {
        guarded::<M>(c, f, |i| {
            i.set(input_slice(vr, n, f, "vr")?, input_slice(value, n, f, "value")?)
        })
    }
}

/// # Safety
/// FMI 2.0 contract for `fmi2SetBoolean`.
pub unsafe fn set_boolean<M: FmuModel>(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    n: usize,
    value: *const fmi2Boolean,
) -> fmi2Status {
    const F: &str = "fmi2SetBoolean";
    // SAFETY: forwarded contract.
    unsafe {
        guarded::<M>(c, F, |i| {
            let refs = input_slice(vr, n, F, "vr")?;
            let values: Vec<bool> = input_slice(value, n, F, "value")?.iter().map(|&b| b != 0).collect();
            i.set(refs, &values)
        })
    }
}

/// # Safety
/// FMI 2.0 contract for `fmi2SetString`.
pub unsafe fn set_string<M: FmuModel>(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    n: usize,
    value: *const fmi2String,
) -> fmi2Status {
    const F: &str = "fmi2SetString";
    // SAFETY: forwarded contract.
    unsafe {
        guarded::<M>(c, F, |i| {
            input_slice(value, n, F, "value")?;
            i.set_string(input_slice(vr, n, F, "vr")?)
        })
    }
}

/// # Safety
/// FMI 2.0 contract for `fmi2GetFMUstate`.
pub unsafe fn get_fmu_state<M: FmuModel>(c: fmi2Component, state: *mut fmi2FMUstate) -> fmi2Status {
    const F: &str = "fmi2GetFMUstate";
    // SAFETY: forwarded contract.
    unsafe {
        guarded::<M>(c, F, |i| {
            let slot = output_slice(state, 1, F, "FMUstate")?;
            let address = i.get_fmu_state(slot[0] as usize)?;
            slot[0] = address as fmi2FMUstate;
            Ok(Status::Ok)
        })
    }
}

/// # Safety
/// `c` is NULL or a live instance of `M`; `state` is only compared, never dereferenced.
pub unsafe fn set_fmu_state<M: FmuModel>(c: fmi2Component, state: fmi2FMUstate) -> fmi2Status {
    // SAFETY: forwarded contract.
    unsafe { guarded::<M>(c, "fmi2SetFMUstate", |i| i.set_fmu_state(state as usize)) }
}

/// # Safety
/// FMI 2.0 contract for `fmi2FreeFMUstate`.
pub unsafe fn free_fmu_state<M: FmuModel>(c: fmi2Component, state: *mut fmi2FMUstate) -> fmi2Status {
    const F: &str = "fmi2FreeFMUstate";
    // SAFETY: forwarded contract.
    unsafe {
        guarded::<M>(c, F, |i| {
            let slot = output_slice(state, 1, F, "FMUstate")?;
            let status = i.free_fmu_state(slot[0] as usize)?;
            slot[0] = ptr::null_mut();
            Ok(status)
        })
    }
}

/// # Safety
/// FMI 2.0 contract for `fmi2SerializedFMUstateSize`.
pub unsafe fn serialized_fmu_state_size<M: FmuModel>(
    c: fmi2Component,
    state: fmi2FMUstate,
    size: *mut usize,
) -> fmi2Status {
    const F: &str = "fmi2SerializedFMUstateSize";
    // SAFETY: forwarded contract.
    unsafe {
        guarded::<M>(c, F, |i| {
            let out = output_slice(size, 1, F, "size")?;
            out[0] = i.serialize_fmu_state(F, state as usize)?.len();
            Ok(Status::Ok)
        })
    }
}

/// # Safety
/// FMI 2.0 contract for `fmi2SerializeFMUstate`.
pub unsafe fn serialize_fmu_state<M: FmuModel>(
    c: fmi2Component,
    state: fmi2FMUstate,
    buffer: *mut fmi2Byte,
    size: usize,
) -> fmi2Status {
    const F: &str = "fmi2SerializeFMUstate";
    // SAFETY: forwarded contract.
    unsafe {
        guarded::<M>(c, F, |i| {
            let bytes = i.serialize_fmu_state(F, state as usize)?;
            if bytes.len() > size {
                return Err(FmiError::InvalidArgument {
                    function: F,
                    message: format!(
                        "buffer of {size} bytes, the state needs {} (see fmi2SerializedFMUstateSize)",
                        bytes.len()
                    ),
                });
            }
            let out = output_slice(buffer as *mut u8, bytes.len(), F, "serializedState")?;
            out.copy_from_slice(&bytes);
            Ok(Status::Ok)
        })
    }
}

/// # Safety
/// FMI 2.0 contract for `fmi2DeSerializeFMUstate`.
pub unsafe fn deserialize_fmu_state<M: FmuModel>(
    c: fmi2Component,
    buffer: *const fmi2Byte,
    size: usize,
    state: *mut fmi2FMUstate,
) -> fmi2Status {
    const F: &str = "fmi2DeSerializeFMUstate";
    // SAFETY: forwarded contract.
    unsafe {
        guarded::<M>(c, F, |i| {
            let bytes = input_slice(buffer as *const u8, size, F, "serializedState")?;
            let slot = output_slice(state, 1, F, "FMUstate")?;
            slot[0] = i.deserialize_fmu_state(bytes, slot[0] as usize)? as fmi2FMUstate;
            Ok(Status::Ok)
        })
    }
}

/// # Safety
/// `c` is NULL or a live instance of `M`; the arrays are never read.
pub unsafe fn unsupported<M: FmuModel>(c: fmi2Component, function: &'static str, why: &'static str) -> fmi2Status {
    // SAFETY: forwarded contract.
    unsafe { guarded::<M>(c, function, |i| i.unsupported(function, why)) }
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

/// Exports the 34 functions of FMI 2.0 Co-Simulation for the model type given, each a
/// thin call into [`crate::abi`]. Use once per cdylib.
#[macro_export]
macro_rules! export_fmi2 {
    ($model:ty) => {
        pub mod fmi2_exports {
            #![allow(non_snake_case, clippy::missing_safety_doc)]
            use super::*;
            use $crate::abi;
            use $crate::types::*;

            #[no_mangle]
            pub extern "C" fn fmi2GetTypesPlatform() -> fmi2String {
                abi::get_types_platform()
            }
            #[no_mangle]
            pub extern "C" fn fmi2GetVersion() -> fmi2String {
                abi::get_version()
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi2SetDebugLogging(
                c: fmi2Component,
                logging_on: fmi2Boolean,
                n: usize,
                categories: *const fmi2String,
            ) -> fmi2Status {
                // SAFETY: the master's FMI 2.0 contract is forwarded unchanged.
                unsafe { abi::set_debug_logging::<$model>(c, logging_on, n, categories) }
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
                unsafe { abi::instantiate::<$model>(name, fmu_type, guid, resources, functions, visible, logging_on) }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi2FreeInstance(c: fmi2Component) {
                // SAFETY: the master's FMI 2.0 contract is forwarded unchanged.
                unsafe { abi::free_instance::<$model>(c) }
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
                unsafe { abi::setup_experiment::<$model>(c, tol_defined, tol, start, stop_defined, stop) }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi2EnterInitializationMode(c: fmi2Component) -> fmi2Status {
                // SAFETY: the master's FMI 2.0 contract is forwarded unchanged.
                unsafe { abi::enter_initialization_mode::<$model>(c) }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi2ExitInitializationMode(c: fmi2Component) -> fmi2Status {
                // SAFETY: the master's FMI 2.0 contract is forwarded unchanged.
                unsafe { abi::exit_initialization_mode::<$model>(c) }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi2Terminate(c: fmi2Component) -> fmi2Status {
                // SAFETY: the master's FMI 2.0 contract is forwarded unchanged.
                unsafe { abi::terminate::<$model>(c) }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi2Reset(c: fmi2Component) -> fmi2Status {
                // SAFETY: the master's FMI 2.0 contract is forwarded unchanged.
                unsafe { abi::reset::<$model>(c) }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi2GetReal(
                c: fmi2Component,
                vr: *const fmi2ValueReference,
                n: usize,
                value: *mut fmi2Real,
            ) -> fmi2Status {
                // SAFETY: the master's FMI 2.0 contract is forwarded unchanged.
                unsafe { abi::get_values::<$model, fmi2Real>(c, vr, n, value) }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi2GetInteger(
                c: fmi2Component,
                vr: *const fmi2ValueReference,
                n: usize,
                value: *mut fmi2Integer,
            ) -> fmi2Status {
                // SAFETY: the master's FMI 2.0 contract is forwarded unchanged.
                unsafe { abi::get_values::<$model, fmi2Integer>(c, vr, n, value) }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi2GetBoolean(
                c: fmi2Component,
                vr: *const fmi2ValueReference,
                n: usize,
                value: *mut fmi2Boolean,
            ) -> fmi2Status {
                // SAFETY: the master's FMI 2.0 contract is forwarded unchanged.
                unsafe { abi::get_boolean::<$model>(c, vr, n, value) }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi2GetString(
                c: fmi2Component,
                vr: *const fmi2ValueReference,
                n: usize,
                value: *mut fmi2String,
            ) -> fmi2Status {
                // SAFETY: the master's FMI 2.0 contract is forwarded unchanged.
                unsafe { abi::get_string::<$model>(c, vr, n, value) }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi2SetReal(
                c: fmi2Component,
                vr: *const fmi2ValueReference,
                n: usize,
                value: *const fmi2Real,
            ) -> fmi2Status {
                // SAFETY: the master's FMI 2.0 contract is forwarded unchanged.
                unsafe { abi::set_values::<$model, fmi2Real>(c, vr, n, value) }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi2SetInteger(
                c: fmi2Component,
                vr: *const fmi2ValueReference,
                n: usize,
                value: *const fmi2Integer,
            ) -> fmi2Status {
                // SAFETY: the master's FMI 2.0 contract is forwarded unchanged.
                unsafe { abi::set_values::<$model, fmi2Integer>(c, vr, n, value) }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi2SetBoolean(
                c: fmi2Component,
                vr: *const fmi2ValueReference,
                n: usize,
                value: *const fmi2Boolean,
            ) -> fmi2Status {
                // SAFETY: the master's FMI 2.0 contract is forwarded unchanged.
                unsafe { abi::set_boolean::<$model>(c, vr, n, value) }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi2SetString(
                c: fmi2Component,
                vr: *const fmi2ValueReference,
                n: usize,
                value: *const fmi2String,
            ) -> fmi2Status {
                // SAFETY: the master's FMI 2.0 contract is forwarded unchanged.
                unsafe { abi::set_string::<$model>(c, vr, n, value) }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi2GetFMUstate(c: fmi2Component, state: *mut fmi2FMUstate) -> fmi2Status {
                // SAFETY: the master's FMI 2.0 contract is forwarded unchanged.
                unsafe { abi::get_fmu_state::<$model>(c, state) }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi2SetFMUstate(c: fmi2Component, state: fmi2FMUstate) -> fmi2Status {
                // SAFETY: the master's FMI 2.0 contract is forwarded unchanged.
                unsafe { abi::set_fmu_state::<$model>(c, state) }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi2FreeFMUstate(c: fmi2Component, state: *mut fmi2FMUstate) -> fmi2Status {
                // SAFETY: the master's FMI 2.0 contract is forwarded unchanged.
                unsafe { abi::free_fmu_state::<$model>(c, state) }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi2SerializedFMUstateSize(
                c: fmi2Component,
                state: fmi2FMUstate,
                size: *mut usize,
            ) -> fmi2Status {
                // SAFETY: the master's FMI 2.0 contract is forwarded unchanged.
                unsafe { abi::serialized_fmu_state_size::<$model>(c, state, size) }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi2SerializeFMUstate(
                c: fmi2Component,
                state: fmi2FMUstate,
                buffer: *mut fmi2Byte,
                size: usize,
            ) -> fmi2Status {
                // SAFETY: the master's FMI 2.0 contract is forwarded unchanged.
                unsafe { abi::serialize_fmu_state::<$model>(c, state, buffer, size) }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi2DeSerializeFMUstate(
                c: fmi2Component,
                buffer: *const fmi2Byte,
                size: usize,
                state: *mut fmi2FMUstate,
            ) -> fmi2Status {
                // SAFETY: the master's FMI 2.0 contract is forwarded unchanged.
                unsafe { abi::deserialize_fmu_state::<$model>(c, buffer, size, state) }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi2GetDirectionalDerivative(
                c: fmi2Component,
                _unknown: *const fmi2ValueReference,
                _n_unknown: usize,
                _known: *const fmi2ValueReference,
                _n_known: usize,
                _dv_known: *const fmi2Real,
                _dv_unknown: *mut fmi2Real,
            ) -> fmi2Status {
                // SAFETY: the master's FMI 2.0 contract is forwarded unchanged; the arrays are not read.
                unsafe {
                    abi::unsupported::<$model>(
                        c,
                        "fmi2GetDirectionalDerivative",
                        "providesDirectionalDerivative is false",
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
                unsafe { abi::unsupported::<$model>(c, "fmi2SetRealInputDerivatives", "canInterpolateInputs is false") }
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
                    abi::unsupported::<$model>(c, "fmi2GetRealOutputDerivatives", "maxOutputDerivativeOrder is 0")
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
                unsafe { abi::do_step::<$model>(c, current, h, no_set_prior) }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi2CancelStep(c: fmi2Component) -> fmi2Status {
                // SAFETY: the master's FMI 2.0 contract is forwarded unchanged.
                unsafe { abi::cancel_step::<$model>(c) }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi2GetStatus(
                c: fmi2Component,
                kind: fmi2StatusKind,
                value: *mut fmi2Status,
            ) -> fmi2Status {
                // SAFETY: the master's FMI 2.0 contract is forwarded unchanged.
                unsafe { abi::get_status::<$model>(c, kind, value) }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi2GetRealStatus(
                c: fmi2Component,
                kind: fmi2StatusKind,
                value: *mut fmi2Real,
            ) -> fmi2Status {
                // SAFETY: the master's FMI 2.0 contract is forwarded unchanged.
                unsafe { abi::get_real_status::<$model>(c, kind, value) }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi2GetIntegerStatus(
                c: fmi2Component,
                kind: fmi2StatusKind,
                value: *mut fmi2Integer,
            ) -> fmi2Status {
                // SAFETY: the master's FMI 2.0 contract is forwarded unchanged.
                unsafe { abi::get_integer_status::<$model>(c, kind, value) }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi2GetBooleanStatus(
                c: fmi2Component,
                kind: fmi2StatusKind,
                value: *mut fmi2Boolean,
            ) -> fmi2Status {
                // SAFETY: the master's FMI 2.0 contract is forwarded unchanged.
                unsafe { abi::get_boolean_status::<$model>(c, kind, value) }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi2GetStringStatus(
                c: fmi2Component,
                kind: fmi2StatusKind,
                value: *mut fmi2String,
            ) -> fmi2Status {
                // SAFETY: the master's FMI 2.0 contract is forwarded unchanged.
                unsafe { abi::get_string_status::<$model>(c, kind, value) }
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
                const _: h::fmi2DoStepTYPE = Some(super::fmi2DoStep);
                const _: h::fmi2CancelStepTYPE = Some(super::fmi2CancelStep);
                const _: h::fmi2GetStatusTYPE = Some(super::fmi2GetStatus);
                const _: h::fmi2GetRealStatusTYPE = Some(super::fmi2GetRealStatus);
                const _: h::fmi2GetIntegerStatusTYPE = Some(super::fmi2GetIntegerStatus);
                const _: h::fmi2GetBooleanStatusTYPE = Some(super::fmi2GetBooleanStatus);
                const _: h::fmi2GetStringStatusTYPE = Some(super::fmi2GetStringStatus);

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
