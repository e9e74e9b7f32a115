//! Process isolation (`master.isolation = "process"`, docs/cosim.md §4.1): each FMU instance
//! runs in a child process `cosim-host` (src/bin/cosim-host.rs) and the master drives it through
//! a [`Slave`](crate::master::Slave) that speaks a small pipe protocol ([`protocol`]). A
//! segfault, abort() or endless loop in the FMU then ends or stalls the child, not the master:
//! the call that was running becomes an error, and `master.call_timeout` bounds how long a call
//! may take before its child is killed.

mod client;
pub mod protocol;
pub mod server;

use std::path::PathBuf;
use std::time::Duration;

use anyhow::{Result, bail};
use serde::{Deserialize, Serialize};

pub use client::Isolated;

/// An FMI status other than OK or Warning returned by an FMU in its host process, as the
/// master sees it: the call and the message made there (with the FMU's log). In-process calls
/// give [`crate::fmu::FmuError`]; both say what [`crate::fmu::is_discarded_step`] asks.
#[derive(Debug, thiserror::Error)]
#[error("{message}")]
pub struct RemoteStatus {
    /// The status.
    pub status: crate::fmi::Fmi2Status,
    /// The FMI function.
    pub call: String,
    /// The message of the host, as an in-process call would have said it.
    pub message: String,
}

use crate::master::Master;
use crate::system::System;
use crate::watchdog::Watches;

/// Where the FMUs run.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Isolation {
    /// In the master's process (fastest; a crashing FMU ends the run without its sidecar).
    #[default]
    None,
    /// Each instance in its own `cosim-host` process.
    Process,
}

/// The `cosim-host` program: `$COSIM_HOST` if set, else the one beside the running executable
/// (or beside its folder, for test binaries in target/*/deps).
pub fn host_executable() -> Result<PathBuf> {
    if let Some(p) = std::env::var_os("COSIM_HOST") {
        return Ok(p.into());
    }
    let exe = std::env::current_exe()?;
    let mut dir = exe.parent();
    for _ in 0..2 {
        if let Some(d) = dir {
            let candidate = d.join("cosim-host");
            if candidate.is_file() {
                return Ok(candidate);
            }
            dir = d.parent();
        }
    }
    bail!(
        "master.isolation = \"process\" needs the cosim-host program beside {} (build it with \
         `cargo build --release -p cosim`, or set COSIM_HOST)",
        exe.display()
    )
}

/// `master.call_timeout` checked: positive and finite. With process isolation the host client
/// kills a child whose call overruns it; in process [`crate::run::run`] ends the run around the
/// call ([`crate::watchdog`]).
pub fn call_timeout(system: &System) -> Result<Option<Duration>> {
    let Some(t) = system.spec.master.call_timeout else {
        return Ok(None);
    };
    if !(t.is_finite() && t > 0.0) {
        bail!(
            "{}: master.call_timeout: must be a positive number of seconds, got {t}",
            system.file.display()
        );
    }
    Ok(Some(Duration::from_secs_f64(t)))
}

/// Whether the instances of `system` run in the master's process.
pub fn in_process(system: &System) -> bool {
    system.spec.master.isolation.unwrap_or_default() == Isolation::None
}

/// Instantiates `system` as [`System::instantiate`] does, each instance in its own `cosim-host`
/// process when `master.isolation` is `"process"`.
pub fn instantiate(system: &System) -> Result<Master> {
    instantiate_watched(system, None)
}

/// As [`instantiate`]; in-process instances announce their calls on a watch of `watches` (the
/// in-process `master.call_timeout`).
pub fn instantiate_watched(system: &System, watches: Option<&Watches>) -> Result<Master> {
    let timeout = call_timeout(system)?;
    if in_process(system) {
        let Some(watches) = watches else {
            return system.instantiate();
        };
        return system.instantiate_with(|name, fmu, parameters| {
            let mut inst = crate::system::instantiate_in_process(fmu, name, parameters)?;
            inst.set_watch(watches.add(name));
            Ok(Some(Box::new(inst)))
        });
    }
    let exe = host_executable()?;
    system.instantiate_with(|name, fmu, parameters| {
        let mut host = Isolated::spawn(&exe, name, fmu, timeout)?;
        for p in parameters {
            host.set_parameter(p)?;
        }
        Ok(Some(Box::new(host)))
    })
}
