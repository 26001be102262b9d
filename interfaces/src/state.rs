//! Component states as bytes (get_state / set_state): a tag naming the component, then
//! length-prefixed little-endian arrays. Reading checks every length, so a truncated or
//! foreign state is refused, never half-applied.

use crate::lifecycle::LifecycleError;

#[derive(Debug, Default)]
pub struct StateWriter {
    bytes: Vec<u8>,
}

impl StateWriter {
    pub fn new(tag: &str) -> StateWriter {
        let mut w = StateWriter::default();
        w.u64(tag.len() as u64);
        w.bytes.extend_from_slice(tag.as_bytes());
        w
    }
    pub fn u64(&mut self, v: u64) {
        self.bytes.extend_from_slice(&v.to_le_bytes());
    }
    pub fn f64s(&mut self, v: &[f64]) {
        self.u64(v.len() as u64);
        for x in v {
            self.bytes.extend_from_slice(&x.to_le_bytes());
        }
    }
    pub fn finish(self) -> Vec<u8> {
        self.bytes
    }
}

#[derive(Debug)]
pub struct StateReader<'a> {
    bytes: &'a [u8],
    at: usize,
}

fn short(what: &str) -> LifecycleError {
    LifecycleError::Component(format!("state truncated or malformed at {what}"))
}

impl<'a> StateReader<'a> {
    /// Open a state written with `tag`.
    pub fn new(bytes: &'a [u8], tag: &str) -> Result<StateReader<'a>, LifecycleError> {
        let mut r = StateReader { bytes, at: 0 };
        let n = r.u64()? as usize;
        let got = r.take(n, "tag")?;
        if got != tag.as_bytes() {
            return Err(LifecycleError::Component(format!(
                "state is of {:?}, not {tag:?}",
                String::from_utf8_lossy(got)
            )));
        }
        Ok(r)
    }
    fn take(&mut self, n: usize, what: &str) -> Result<&'a [u8], LifecycleError> {
        let end = self.at.checked_add(n).ok_or_else(|| short(what))?;
        let s = self.bytes.get(self.at..end).ok_or_else(|| short(what))?;
        self.at = end;
        Ok(s)
    }
    pub fn u64(&mut self) -> Result<u64, LifecycleError> {
        let s = self.take(8, "an integer")?;
        Ok(u64::from_le_bytes(s.try_into().expect("eight bytes")))
    }
    /// Read an array of exactly `into.len()` values into `into`.
    pub fn f64s_into(&mut self, into: &mut [f64], what: &str) -> Result<(), LifecycleError> {
        let n = self.u64()? as usize;
        if n != into.len() {
            return Err(LifecycleError::Component(format!(
                "state has {n} values for {what}; {} expected",
                into.len()
            )));
        }
        let s = self.take(8 * n, what)?;
        for (v, b) in into.iter_mut().zip(s.chunks_exact(8)) {
            *v = f64::from_le_bytes(b.try_into().expect("eight bytes"));
        }
        Ok(())
    }
    /// Every byte must have been read.
    pub fn finish(self) -> Result<(), LifecycleError> {
        if self.at == self.bytes.len() {
            Ok(())
        } else {
            Err(LifecycleError::Component(format!(
                "state has {} bytes left over",
                self.bytes.len() - self.at
            )))
        }
    }
}

/// A node's state file (what a Checkpoint command writes and `--restore` reads): the magic
/// `COSIMST1`, the step after which the state was taken and the run id of the run that took it
/// (each a u64, little-endian), then the component's state bytes. The coordinator checks the
/// header (and the file's checksum, which the checkpoint records) before any node starts.
pub const STATE_MAGIC: [u8; 8] = *b"COSIMST1";
/// Bytes before the component's state.
pub const STATE_HEADER: usize = 24;

/// What a state file's header says.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct StateHeader {
    pub step: u64,
    pub run_id: u64,
}

/// The bytes of a state file for `state`.
pub fn state_file(header: StateHeader, state: &[u8]) -> Vec<u8> {
    let mut out = Vec::with_capacity(STATE_HEADER + state.len());
    out.extend_from_slice(&STATE_MAGIC);
    out.extend_from_slice(&header.step.to_le_bytes());
    out.extend_from_slice(&header.run_id.to_le_bytes());
    out.extend_from_slice(state);
    out
}

/// A state file's header and the component's state, or why the bytes are not a state file.
pub fn read_state_file(bytes: &[u8]) -> Result<(StateHeader, &[u8]), String> {
    if bytes.len() < STATE_HEADER {
        return Err(format!(
            "{} bytes: too short for a state file (a {STATE_HEADER}-byte header first)",
            bytes.len()
        ));
    }
    if bytes[..8] != STATE_MAGIC {
        return Err("not a cosim state file (no COSIMST1 header)".into());
    }
    let word = |k: usize| u64::from_le_bytes(bytes[k..k + 8].try_into().expect("eight bytes"));
    Ok((
        StateHeader {
            step: word(8),
            run_id: word(16),
        },
        &bytes[STATE_HEADER..],
    ))
}
