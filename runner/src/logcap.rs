//! Routes FMU log messages to the run that owns the instance.
//!
//! The `fmi` crate gives every instance the same C logger, which forwards each
//! message to the global `log` facade. For FMI 2.0 the record's target is the
//! instance name and its module path "logger". The FMI 3.0 callback gets no
//! instance name (rust-fmi passes no instance environment either): its records
//! have module path "fmu" and the log category as target, so they are attributed
//! to the instance the calling thread last named with [`calling`] (an FMU logs
//! from within the call that the master makes on that thread).
//!
//! We keep the last few messages per instance name, so an error can quote what
//! the FMU said, and echo them on stderr when asked. Instance names carry a
//! process-wide counter, so parallel runs (the test harness uses threads) never
//! read each other's messages.

use std::cell::RefCell;
use std::collections::{HashMap, VecDeque};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{Mutex, MutexGuard, Once};

/// How many messages are kept per instance: enough for the context of an error.
const KEEP: usize = 32;

static ECHO: AtomicBool = AtomicBool::new(false);
static NEXT_ID: AtomicU64 = AtomicU64::new(1);
static MESSAGES: Mutex<Option<HashMap<String, VecDeque<Message>>>> = Mutex::new(None);
static INSTALL: Once = Once::new();

thread_local! {
    /// The FMI 3.0 instance this thread is calling into.
    static CALLER: RefCell<String> = const { RefCell::new(String::new()) };
}

/// Names the FMI 3.0 instance the current thread is about to call, so that what it
/// logs during the call is kept under its name. Allocates only when a name is longer
/// than any before.
pub fn calling(instance: &str) {
    CALLER.with(|c| {
        let mut c = c.borrow_mut();
        if *c != instance {
            c.clear();
            c.push_str(instance);
        }
    });
}

#[derive(Clone, Debug)]
struct Message {
    level: log::Level,
    text: String,
}

struct Capture;

impl log::Log for Capture {
    fn enabled(&self, _: &log::Metadata) -> bool {
        true
    }

    fn log(&self, record: &log::Record) {
        // The fmi crate's own trace messages are not FMU output.
        let instance = match record.module_path() {
            Some("logger") => record.target().to_owned(),
            Some("fmu") => CALLER.with(|c| c.borrow().clone()),
            _ => return,
        };
        let text = record.args().to_string();
        if ECHO.load(Ordering::Relaxed) {
            eprintln!("[{instance}] {}: {}", fmi_status(record.level()), text);
        }
        let mut map = messages();
        let queue = map.get_or_insert_with(HashMap::new).entry(instance).or_default();
        if queue.len() == KEEP {
            queue.pop_front();
        }
        queue.push_back(Message {
            level: record.level(),
            text,
        });
    }

    fn flush(&self) {}
}

/// The fmi crate maps the FMI status onto a log level; undo that for display (FMI
/// 3.0 Discard arrives as Warn, FMI 2.0 Discard as Trace).
fn fmi_status(level: log::Level) -> &'static str {
    match level {
        log::Level::Error => "Error",
        log::Level::Warn => "Warning",
        log::Level::Trace => "Discard",
        _ => "OK",
    }
}

fn messages() -> MutexGuard<'static, Option<HashMap<String, VecDeque<Message>>>> {
    // A panic while holding the lock leaves only a message queue behind: keep going.
    MESSAGES.lock().unwrap_or_else(|poisoned| poisoned.into_inner())
}

/// Installs the capturing logger (once per process). If the embedding program has
/// already installed another `log` logger, FMU messages go there instead and
/// errors carry no FMU detail.
pub fn install(echo: bool) {
    INSTALL.call_once(|| {
        if log::set_logger(&Capture).is_ok() {
            // Discard messages arrive at Trace level.
            log::set_max_level(log::LevelFilter::Trace);
        }
    });
    if echo {
        ECHO.store(true, Ordering::Relaxed);
    }
}

/// A process-unique instance name for an FMU playing `role`.
pub fn unique_name(role: &str) -> String {
    format!("{role}-{}", NEXT_ID.fetch_add(1, Ordering::Relaxed))
}

/// What the instance last complained about: its last non-OK message, or its last
/// message, or a note that it said nothing.
pub fn last_problem(instance: &str) -> String {
    let map = messages();
    let Some(queue) = map.as_ref().and_then(|m| m.get(instance)) else {
        return "the FMU logged no message".to_owned();
    };
    queue
        .iter()
        .rev()
        .find(|m| m.level != log::Level::Info)
        .or_else(|| queue.back())
        .map(|m| m.text.clone())
        .unwrap_or_else(|| "the FMU logged no message".to_owned())
}

/// Drops the messages of a freed instance.
pub fn forget(instance: &str) {
    if let Some(map) = messages().as_mut() {
        map.remove(instance);
    }
}
