//! The FMI 3.0 `logMessage` callback: unlike FMI 2.0's logger it is not variadic (the FMU
//! formats the message itself) and names no instance, so it is an ordinary `extern "C"`
//! function of the header's type. It files each message under the [`LogSink`] whose
//! address is the `instanceEnvironment`, like the FMI 2.0 logger.

use crate::logger::{deliver, text_or, LogRecord, LogSink};
use crate::status::Status;
use fmi_sys::fmi3::{fmi3InstanceEnvironment, fmi3LogMessageCallback, fmi3Status, fmi3String};

/// # Safety
/// Called by the FMU as an `fmi3LogMessageCallback`: the strings are NUL-terminated (or
/// NULL) and `environment` is NULL or a live [`LogSink`].
unsafe extern "C" fn capture(
    environment: fmi3InstanceEnvironment,
    status: fmi3Status,
    category: fmi3String,
    message: fmi3String,
) {
    let record = std::panic::catch_unwind(|| LogRecord {
        instance_name: String::new(),
        status: Status(status),
        // SAFETY: the FMU passes NUL-terminated strings valid for this call (FMI 3.0 2.3.1).
        category: unsafe { text_or(category, "category") },
        format: String::new(),
        // SAFETY: as above.
        message: unsafe { text_or(message, "message") },
    });
    let Ok(record) = record else { return };
    // SAFETY: per this function's contract.
    unsafe { deliver(environment, record) }
}

/// The capturing `logMessage` callback; the instance environment must be a [`LogSink`]
/// ([`LogSink::environment`]).
pub fn capture_log_message() -> fmi3LogMessageCallback {
    Some(capture)
}

/// The `instanceEnvironment` under which [`capture_log_message`] files messages in `sink`.
pub fn instance_environment(sink: &LogSink) -> fmi3InstanceEnvironment {
    sink.environment()
}
