//! The pipe protocol between the master and a `cosim-host` process: frames of a little-endian
//! `u32` length and that many bytes. A request is an opcode and its arguments; a response is
//! `0` (done), `1` (failed, then the error text), [`END`] (the FMU ended the simulation) or
//! [`STATUS`] (an FMI call failed with a status), the host's counters ([`Tail`]), then the
//! results or the details. Numbers travel as their raw little-endian bytes, so values cross the pipe bit for
//! bit, and encoding costs nothing measurable next to the two context switches of a call.

use std::io::{Read, Write};

use anyhow::{Result, anyhow, bail};

use crate::fmi::LogCounts;

/// Opening: FMU path, instance name, echo level, preloads (answered before any other request).
pub const OPEN: u8 = 0;
/// fmi2SetupExperiment + fmi2EnterInitializationMode: start, has stop, stop.
pub const SETUP: u8 = 1;
/// fmi2ExitInitializationMode.
pub const EXIT_INIT: u8 = 2;
/// fmi2SetReal: vrs, values.
pub const SET_REAL: u8 = 3;
/// fmi2GetReal: vrs → values.
pub const GET_REAL: u8 = 4;
/// fmi2SetRealInputDerivatives: vrs, values.
pub const SET_DER: u8 = 5;
/// fmi2SetInteger: vrs, values.
pub const SET_INT: u8 = 6;
/// fmi2GetInteger: vrs → values.
pub const GET_INT: u8 = 7;
/// fmi2SetBoolean: vrs, values as bytes.
pub const SET_BOOL: u8 = 8;
/// fmi2GetBoolean: vrs → values as bytes.
pub const GET_BOOL: u8 = 9;
/// fmi2SetString: vrs, strings.
pub const SET_STRING: u8 = 10;
/// fmi2DoStep: t, h.
pub const DO_STEP: u8 = 11;
/// fmi2GetFMUstate into the host's slot.
pub const SAVE: u8 = 12;
/// fmi2SetFMUstate from the host's slot.
pub const RESTORE: u8 = 13;
/// fmi2Terminate.
pub const TERMINATE: u8 = 14;

/// Response: the FMU ended the simulation ([`crate::master::Terminated`]): the time reached
/// (f64) and how it said so (u8: 0 fmi2Terminated, 1 a Discard taken as the end).
pub const END: u8 = 2;
/// Response: an FMI call returned a failing status ([`crate::fmu::FmuError`]): the status
/// ([`status_code`]), the call's name and the message.
pub const STATUS: u8 = 3;

/// How a unit ended the simulation, as the byte of an [`END`] response.
pub fn end_code(s: crate::master::EndSignal) -> u8 {
    match s {
        crate::master::EndSignal::Terminated => 0,
        crate::master::EndSignal::Discard => 1,
    }
}

/// The [`crate::master::EndSignal`] of an [`end_code`].
pub fn end_of(code: u8) -> crate::master::EndSignal {
    match code {
        0 => crate::master::EndSignal::Terminated,
        _ => crate::master::EndSignal::Discard,
    }
}

/// An fmi2Status as one byte (an invalid one as 255).
pub fn status_code(s: crate::fmi::Fmi2Status) -> u8 {
    use crate::fmi::Fmi2Status as S;
    match s {
        S::Ok => 0,
        S::Warning => 1,
        S::Discard => 2,
        S::Error => 3,
        S::Fatal => 4,
        S::Pending => 5,
        S::Invalid(_) => 255,
    }
}

/// The fmi2Status of a [`status_code`].
pub fn status_of(code: u8) -> crate::fmi::Fmi2Status {
    crate::fmi::Fmi2Status::from_raw(if code == 255 { -1 } else { i32::from(code) })
}

/// A frame longer than this is a broken peer, not a message (1 GiB).
const MAX_FRAME: usize = 1 << 30;

/// The host's counters, sent with every response so that the master's statistics need no
/// call of their own (and survive the host's death).
#[derive(Debug, Clone, Default)]
pub struct Tail {
    /// FMI calls made.
    pub calls: u64,
    /// Nanoseconds spent in fmi2DoStep.
    pub step_nanos: u64,
    /// The instance's log counts.
    pub log: LogCounts,
}

