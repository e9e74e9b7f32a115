//! Running a loaded [`System`]: initialization, stepping, and handing the recorded rows to
//! observers ([`crate::observe`]): the CSV file and its sidecar for [`run`], any set of them for
//! [`run_observed`].

use std::io::Write as _;
use std::sync::Mutex;
use std::time::Instant;

use anyhow::{Context, Result};
use serde::Serialize;

use crate::master::Statistics;
use crate::observe::{Finish, Observer};
use crate::output::CsvFile;
use crate::system::{ResolvedConnection, System, SystemFile};
use crate::watchdog::{Overdue, Watches};

/// What the sidecar JSON holds.
#[derive(Debug, Serialize)]
pub struct Sidecar<'a> {
    /// The system description file.
    pub system_file: String,
    /// Its content as parsed.
    pub system: &'a SystemFile,
    /// Settings after defaults and overrides.
    pub settings: &'a crate::master::Settings,
    /// Expanded connections.
    pub connections: Vec<ResolvedConnection>,
    /// The resolved initial coupling: the input value set on each connection's target in
    /// initialization mode, in the order of `connections` (empty if initialization failed).
    pub initial_inputs: Vec<f64>,
    /// cosim version and each FMU's generation tool and GUID.
    pub versions: Versions,
    /// Statistics of the run (null only for a run ended inside an FMU call that did not
    /// return within `master.call_timeout`, whose master could not be asked).
    pub statistics: Option<Statistics>,
    /// Warnings.
    pub warnings: Vec<String>,
    /// The error that stopped the run, if any.
    pub error: Option<String>,
    /// CSV rows written.
    pub rows: u64,
}

/// Versions recorded in the sidecar.
#[derive(Debug, Serialize)]
pub struct Versions {
    /// This program.
    pub cosim: &'static str,
    /// Per instance: (name, FMU path, generationTool, guid).
    pub fmus: Vec<(String, String, Option<String>, String)>,
}

/// Result of a finished run.
#[derive(Debug)]
pub struct RunReport {
    /// Statistics.
    pub statistics: Statistics,
    /// Warnings.
    pub warnings: Vec<String>,
    /// Rows recorded (handed to the observers; for [`run`], written to the CSV).
    pub rows: u64,
}

/// Runs `system` to its stop time writing the CSV and the sidecar; `progress` shows a bar on
/// stderr once the run has taken more than a second. On failure every row computed so far is in
/// the CSV and the error is in the sidecar.
///
/// Before anything is written: an output that is an input of the run is refused, the output is
/// locked against other runs ([`OutputLock`](crate::output::OutputLock)) and the previous run's
/// sidecar removed. Both files are written beside their final names and renamed into place at
/// the end, failed or not ([`CsvFile`]).
pub fn run(system: &System, progress: bool) -> Result<RunReport> {
    let csv = CsvFile::new(system)?;
    let timeout = crate::host::call_timeout(system)?.filter(|_| crate::host::in_process(system));
    let (result, report, time) = match timeout {
        None => {
            let mut csv = csv;
            drive(system, progress, &mut [&mut csv], None)?
        }
        Some(timeout) => run_watched(system, progress, csv, timeout)?,
    };
    result.with_context(|| {
        format!(
            "run stopped at t = {time} s; {} rows kept in {}",
            report.rows,
            system.output.display()
        )
    })?;
    Ok(report)
}

/// [`run`] with the in-process `master.call_timeout`: a watchdog thread looks at the FMU calls
/// while the run goes on, and ends the process around a call that overruns the timeout
/// ([`abandon`]). The CSV observer sits behind a lock that the run holds only while it writes a
/// row, so the watchdog can take it while the run is inside the FMU.
fn run_watched(
    system: &System,
    progress: bool,
    csv: CsvFile<'_>,
    timeout: std::time::Duration,
) -> Result<(Result<()>, RunReport, f64)> {
    let csv = Mutex::new(csv);
    let watches = Watches::new(timeout);
    let (stop, stopped) = std::sync::mpsc::channel::<()>();
    std::thread::scope(|s| {
        let (w, c) = (&watches, &csv);
        s.spawn(move || w.watch(&stopped, |overdue| abandon(system, c, overdue)));
        let out = drive(system, progress, &mut [&mut Locked(&csv)], Some(&watches));
        drop(stop);
        out
    })
}

/// The CSV observer behind its lock.
struct Locked<'m, 'a>(&'m Mutex<CsvFile<'a>>);

impl<'a> Locked<'_, 'a> {
    fn get(&self) -> std::sync::MutexGuard<'_, CsvFile<'a>> {
        self.0.lock().unwrap_or_else(|e| e.into_inner())
    }
}

impl Observer for Locked<'_, '_> {
    fn start(&mut self, names: &[String]) -> Result<()> {
        self.get().start(names)
    }
    fn row(&mut self, step: u64, t: f64, values: &[f64]) -> Result<()> {
        self.get().row(step, t, values)
    }
    fn finish(&mut self, end: &Finish<'_>) -> Result<()> {
        self.get().finish(end)
    }
}

