//! The master's side of an isolated FMU: a [`Slave`] whose calls are requests to its
//! `cosim-host` process. A host that dies (a signal, an exit) or does not answer within the call
//! timeout (then it is killed) turns the call into an error naming the FMU, the signal, the FMI
//! call and the time; the run stops there as after any failed call, rows and sidecar kept.

use std::io::Read;
use std::os::fd::AsRawFd;
use std::os::unix::process::{CommandExt, ExitStatusExt};
use std::path::Path;
use std::process::{Child, ChildStdin, ChildStdout, Command, ExitStatus, Stdio};
use std::time::{Duration, Instant};

use anyhow::{Context, Result, anyhow, bail};

use super::protocol::{self as p, In, Out, Tail};
use crate::fmi::{Fmi2Status, LogCounts, LogLine};
use crate::fmu::{Fmu, time_label};
use crate::master::Slave;
use crate::system::{ParameterSetting, TypedValue};

/// Opening (unpacking, loading, fmi2Instantiate) may take longer than one call: it is given at
/// least this long.
const OPEN_TIMEOUT: Duration = Duration::from_secs(60);

/// How long a host whose pipe was closed has to free its instance and exit before it is
/// killed.
const EXIT_GRACE: Duration = Duration::from_secs(5);

/// An FMU instance in its own `cosim-host` process.
pub struct Isolated {
    name: String,
    fmu: Fmu,
    child: Child,
    to: Option<ChildStdin>,
    from: ChildStdout,
    timeout: Option<Duration>,
    time: Option<f64>,
    saved_time: Option<f64>,
    tail: Tail,
    /// Why the host is gone, once it is.
    dead: Option<String>,
    out: Out,
    buf: Vec<u8>,
    /// The host's TMPDIR, holding what it unpacks: removed here even if the host was killed.
    _tmp: tempfile::TempDir,
}

/// The signal's name, for messages.
fn signal_name(sig: i32) -> &'static str {
    match sig {
        libc::SIGSEGV => "SIGSEGV",
        libc::SIGABRT => "SIGABRT",
        libc::SIGBUS => "SIGBUS",
        libc::SIGFPE => "SIGFPE",
        libc::SIGILL => "SIGILL",
        libc::SIGKILL => "SIGKILL",
        libc::SIGTERM => "SIGTERM",
        libc::SIGINT => "SIGINT",
        libc::SIGPIPE => "SIGPIPE",
        _ => "a signal",
    }
}

impl Isolated {
    /// Starts `exe` (the `cosim-host` program) for instance `name` of `fmu` and has it open and
    /// instantiate the FMU with the options the master opened it with.
    pub fn spawn(exe: &Path, name: &str, fmu: &Fmu, timeout: Option<Duration>) -> Result<Isolated> {
        let tmp = tempfile::Builder::new()
            .prefix(&crate::archive::owned_prefix("cosim-host"))
            .tempdir()
            .context("cannot create a temporary directory")?;
        let mut child = Command::new(exe)
            .env("TMPDIR", tmp.path())
            .stdin(Stdio::piped())
            .stdout(Stdio::piped())
            .stderr(Stdio::inherit())
            // Its own process group: a Ctrl-C at the terminal reaches the master only, which
            // stops at the next step boundary and then ends its hosts itself.
            .process_group(0)
            .spawn()
            .with_context(|| format!("{name}: cannot start {}", exe.display()))?;
        let to = child.stdin.take();
        let from = child
            .stdout
            .take()
            .ok_or_else(|| anyhow!("{name}: no pipe to its host"))?;
        let mut host = Isolated {
            name: name.to_string(),
            fmu: fmu.clone(),
            child,
            to,
            from,
            timeout,
            time: None,
            saved_time: None,
            tail: Tail::default(),
            dead: None,
            out: Out::default(),
            buf: Vec::new(),
            _tmp: tmp,
        };
        let o = fmu.options();
        let path = std::path::absolute(&fmu.path).unwrap_or_else(|_| fmu.path.clone());
        host.out
            .start(p::OPEN)
            .str(&path.to_string_lossy())
            .str(name)
            .u8(match o.echo {
                None => 0,
                Some(Fmi2Status::Ok) => 1,
                Some(Fmi2Status::Warning) => 2,
                Some(_) => 3,
            })
            .u8(o.no_auto_python as u8)
            .u64(o.preload.len() as u64);
        for l in &o.preload {
            let l = std::path::absolute(l).unwrap_or_else(|_| l.clone());
            host.out.str(&l.to_string_lossy());
        }
        let open_timeout = timeout.map(|t| t.max(OPEN_TIMEOUT));
        host.call_with("fmi2Instantiate", open_timeout)?;
        Ok(host)
    }

    /// Sets a parameter as [`crate::system::System::instantiate`] does.
    pub fn set_parameter(&mut self, p: &ParameterSetting) -> Result<()> {
        let vr = [p.value_reference];
        match &p.value {
            TypedValue::Real(x) => Slave::set_real(self, &vr, &[*x]),
            TypedValue::Integer(x) => Slave::set_integer(self, &vr, &[*x]),
            TypedValue::Boolean(x) => Slave::set_boolean(self, &vr, &[*x]),
            TypedValue::String(x) => {
                self.out.start(p::SET_STRING).u32s(&vr).u64(1).str(x);
                self.call("fmi2SetString")
            }
        }
    }