/// An outgoing frame.
#[derive(Default)]
pub struct Out(pub Vec<u8>);

impl Out {
    /// Starts a frame (the length is filled in by [`Out::send`]).
    pub fn start(&mut self, op: u8) -> &mut Self {
        self.0.clear();
        self.0.extend_from_slice(&[0; 4]);
        self.0.push(op);
        self
    }
    /// A byte.
    pub fn u8(&mut self, v: u8) -> &mut Self {
        self.0.push(v);
        self
    }
    /// A u64.
    pub fn u64(&mut self, v: u64) -> &mut Self {
        self.0.extend_from_slice(&v.to_le_bytes());
        self
    }
    /// An f64, bit for bit.
    pub fn f64(&mut self, v: f64) -> &mut Self {
        self.0.extend_from_slice(&v.to_le_bytes());
        self
    }
    fn len(&mut self, n: usize) -> &mut Self {
        self.0.extend_from_slice(&(n as u32).to_le_bytes());
        self
    }
    /// A u32 array.
    pub fn u32s(&mut self, v: &[u32]) -> &mut Self {
        self.len(v.len());
        for x in v {
            self.0.extend_from_slice(&x.to_le_bytes());
        }
        self
    }
    /// An i32 array.
    pub fn i32s(&mut self, v: &[i32]) -> &mut Self {
        self.len(v.len());
        for x in v {
            self.0.extend_from_slice(&x.to_le_bytes());
        }
        self
    }
    /// An f64 array, bit for bit.
    pub fn f64s(&mut self, v: &[f64]) -> &mut Self {
        self.len(v.len());
        for x in v {
            self.0.extend_from_slice(&x.to_le_bytes());
        }
        self
    }
    /// A bool array as bytes.
    pub fn bools(&mut self, v: &[bool]) -> &mut Self {
        self.len(v.len());
        self.0.extend(v.iter().map(|&b| b as u8));
        self
    }
    /// A string.
    pub fn str(&mut self, s: &str) -> &mut Self {
        self.len(s.len());
        self.0.extend_from_slice(s.as_bytes());
        self
    }
    /// The counters.
    pub fn tail(&mut self, t: &Tail) -> &mut Self {
        self.u64(t.calls).u64(t.step_nanos);
        let l = &t.log;
        for v in [
            l.messages,
            l.echoed,
            l.suppressed,
            l.truncated,
            l.unformatted,
        ] {
            self.u64(v);
        }
        self
    }
    /// Writes the frame.
    pub fn send(&mut self, w: &mut impl Write) -> std::io::Result<()> {
        let n = (self.0.len() - 4) as u32;
        self.0[..4].copy_from_slice(&n.to_le_bytes());
        w.write_all(&self.0)?;
        w.flush()
    }
}

/// Reads one frame into `buf`; `Ok(false)` at end of input before a frame starts.
pub fn receive(r: &mut impl Read, buf: &mut Vec<u8>) -> std::io::Result<bool> {
    let mut len = [0u8; 4];
    let mut got = 0;
    while got < 4 {
        match r.read(&mut len[got..]) {
            Ok(0) if got == 0 => return Ok(false),
            Ok(0) => return Err(std::io::ErrorKind::UnexpectedEof.into()),
            Ok(n) => got += n,
            Err(e) if e.kind() == std::io::ErrorKind::Interrupted => {}
            Err(e) => return Err(e),
        }
    }
    let n = u32::from_le_bytes(len) as usize;
    if n > MAX_FRAME {
        return Err(std::io::Error::new(
            std::io::ErrorKind::InvalidData,
            format!("a frame of {n} bytes"),
        ));
    }
    buf.resize(n, 0);
    r.read_exact(buf)?;
    Ok(true)
}

/// Reads a received frame.
pub struct In<'a> {
    b: &'a [u8],
    at: usize,
}

