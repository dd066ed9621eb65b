//! FMU states: an in-memory copy for Get/SetFMUstate, and an explicit, versioned byte
//! format for serialization (magic, format version, model identifier, GUID, payload).

use crate::{FmuModel, MachineState};
use serde::{Deserialize, Serialize};

pub const STATE_MAGIC: &[u8; 8] = b"FMI2STAT";
pub const STATE_FORMAT_VERSION: u32 = 1;

/// Everything that `fmi2SetFMUstate` restores.
#[derive(Clone, Serialize, Deserialize)]
#[serde(bound = "M: FmuModel")]
pub struct SavedState<M: FmuModel> {
    pub model: M,
    pub machine_state: MachineState,
    pub time: f64,
    pub start_time: f64,
    pub stop_time: Option<f64>,
    pub last_successful_time: f64,
}

fn put_block(out: &mut Vec<u8>, bytes: &[u8]) {
    out.extend_from_slice(&(bytes.len() as u64).to_le_bytes());
    out.extend_from_slice(bytes);
}

fn take_block<'a>(input: &mut &'a [u8], what: &str) -> Result<&'a [u8], String> {
    let (len_bytes, rest) = input
        .split_at_checked(8)
        .ok_or_else(|| format!("truncated before the length of {what}"))?;
    let mut len = [0u8; 8];
    len.copy_from_slice(len_bytes);
    let len = usize::try_from(u64::from_le_bytes(len)).map_err(|_| format!("length of {what} too large"))?;
    let (block, rest) = rest
        .split_at_checked(len)
        .ok_or_else(|| format!("truncated inside {what}"))?;
    *input = rest;
    Ok(block)
}

impl<M: FmuModel> SavedState<M> {
    pub fn to_bytes(&self, guid: &str) -> Result<Vec<u8>, String> {
        let payload = postcard::to_allocvec(self).map_err(|e| format!("cannot encode the state: {e}"))?;
        let mut out = Vec::with_capacity(payload.len() + 128);
        out.extend_from_slice(STATE_MAGIC);
        out.extend_from_slice(&STATE_FORMAT_VERSION.to_le_bytes());
        put_block(&mut out, M::MODEL_IDENTIFIER.as_bytes());
        put_block(&mut out, guid.as_bytes());
        put_block(&mut out, &payload);
        Ok(out)
    }

    pub fn from_bytes(bytes: &[u8], guid: &str) -> Result<Self, String> {
        let mut input = bytes;
        let (magic, rest) = input
            .split_at_checked(STATE_MAGIC.len())
            .ok_or("too short to be an FMU state")?;
        if magic != STATE_MAGIC {
            return Err("not a serialized FMU state of this runtime (bad magic)".into());
        }
        let (version, rest) = rest.split_at_checked(4).ok_or("truncated before the format version")?;
        let version = u32::from_le_bytes([version[0], version[1], version[2], version[3]]);
        if version != STATE_FORMAT_VERSION {
            return Err(format!(
                "state format version {version}, this FMU reads version {STATE_FORMAT_VERSION}"
            ));
        }
        input = rest;
        let identifier = take_block(&mut input, "the model identifier")?;
        if identifier != M::MODEL_IDENTIFIER.as_bytes() {
            return Err(format!(
                "state of model `{}`, this is `{}`",
                String::from_utf8_lossy(identifier),
                M::MODEL_IDENTIFIER
            ));
        }
        let state_guid = take_block(&mut input, "the GUID")?;
        if state_guid != guid.as_bytes() {
            return Err(format!(
                "state of GUID {}, this FMU has GUID {guid} (another version of the FMU)",
                String::from_utf8_lossy(state_guid)
            ));
        }
        let payload = take_block(&mut input, "the payload")?;
        if !input.is_empty() {
            return Err(format!("{} trailing bytes after the payload", input.len()));
        }
        postcard::from_bytes(payload).map_err(|e| format!("corrupt payload: {e}"))
    }
}