    fn call(&mut self, call: &'static str) -> Result<()> {
        self.call_with(call, self.timeout)
    }

    /// Sends the request in `out` and reads the response into `buf`; on success the results
    /// start after the status byte and the counters.
    fn call_with(&mut self, call: &'static str, timeout: Option<Duration>) -> Result<()> {
        if let Some(why) = &self.dead {
            bail!("FMU '{}' cannot take {call}: {why}", self.name);
        }
        let deadline = timeout.map(|t| Instant::now() + t);
        let sent = match self.to.as_mut() {
            Some(to) => self.out.send(to),
            None => Err(std::io::ErrorKind::BrokenPipe.into()),
        };
        let received = sent.and_then(|()| receive(&mut self.from, &mut self.buf, deadline));
        match received {
            Ok(()) => {}
            Err(e) if e.kind() == std::io::ErrorKind::TimedOut => {
                let _ = self.child.kill();
                let _ = self.child.wait();
                let why = format!(
                    "did not return from {call} within the call timeout of {} s{} (its host \
                     process was killed)",
                    timeout.map(|t| t.as_secs_f64()).unwrap_or(0.0),
                    self.at()
                );
                self.dead = Some(format!("its host was killed after {call} timed out"));
                bail!("FMU '{}' {why}", self.name);
            }
            Err(e) => {
                let why = self.ended(&e);
                self.dead = Some(format!("its host process ended ({why})"));
                bail!("FMU '{}' {why} in {call}{}", self.name, self.at());
            }
        }
        let mut i = In::new(&self.buf);
        let ok = i.u8()?;
        self.tail = i.tail()?;
        match ok {
            0 => Ok(()),
            p::END => {
                let time = i.f64()?;
                let signal = p::end_of(i.u8()?);
                Err(crate::master::Terminated {
                    instance: self.name.clone(),
                    time,
                    signal,
                }
                .into())
            }
            p::STATUS => {
                let status = p::status_of(i.u8()?);
                let call = i.str()?;
                let message = i.str()?;
                Err(super::RemoteStatus {
                    status,
                    call,
                    message,
                }
                .into())
            }
            _ => Err(anyhow!(i.str()?)),
        }
    }

    /// " at t = … s" for messages, as [`crate::fmu::FmuError`] says it.
    fn at(&self) -> String {
        self.time
            .map(|t| format!(" at t = {} s", time_label(t)))
            .unwrap_or_default()
    }

    /// What became of a host whose pipe broke: "crashed (signal 11, SIGSEGV)" or "exited with
    /// status 3".
    fn ended(&mut self, e: &std::io::Error) -> String {
        let status = wait_a_little(&mut self.child, EXIT_GRACE);
        match status {
            Some(s) => describe(s),
            None => {
                let _ = self.child.kill();
                let _ = self.child.wait();
                format!("broke its pipe ({e}) and was killed")
            }
        }
    }

    /// The results of the last call.
    fn results(&self) -> Result<In<'_>> {
        let mut i = In::new(&self.buf);
        i.u8()?;
        i.tail()?;
        Ok(i)
    }
}

/// "crashed (signal 11, SIGSEGV)" / "exited with status 3".
fn describe(s: ExitStatus) -> String {
    match (s.signal(), s.code()) {
        (Some(sig), _) => format!("crashed (signal {sig}, {})", signal_name(sig)),
        (None, Some(code)) => format!("ended its host process (exit status {code})"),
        _ => format!("ended its host process ({s})"),
    }
}

/// Waits up to `grace` for the child to exit.
fn wait_a_little(child: &mut Child, grace: Duration) -> Option<ExitStatus> {
    let t = Instant::now();
    loop {
        match child.try_wait() {
            Ok(Some(s)) => return Some(s),
            Ok(None) if t.elapsed() < grace => std::thread::sleep(Duration::from_millis(5)),
            _ => return None,
        }
    }
}

