//! `fmi2Status` / `fmi3Status` with readable assertion output. The two enumerations agree
//! on every value both have (OK 0 .. Fatal 4; Pending 5 is FMI 2.0 only), so one type
//! serves both ABIs.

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

    /// OK .. Fatal: the statuses a synchronous FMU may return.
    pub fn is_defined(self) -> bool {
        self.0 <= h::fmi2Status_fmi2Fatal
    }
}

impl fmt::Debug for Status {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let name = match self.0 {
            h::fmi2Status_fmi2OK => "OK",
            h::fmi2Status_fmi2Warning => "Warning",
            h::fmi2Status_fmi2Discard => "Discard",
            h::fmi2Status_fmi2Error => "Error",
            h::fmi2Status_fmi2Fatal => "Fatal",
            h::fmi2Status_fmi2Pending => "Pending (FMI 2.0)",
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

// The FMI 3.0 statuses are those of FMI 2.0 without Pending: one `Status` for both.
const _: () = {
    use fmi_sys::fmi3 as h3;
    assert!(h3::fmi3Status_fmi3OK == h::fmi2Status_fmi2OK);
    assert!(h3::fmi3Status_fmi3Warning == h::fmi2Status_fmi2Warning);
    assert!(h3::fmi3Status_fmi3Discard == h::fmi2Status_fmi2Discard);
    assert!(h3::fmi3Status_fmi3Error == h::fmi2Status_fmi2Error);
    assert!(h3::fmi3Status_fmi3Fatal == h::fmi2Status_fmi2Fatal);
};