impl<'a> In<'a> {
    /// From a frame's bytes.
    pub fn new(b: &'a [u8]) -> In<'a> {
        In { b, at: 0 }
    }
    fn take(&mut self, n: usize) -> Result<&'a [u8]> {
        let end = self
            .at
            .checked_add(n)
            .filter(|&e| e <= self.b.len())
            .ok_or_else(|| anyhow!("a truncated message from the other side of the pipe"))?;
        let s = &self.b[self.at..end];
        self.at = end;
        Ok(s)
    }
    /// A byte.
    pub fn u8(&mut self) -> Result<u8> {
        Ok(self.take(1)?[0])
    }
    /// A u64.
    pub fn u64(&mut self) -> Result<u64> {
        Ok(u64::from_le_bytes(self.take(8)?.try_into()?))
    }
    /// An f64.
    pub fn f64(&mut self) -> Result<f64> {
        Ok(f64::from_le_bytes(self.take(8)?.try_into()?))
    }
    fn len(&mut self) -> Result<usize> {
        Ok(u32::from_le_bytes(self.take(4)?.try_into()?) as usize)
    }
    /// A u32 array.
    pub fn u32s(&mut self) -> Result<Vec<u32>> {
        let n = self.len()?;
        let b = self.take(n.checked_mul(4).ok_or_else(|| anyhow!("too long"))?)?;
        Ok(b.chunks_exact(4)
            .map(|c| u32::from_le_bytes([c[0], c[1], c[2], c[3]]))
            .collect())
    }
    /// An i32 array.
    pub fn i32s(&mut self) -> Result<Vec<i32>> {
        Ok(self.u32s()?.into_iter().map(|v| v as i32).collect())
    }
    /// An i32 array into `out`, whose length it must have.
    pub fn i32s_into(&mut self, out: &mut [i32]) -> Result<()> {
        fill(&self.i32s()?, out)
    }
    /// A bool array into `out`, whose length it must have.
    pub fn bools_into(&mut self, out: &mut [bool]) -> Result<()> {
        fill(&self.bools()?, out)
    }
    /// An f64 array into `out`, whose length it must have (read in place: the Real values of
    /// every step cross here).
    pub fn f64s_into(&mut self, out: &mut [f64]) -> Result<()> {
        let n = self.len()?;
        if n != out.len() {
            bail!(wrong_length(n, out.len()));
        }
        let b = self.take(out.len() * 8)?;
        for (o, c) in out.iter_mut().zip(b.chunks_exact(8)) {
            *o = f64::from_le_bytes(c.try_into()?);
        }
        Ok(())
    }
    /// An f64 array.
    pub fn f64s(&mut self) -> Result<Vec<f64>> {
        let n = self.len()?;
        let b = self.take(n.checked_mul(8).ok_or_else(|| anyhow!("too long"))?)?;
        b.chunks_exact(8)
            .map(|c| Ok(f64::from_le_bytes(c.try_into()?)))
            .collect()
    }
    /// A bool array.
    pub fn bools(&mut self) -> Result<Vec<bool>> {
        let n = self.len()?;
        Ok(self.take(n)?.iter().map(|&b| b != 0).collect())
    }
    /// A string.
    pub fn str(&mut self) -> Result<String> {
        let n = self.len()?;
        Ok(String::from_utf8_lossy(self.take(n)?).into_owned())
    }
    /// The counters.
    pub fn tail(&mut self) -> Result<Tail> {
        Ok(Tail {
            calls: self.u64()?,
            step_nanos: self.u64()?,
            log: LogCounts {
                messages: self.u64()?,
                echoed: self.u64()?,
                suppressed: self.u64()?,
                truncated: self.u64()?,
                unformatted: self.u64()?,
            },
        })
    }
}

fn wrong_length(got: usize, asked: usize) -> String {
    format!("the other side of the pipe sent {got} values where {asked} were asked for")
}

/// Copies `v` into `out`, whose length it must have.
fn fill<T: Copy>(v: &[T], out: &mut [T]) -> Result<()> {
    if v.len() != out.len() {
        bail!(wrong_length(v.len(), out.len()));
    }
    out.copy_from_slice(v);
    Ok(())
}
