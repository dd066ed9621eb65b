//! A master-side `fmi2CallbackLogger` that records every message of an instance in the
//! [`LogSink`] passed as `componentEnvironment`.
//!
//! Stable Rust cannot define a C-variadic function, so the callback is a plain
//! `extern "C"` function with the five fixed arguments plus one `*const c_char`, cast to
//! the variadic type of the header. That is ABI-correct on x86_64 System V and on
//! AArch64 Linux (AAPCS64): both pass the first variadic integer/pointer argument in the
//! same register as a sixth named one (`r9` and `x5`). It is only read when the
//! format is exactly `"%s"`, which is what our runtime always passes; any other format
//! is recorded verbatim and flagged, never interpreted.

use crate::status::Status;
use fmi_sys::fmi2::{fmi2CallbackFunctions, fmi2CallbackLogger, fmi2ComponentEnvironment, fmi2Status, fmi2String};
use std::ffi::{c_char, c_void, CStr};
use std::sync::{Mutex, MutexGuard, PoisonError};

// Windows x64 passes a variadic argument where it passes a named one too (the sixth
// argument: on the stack after the four register homes), so the cast is ABI-correct there.
#[cfg(not(any(
    all(target_os = "linux", any(target_arch = "x86_64", target_arch = "aarch64")),
    all(windows, target_arch = "x86_64")
)))]
compile_error!(
    "the capturing logger relies on the x86_64 SysV, Windows x64 or AArch64 Linux calling convention for varargs"
);

/// One message the FMU sent to the logger.
#[derive(Debug, Clone, PartialEq)]
pub struct LogRecord {
    /// The `instanceName` argument; FMI 3.0's `logMessage` has none (empty).
    pub instance_name: String,
    pub status: Status,
    pub category: String,
    /// The format string; always `"%s"` from our runtime. FMI 3.0's `logMessage` takes
    /// the finished message and no format (empty).
    pub format: String,
    /// The formatted message: the `%s` argument, or the format itself for any other format.
    pub message: String,
}

/// The declared log categories of both FMUs (modelDescription.xml `LogCategories`).
pub const DECLARED_CATEGORIES: [&str; 6] = [
    "logEvents",
    "logStatusWarning",
    "logStatusDiscard",
    "logStatusError",
    "logStatusFatal",
    "logAll",
];

/// Messages of one instance. Its address is the instance's `componentEnvironment`, so
/// it must outlive the instance.
#[derive(Default)]
pub struct LogSink {
    records: Mutex<Vec<LogRecord>>,
}

/// Messages that arrived with a NULL `componentEnvironment`: the FMU did not pass the
/// master's pointer through. Tests assert this stays empty.
static STRAY: Mutex<Vec<LogRecord>> = Mutex::new(Vec::new());

fn lock<T>(m: &Mutex<T>) -> MutexGuard<'_, T> {
    m.lock().unwrap_or_else(PoisonError::into_inner)
}

pub fn stray_records() -> Vec<LogRecord> {
    lock(&STRAY).clone()
}

impl LogSink {
    pub fn new() -> Box<LogSink> {
        Box::default()
    }

    pub fn environment(&self) -> fmi2ComponentEnvironment {
        self as *const LogSink as *mut c_void
    }

    pub fn records(&self) -> Vec<LogRecord> {
        lock(&self.records).clone()
    }

    pub fn len(&self) -> usize {
        lock(&self.records).len()
    }

    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    pub fn truncate(&self, len: usize) {
        lock(&self.records).truncate(len);
    }

    pub fn clear(&self) {
        lock(&self.records).clear();
    }

    /// Records since index `from`.
    pub fn since(&self, from: usize) -> Vec<LogRecord> {
        lock(&self.records).iter().skip(from).cloned().collect()
    }

    fn push(&self, record: LogRecord) {
        lock(&self.records).push(record);
    }
}

/// Reads a C string the FMU passed; `None` for NULL.
///
/// # Safety
/// A non-NULL `p` is a NUL-terminated string valid for the duration of the callback.
unsafe fn text(p: *const c_char) -> Option<String> {
    if p.is_null() {
        None
    } else {
        // SAFETY: per this function's contract.
        Some(unsafe { CStr::from_ptr(p) }.to_string_lossy().into_owned())
    }
}