/// Reads one frame, waiting at most until `deadline` (poll(2) before each read).
fn receive(
    from: &mut ChildStdout,
    buf: &mut Vec<u8>,
    deadline: Option<Instant>,
) -> std::io::Result<()> {
    let Some(deadline) = deadline else {
        return match p::receive(from, buf)? {
            true => Ok(()),
            false => Err(std::io::ErrorKind::UnexpectedEof.into()),
        };
    };
    let mut read_exact = |dst: &mut [u8]| -> std::io::Result<()> {
        let mut got = 0;
        while got < dst.len() {
            let left = deadline.saturating_duration_since(Instant::now());
            if left.is_zero() {
                return Err(std::io::ErrorKind::TimedOut.into());
            }
            let mut pfd = libc::pollfd {
                fd: from.as_raw_fd(),
                events: libc::POLLIN,
                revents: 0,
            };
            let ms = libc::c_int::try_from(left.as_millis().max(1)).unwrap_or(libc::c_int::MAX);
            // SAFETY: one pollfd on a descriptor this process owns.
            let r = unsafe { libc::poll(&mut pfd, 1, ms) };
            if r < 0 {
                let e = std::io::Error::last_os_error();
                if e.kind() == std::io::ErrorKind::Interrupted {
                    continue;
                }
                return Err(e);
            }
            if r == 0 {
                continue;
            }
            match from.read(&mut dst[got..]) {
                Ok(0) => return Err(std::io::ErrorKind::UnexpectedEof.into()),
                Ok(n) => got += n,
                Err(e) if e.kind() == std::io::ErrorKind::Interrupted => {}
                Err(e) => return Err(e),
            }
        }
        Ok(())
    };
    let mut len = [0u8; 4];
    read_exact(&mut len)?;
    let n = u32::from_le_bytes(len) as usize;
    if n > 1 << 30 {
        return Err(std::io::Error::new(
            std::io::ErrorKind::InvalidData,
            format!("a frame of {n} bytes"),
        ));
    }
    buf.resize(n, 0);
    read_exact(buf)
}

impl Drop for Isolated {
    fn drop(&mut self) {
        // Closing the pipe asks the host to free its instance and exit.
        self.to = None;
        if wait_a_little(&mut self.child, EXIT_GRACE).is_none() {
            let _ = self.child.kill();
            let _ = self.child.wait();
        }
    }
}

impl Slave for Isolated {
    fn name(&self) -> &str {
        &self.name
    }
    fn can_get_set_state(&self) -> bool {
        self.fmu.md.co_simulation.can_get_and_set_fmu_state
    }
    fn can_interpolate_inputs(&self) -> bool {
        self.fmu.md.co_simulation.can_interpolate_inputs
    }
    fn setup(&mut self, start: f64, stop: Option<f64>) -> Result<()> {
        self.out
            .start(p::SETUP)
            .f64(start)
            .u8(stop.is_some() as u8)
            .f64(stop.unwrap_or(0.0));
        self.call("fmi2SetupExperiment")
    }
    fn exit_initialization(&mut self) -> Result<()> {
        self.out.start(p::EXIT_INIT);
        self.call("fmi2ExitInitializationMode")
    }
    fn set_real(&mut self, vr: &[u32], values: &[f64]) -> Result<()> {
        self.out.start(p::SET_REAL).u32s(vr).f64s(values);
        self.call("fmi2SetReal")
    }
    fn get_real(&mut self, vr: &[u32], values: &mut [f64]) -> Result<()> {
        self.out.start(p::GET_REAL).u32s(vr);
        self.call("fmi2GetReal")?;
        self.results()?.f64s_into(values)
    }
    fn set_real_input_derivatives(&mut self, vr: &[u32], der: &[f64]) -> Result<()> {
        self.out.start(p::SET_DER).u32s(vr).f64s(der);
        self.call("fmi2SetRealInputDerivatives")
    }
    fn set_integer(&mut self, vr: &[u32], values: &[i32]) -> Result<()> {
        self.out.start(p::SET_INT).u32s(vr).i32s(values);
        self.call("fmi2SetInteger")
    }
    fn get_integer(&mut self, vr: &[u32], values: &mut [i32]) -> Result<()> {
        self.out.start(p::GET_INT).u32s(vr);
        self.call("fmi2GetInteger")?;
        self.results()?.i32s_into(values)
    }
    fn set_boolean(&mut self, vr: &[u32], values: &[bool]) -> Result<()> {
        self.out.start(p::SET_BOOL).u32s(vr).bools(values);
        self.call("fmi2SetBoolean")
    }
    fn get_boolean(&mut self, vr: &[u32], values: &mut [bool]) -> Result<()> {
        self.out.start(p::GET_BOOL).u32s(vr);
        self.call("fmi2GetBoolean")?;
        self.results()?.bools_into(values)
    }
    fn do_step(&mut self, t: f64, h: f64) -> Result<()> {
        self.time = Some(t);
        self.out.start(p::DO_STEP).f64(t).f64(h);
        self.call("fmi2DoStep")?;
        self.time = Some(t + h);
        Ok(())
    }
    fn save_state(&mut self) -> Result<()> {
        self.out.start(p::SAVE);
        self.call("fmi2GetFMUstate")?;
        self.saved_time = self.time;
        Ok(())
    }
    fn restore_state(&mut self) -> Result<()> {
        self.out.start(p::RESTORE);
        self.call("fmi2SetFMUstate")?;
        self.time = self.saved_time;
        Ok(())
    }
    fn terminate(&mut self) -> Result<()> {
        self.out.start(p::TERMINATE);
        self.call("fmi2Terminate")
    }
    fn calls(&self) -> u64 {
        self.tail.calls
    }
    fn step_time(&self) -> Duration {
        Duration::from_nanos(self.tail.step_nanos)
    }
    fn recent_log(&self) -> Vec<LogLine> {
        // The host's error texts carry the FMU's log lines already; others stay in its stderr.
        Vec::new()
    }
    fn log_counts(&self) -> Option<LogCounts> {
        Some(self.tail.log.clone())
    }
}
