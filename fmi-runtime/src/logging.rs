//! Messages to the master's logger: always with the format "%s" (so a '%' in a message is
//! never interpreted), always with a declared category, and never through a NULL logger.

use crate::types::{
    fmi2CallbackLogger, fmi2ComponentEnvironment, fmi2Status, fmi2String, fmi3InstanceEnvironment,
    fmi3LogMessageCallback, fmi3Status, fmi3String, Status,
};
use std::ffi::{CStr, CString};

/// The master's FMI 2.0 logger function (the non-NULL case of `fmi2CallbackLogger`).
pub type Fmi2Callback =
    unsafe extern "C" fn(fmi2ComponentEnvironment, fmi2String, fmi2Status, fmi2String, fmi2String, ...);
/// The master's FMI 3.0 `logMessage` function.
pub type Fmi3Callback = unsafe extern "C" fn(fmi3InstanceEnvironment, fmi3Status, fmi3String, fmi3String);

/// Delivers one message (instance name, status, category, message) through the FMI 2.0
/// callback. The ABI layer hands it down at instantiation, since calling into the master
/// is `unsafe` and belongs there; this module knows nothing above it.
pub type Fmi2Deliver = fn(Fmi2Callback, fmi2ComponentEnvironment, &CStr, Status, &CStr, &CStr);
/// Delivers one message (status, category, message) through the FMI 3.0 callback.
pub type Fmi3Deliver = fn(Fmi3Callback, fmi3InstanceEnvironment, Status, &CStr, &CStr);

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Category {
    Events,
    Warning,
    Discard,
    Error,
    Fatal,
    All,
}

impl Category {
    pub const ALL: [Category; 6] = [
        Category::Events,
        Category::Warning,
        Category::Discard,
        Category::Error,
        Category::Fatal,
        Category::All,
    ];

    pub fn name(self) -> &'static str {
        match self {
            Category::Events => "logEvents",
            Category::Warning => "logStatusWarning",
            Category::Discard => "logStatusDiscard",
            Category::Error => "logStatusError",
            Category::Fatal => "logStatusFatal",
            Category::All => "logAll",
        }
    }

    pub fn from_name(name: &str) -> Option<Category> {
        Category::ALL.into_iter().find(|c| c.name() == name)
    }

    pub fn for_status(status: Status) -> Category {
        match status {
            Status::Warning => Category::Warning,
            Status::Discard => Category::Discard,
            Status::Error => Category::Error,
            Status::Fatal => Category::Fatal,
            Status::Ok | Status::Pending => Category::Events,
        }
    }

    fn index(self) -> usize {
        self as usize
    }
}

/// Where messages go: the callback of the API the instance was created through.
enum Sink {
    Fmi2 {
        callback: fmi2CallbackLogger,
        environment: fmi2ComponentEnvironment,
        deliver: Fmi2Deliver,
    },
    Fmi3 {
        callback: fmi3LogMessageCallback,
        environment: fmi3InstanceEnvironment,
        deliver: Fmi3Deliver,
    },
}

/// The master's logger, copied at instantiation together with its environment pointer.
pub struct Logger {
    sink: Sink,
    instance_name: CString,
    enabled: [bool; 6],
}

fn c_text(text: &str) -> CString {
    // Interior NULs cannot cross into C; keep the rest of the message readable.
    CString::new(text.replace('\0', "?")).unwrap_or_default()
}

impl Logger {
    pub fn new(
        callback: fmi2CallbackLogger,
        environment: fmi2ComponentEnvironment,
        deliver: Fmi2Deliver,
        instance_name: &str,
        logging_on: bool,
    ) -> Logger {
        let sink = Sink::Fmi2 {
            callback,
            environment,
            deliver,
        };
        Self::with_sink(sink, instance_name, logging_on)
    }

    /// The FMI 3.0 logger: its callback takes no instance name, the environment tells
    /// the master which instance speaks.
    pub fn new_fmi3(
        callback: fmi3LogMessageCallback,
        environment: fmi3InstanceEnvironment,
        deliver: Fmi3Deliver,
        instance_name: &str,
        logging_on: bool,
    ) -> Logger {
        let sink = Sink::Fmi3 {
            callback,
            environment,
            deliver,
        };
        Self::with_sink(sink, instance_name, logging_on)
    }

    /// A logger without a master's callback (its messages go nowhere): for instances made
    /// outside a master, as the Rust tests make them.
    pub fn detached(instance_name: &str, logging_on: bool) -> Logger {
        fn nowhere(_: Fmi2Callback, _: fmi2ComponentEnvironment, _: &CStr, _: Status, _: &CStr, _: &CStr) {}
        let sink = Sink::Fmi2 {
            callback: None,
            environment: std::ptr::null_mut(),
            deliver: nowhere,
        };
        Self::with_sink(sink, instance_name, logging_on)
    }

    fn with_sink(sink: Sink, instance_name: &str, logging_on: bool) -> Logger {
        let mut logger = Logger {
            sink,
            instance_name: c_text(instance_name),
            enabled: [false; 6],
        };
        logger.set_all(logging_on);
        logger
    }

    /// Errors and fatal errors are always reported: a master that has not switched debug
    /// logging on still needs to learn why a call failed.
    pub fn set_all(&mut self, on: bool) {
        for c in Category::ALL {
            self.enabled[c.index()] = on || matches!(c, Category::Error | Category::Fatal);
        }
    }

    pub fn set(&mut self, category: Category, on: bool) {
        self.enabled[category.index()] = on;
    }

    pub fn is_enabled(&self, category: Category) -> bool {
        self.enabled[category.index()] || (self.enabled[Category::All.index()] && category != Category::All)
    }

    pub fn has_callback(&self) -> bool {
        match self.sink {
            Sink::Fmi2 { callback, .. } => callback.is_some(),
            Sink::Fmi3 { callback, .. } => callback.is_some(),
        }
    }

    pub fn log(&self, status: Status, category: Category, message: &str) {
        if !self.is_enabled(category) {
            return;
        }
        match self.sink {
            Sink::Fmi2 {
                callback: Some(callback),
                environment,
                deliver,
            } => deliver(
                callback,
                environment,
                &self.instance_name,
                status,
                &c_text(category.name()),
                &c_text(message),
            ),
            Sink::Fmi3 {
                callback: Some(callback),
                environment,
                deliver,
            } => deliver(
                callback,
                environment,
                status,
                &c_text(category.name()),
                &c_text(message),
            ),
            Sink::Fmi2 { callback: None, .. } | Sink::Fmi3 { callback: None, .. } => {}
        }
    }

    pub fn status(&self, status: Status, message: &str) {
        self.log(status, Category::for_status(status), message);
    }

    pub fn event(&self, message: &str) {
        self.log(Status::Ok, Category::Events, message);
    }
}