/// The callback with the header's five fixed arguments plus the first variadic one.
///
/// # Safety
/// Called by the FMU as an `fmi2CallbackLogger`: the strings are NUL-terminated (or
/// NULL), `environment` is NULL or a live [`LogSink`], and `argument` is only read when
/// `format` is `"%s"`, in which case it is the string argument the format consumes.
unsafe extern "C" fn capture(
    environment: fmi2ComponentEnvironment,
    instance_name: fmi2String,
    status: fmi2Status,
    category: fmi2String,
    format: fmi2String,
    argument: *const c_char,
) {
    let record = std::panic::catch_unwind(|| {
        // SAFETY: the FMU passes NUL-terminated strings valid for this call (FMI 2.0 2.1.5).
        let format = unsafe { text_or(format, "format") };
        let message = if format == "%s" {
            // SAFETY: "%s" means the first variadic argument is a string, which arrives in
            // the register of the sixth argument on the targets this module compiles for.
            unsafe { text_or(argument, "message") }
        } else {
            format.clone()
        };
        LogRecord {
            // SAFETY: as above.
            instance_name: unsafe { text_or(instance_name, "instanceName") },
            status: Status(status),
            // SAFETY: as above.
            category: unsafe { text_or(category, "category") },
            format,
            message,
        }
    });
    let Ok(record) = record else { return };
    // SAFETY: per this function's contract.
    unsafe { deliver(environment, record) }
}

/// Files `record` under the sink whose address is `environment`, or as stray if NULL.
///
/// # Safety
/// `environment` is NULL or the address of a live [`LogSink`]: every componentEnvironment
/// (FMI 2.0) and instanceEnvironment (FMI 3.0) this crate passes is one that outlives
/// its instance, and the FMU passes it through.
pub(crate) unsafe fn deliver(environment: *mut c_void, record: LogRecord) {
    if environment.is_null() {
        lock(&STRAY).push(record);
    } else {
        // SAFETY: per this function's contract.
        unsafe { &*(environment as *const LogSink) }.push(record);
    }
}

/// Reads a C string the FMU passed into a record field; `what` stands in for NULL.
///
/// # Safety
/// As [`text`].
pub(crate) unsafe fn text_or(p: *const c_char, what: &str) -> String {
    // SAFETY: forwarded contract.
    unsafe { text(p) }.unwrap_or_else(|| format!("<NULL {what}>"))
}

type FixedArguments =
    unsafe extern "C" fn(fmi2ComponentEnvironment, fmi2String, fmi2Status, fmi2String, fmi2String, *const c_char);
type Variadic = unsafe extern "C" fn(fmi2ComponentEnvironment, fmi2String, fmi2Status, fmi2String, fmi2String, ...);

/// The capturing logger as the header's `fmi2CallbackLogger`.
pub fn capture_logger() -> fmi2CallbackLogger {
    let fixed: FixedArguments = capture;
    // SAFETY: both are `extern "C"` function pointers of the same size; on the targets
    // this module compiles for (see the module documentation) a call through the variadic
    // type with a "%s" format and one string argument passes exactly the registers the
    // fixed-argument definition reads.
    Some(unsafe { std::mem::transmute::<FixedArguments, Variadic>(fixed) })
}

extern "C" {
    fn calloc(count: usize, size: usize) -> *mut c_void;
    fn free(pointer: *mut c_void);
}

unsafe extern "C" fn allocate_memory(count: usize, size: usize) -> *mut c_void {
    // SAFETY: libc calloc accepts any sizes and returns NULL on failure.
    unsafe { calloc(count, size) }
}

unsafe extern "C" fn free_memory(pointer: *mut c_void) {
    // SAFETY: the FMU only frees what allocate_memory returned (or NULL).
    unsafe { free(pointer) }
}

/// Which callbacks an instantiation passes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Callbacks {
    /// The capturing logger and calloc/free, `componentEnvironment` = the sink.
    Capture,
    /// Like `Capture` but with `logger = NULL`.
    NullLogger,
    /// `functions = NULL`.
    NullFunctions,
}

/// The `fmi2CallbackFunctions` of a master that logs into `sink`.
pub fn callback_functions(sink: &LogSink, logger: bool) -> fmi2CallbackFunctions {
    fmi2CallbackFunctions {
        logger: if logger { capture_logger() } else { None },
        allocateMemory: Some(allocate_memory),
        freeMemory: Some(free_memory),
        stepFinished: None,
        componentEnvironment: sink.environment(),
    }
}
