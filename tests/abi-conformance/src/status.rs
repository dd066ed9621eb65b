//! `fmi2Status` with readable assertion output.

use fmi_sys::fmi2 as h;
use std::fmt;

#[derive(Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub struct Status(pub h::fmi2Status);

impl Status {
    pub const OK: Status = Status(h::fmi2Status_fmi2OK);
    pub const WARNING: Status = Status(h::fmi2Status_fmi2Warning);
    pub const DISCARD: Status = Status(h::fmi2Status_fmi2Discard);
    pub const ERROR: Status = Status(h::fmi2Status_fmi2Error);
    pub const FATAL: Status = Status(h::fmi2Status_fmi2Fatal);
    pub const PENDING: Status = Status(h::fmi2Status_fmi2Pending);

    /// fmi2OK .. fmi2Fatal: the statuses a synchronous FMU may return.
    pub fn is_defined(self) -> bool {
        self.0 <= h::fmi2Status_fmi2Fatal
    }
}

impl fmt::Debug for Status {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let name = match self.0 {
            h::fmi2Status_fmi2OK => "fmi2OK",
            h::fmi2Status_fmi2Warning => "fmi2Warning",
            h::fmi2Status_fmi2Discard => "fmi2Discard",
            h::fmi2Status_fmi2Error => "fmi2Error",
            h::fmi2Status_fmi2Fatal => "fmi2Fatal",
            h::fmi2Status_fmi2Pending => "fmi2Pending",
            _ => "undefined status",
        };
        write!(f, "{name}({})", self.0)
    }
}

impl From<h::fmi2Status> for Status {
    fn from(s: h::fmi2Status) -> Status {
        Status(s)
    }
}