/// Ends the run of `system` whose FMU call `overdue` has not returned: the rows and the
/// sidecar kept ([`CsvFile::abandon`]), the unpacked FMUs removed, the error printed as
/// `cosim run` prints any, and the process ended at once with status 1 (`_exit`: the thread
/// inside the FMU cannot be stopped, and `exit` would run destructors that may wait for it).
fn abandon(system: &System, csv: &Mutex<CsvFile<'_>>, overdue: Overdue) -> ! {
    let mut csv = csv.lock().unwrap_or_else(|e| e.into_inner());
    let message = format!(
        "run stopped at t = {} s; {} rows kept in {}: {overdue}",
        overdue
            .time
            .map_or_else(|| "?".into(), crate::fmu::time_label),
        csv.rows(),
        system.output.display()
    );
    let kept = csv.abandon(&message);
    for fmu in &system.fmus {
        let _ = std::fs::remove_dir_all(fmu.unpacked_dir());
    }
    let mut err = std::io::stderr().lock();
    let _ = writeln!(err, "error: {message}");
    if let Err(e) = kept {
        let _ = writeln!(err, "error: {e:#}");
    }
    let _ = err.flush();
    // SAFETY: _exit ends the process without running anything else; no invariant of this
    // program outlives it.
    unsafe { libc::_exit(1) }
}

/// Runs `system` to its stop time handing its recorded rows to `observers` (every
/// `output.every` steps and the last step; see [`crate::observe`]), and nothing else: no file is
/// written unless an observer writes it (give a [`CsvFile`] for what [`run`] writes).
/// `progress` as for [`run`]. Every observer is finished, failed or not, before this returns.
pub fn run_observed(
    system: &System,
    progress: bool,
    observers: &mut [&mut dyn Observer],
) -> Result<RunReport> {
    let (result, report, time) = drive(system, progress, observers, None)?;
    result.with_context(|| format!("run stopped at t = {time} s after {} rows", report.rows))?;
    Ok(report)
}

/// The run of [`run`] and [`run_observed`]: Err if it never started (no observer finished),
/// else the run's own result, its report and the time it reached.
fn drive(
    system: &System,
    progress: bool,
    observers: &mut [&mut dyn Observer],
    watches: Option<&Watches>,
) -> Result<(Result<()>, RunReport, f64)> {
    let mut warnings = system.warnings.clone();
    let names: Vec<String> = system.record.iter().map(|r| r.2.clone()).collect();
    let mut master = crate::host::instantiate_watched(system, watches)?;
    for o in observers.iter_mut() {
        o.start(&names)?;
    }
    warnings.extend(master.warnings().iter().cloned());
    let total = master.step_total();
    let every = system.every.max(1);
    let started = Instant::now();
    let bar = indicatif::ProgressBar::with_draw_target(
        Some(total),
        indicatif::ProgressDrawTarget::hidden(),
    );
    let mut shown = false;
    let mut rows = 0u64;
    // The row observed last, given to the observers whatever `every` if a unit ends the run
    // there.
    let mut last = (0, 0.0, Vec::new());
    let mut recorded = 0;
    let result = master.run(|n, t, values| {
        let interrupted = crate::signals::pending();
        // The last step is kept whatever `every` is: the state the run ended in; so is the
        // step after which a signal stops the run.
        if n.is_multiple_of(every) || n == total || interrupted.is_some() {
            for o in observers.iter_mut() {
                o.row(n, t, values)?;
            }
            rows += 1;
            recorded = n;
        }
        if let Some(signal) = interrupted {
            return Err(crate::signals::Interrupted { signal, time: t }.into());
        }
        last.0 = n;
        last.1 = t;
        last.2.clear();
        last.2.extend_from_slice(values);
        if progress && n % 256 == 0 {
            if !shown && started.elapsed().as_secs_f64() > 1.0 {
                bar.set_draw_target(indicatif::ProgressDrawTarget::stderr());
                if let Ok(style) = indicatif::ProgressStyle::with_template(
                    "{bar:40} {pos}/{len} steps, t = {msg} s, eta {eta}",
                ) {
                    bar.set_style(style);
                }
                shown = true;
            }
            bar.set_position(n);
            bar.set_message(format!("{t:.4}"));
        }
        Ok(())
    });
    bar.finish_and_clear();
    let result = result.and_then(|_| {
        if master.ended_by().is_some() && recorded != last.0 {
            for o in observers.iter_mut() {
                o.row(last.0, last.1, &last.2)?;
            }
            rows += 1;
        }
        master.terminate()
    });
    for w in master.warnings() {
        if !warnings.contains(w) {
            warnings.push(w.clone());
        }
    }
    let statistics = master.statistics();
    let time = master.time();
    let end = Finish {
        statistics: &statistics,
        warnings: &warnings,
        rows,
        time,
        initial_inputs: master.initial_inputs(),
        error: result.as_ref().err(),
    };
    // The run's own error comes first; an observer's failure to finish is the error only of a
    // run that went well.
    let mut finished = Ok(());
    for o in observers.iter_mut() {
        let r = o.finish(&end);
        if finished.is_ok() {
            finished = r;
        }
    }
    let result = result.and(finished);
    Ok((
        result,
        RunReport {
            statistics,
            warnings,
            rows,
        },
        time,
    ))
}
