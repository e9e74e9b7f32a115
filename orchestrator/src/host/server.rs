//! The `cosim-host` side: opens one FMU, instantiates it and serves the master's requests on
//! its pipes until the master closes them. Whatever the FMU does to this process (a segfault,
//! abort(), an endless loop) ends here; the master sees the pipe close or the call time out.

use std::fs::File;
use std::io::{BufReader, BufWriter};
use std::os::fd::FromRawFd;
use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::{Context, Result, anyhow, bail};

use super::protocol::{self as p, In, Out, Tail};
use crate::fmi::Fmi2Status;
use crate::fmu::{Fmu, Instance, OpenOptions};
use crate::master::Slave;

/// Runs the host on its standard input and output; the exit status is 0 when the master closed
/// the pipe, 1 when the pipe broke or the FMU could not be opened.
pub fn main() -> ExitCode {
    match serve() {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("cosim-host: {e:#}");
            ExitCode::FAILURE
        }
    }
}

/// Takes the protocol's pipes off file descriptors 0 and 1 and points those at /dev/null and
/// stderr: an FMU that prints to stdout would otherwise write into the protocol.
fn protocol_pipes() -> Result<(File, File)> {
    // SAFETY: plain descriptor calls on this process's own standard descriptors; the new
    // descriptors are owned by the Files made from them and nothing else.
    unsafe {
        let input = libc::dup(0);
        let output = libc::dup(1);
        if input < 0 || output < 0 {
            bail!("dup: {}", std::io::Error::last_os_error());
        }
        let null = libc::open(c"/dev/null".as_ptr(), libc::O_RDONLY);
        if null < 0 || libc::dup2(null, 0) < 0 || libc::dup2(2, 1) < 0 {
            bail!("dup2: {}", std::io::Error::last_os_error());
        }
        libc::close(null);
        Ok((File::from_raw_fd(input), File::from_raw_fd(output)))
    }
}

fn serve() -> Result<()> {
    // Killed with the master, whichever way the master ends (the pipes closing would end a
    // host waiting for a request, but not one stuck in an FMU call).
    // SAFETY: prctl with integer arguments only.
    unsafe { libc::prctl(libc::PR_SET_PDEATHSIG, libc::SIGKILL) };
    // The master stops on SIGINT at a step boundary and then closes the pipes; a Ctrl-C that
    // reached this process too must not kill the FMU in the middle of that step.
    // SAFETY: setting a disposition to SIG_IGN.
    unsafe { libc::signal(libc::SIGINT, libc::SIG_IGN) };
    let (input, output) = protocol_pipes()?;
    let mut r = BufReader::new(input);
    let mut w = BufWriter::new(output);
    let mut buf = Vec::new();
    let mut out = Out::default();
    if !p::receive(&mut r, &mut buf)? {
        return Ok(());
    }
    let mut inst = match open(&buf) {
        Ok(i) => {
            out.start(0).tail(&Tail::default()).send(&mut w)?;
            i
        }
        Err(e) => {
            out.start(1)
                .tail(&Tail::default())
                .str(&format!("{e:#}"))
                .send(&mut w)?;
            return Ok(());
        }
    };
    while p::receive(&mut r, &mut buf).context("reading a request")? {
        let mut inn = In::new(&buf);
        // The results follow the counters; they are written into `res` first.
        let mut res = Out::default();
        res.0.clear();
        let outcome = serve_one(&mut inst, &mut inn, &mut res);
        let tail = Tail {
            calls: Slave::calls(&inst),
            step_nanos: u64::try_from(Slave::step_time(&inst).as_nanos()).unwrap_or(u64::MAX),
            log: Slave::log_counts(&inst).unwrap_or_default(),
        };
        match outcome {
            Ok(()) => {
                out.start(0).tail(&tail);
                out.0.extend_from_slice(&res.0);
            }
            // The errors the master acts on, rather than reports, keep their kind across the
            // pipe: an FMU that ends the simulation, and the status of a failed call.
            Err(e) => {
                if let Some(end) = e.downcast_ref::<crate::master::Terminated>() {
                    out.start(p::END)
                        .tail(&tail)
                        .f64(end.time)
                        .u8(p::end_code(end.signal));
                } else if let Some(f) = e.downcast_ref::<crate::fmu::FmuError>() {
                    out.start(p::STATUS)
                        .tail(&tail)
                        .u8(p::status_code(f.status))
                        .str(f.call)
                        .str(&format!("{e:#}"));
                } else {
                    out.start(1).tail(&tail).str(&format!("{e:#}"));
                }
            }
        }
        out.send(&mut w).context("writing a response")?;
    }
    Ok(())
}

fn open(frame: &[u8]) -> Result<Instance> {
    let mut i = In::new(frame);
    if i.u8()? != p::OPEN {
        bail!("the first request must open the FMU");
    }
    let path = PathBuf::from(i.str()?);
    let name = i.str()?;
    let echo = match i.u8()? {
        0 => None,
        1 => Some(Fmi2Status::Ok),
        2 => Some(Fmi2Status::Warning),
        _ => Some(Fmi2Status::Error),
    };
    let no_auto_python = i.u8()? != 0;
    let n = i.u64()?;
    let mut preload = Vec::new();
    for _ in 0..n {
        preload.push(PathBuf::from(i.str()?));
    }
    let fmu = Fmu::open(
        &path,
        &OpenOptions {
            preload,
            no_auto_python,
            echo,
        },
    )?;
    fmu.instantiate(&name)
}

fn serve_one(inst: &mut Instance, i: &mut In<'_>, res: &mut Out) -> Result<()> {
    match i.u8()? {
        p::SETUP => {
            let start = i.f64()?;
            let has_stop = i.u8()? != 0;
            let stop = i.f64()?;
            Slave::setup(inst, start, has_stop.then_some(stop))
        }
        p::EXIT_INIT => Slave::exit_initialization(inst),
        p::SET_REAL => Slave::set_real(inst, &i.u32s()?, &i.f64s()?),
        p::GET_REAL => {
            let vr = i.u32s()?;
            let mut v = vec![0.0; vr.len()];
            Slave::get_real(inst, &vr, &mut v)?;
            res.f64s(&v);
            Ok(())
        }
        p::SET_DER => Slave::set_real_input_derivatives(inst, &i.u32s()?, &i.f64s()?),
        p::SET_INT => Slave::set_integer(inst, &i.u32s()?, &i.i32s()?),
        p::GET_INT => {
            let vr = i.u32s()?;
            let mut v = vec![0; vr.len()];
            Slave::get_integer(inst, &vr, &mut v)?;
            res.i32s(&v);
            Ok(())
        }
        p::SET_BOOL => Slave::set_boolean(inst, &i.u32s()?, &i.bools()?),
        p::GET_BOOL => {
            let vr = i.u32s()?;
            let mut v = vec![false; vr.len()];
            Slave::get_boolean(inst, &vr, &mut v)?;
            res.bools(&v);
            Ok(())
        }
        p::SET_STRING => {
            let vr = i.u32s()?;
            let n = i.u64()?;
            let mut v = Vec::new();
            for _ in 0..n {
                v.push(i.str()?);
            }
            let refs: Vec<&str> = v.iter().map(String::as_str).collect();
            inst.set_string(&vr, &refs)
        }
        p::DO_STEP => {
            let t = i.f64()?;
            let h = i.f64()?;
            Slave::do_step(inst, t, h)
        }
        p::SAVE => Slave::save_state(inst),
        p::RESTORE => Slave::restore_state(inst),
        p::TERMINATE => Slave::terminate(inst),
        op => Err(anyhow!("unknown request {op}")),
    }
}
