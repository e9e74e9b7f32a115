//! `master.call_timeout` for FMUs in the master's own process (docs/cosim.md §4.1).
//!
//! A call into an in-process FMU cannot be abandoned: the thread that made it is inside the
//! FMU's code and stays there. What can be done is to stop the run around it. Each instance
//! carries a [`Watch`] that records the FMI call it is in and since when; a watchdog thread
//! ([`Watches::watch`]) looks at them a few times per timeout, and when a call has run longer
//! than the timeout it hands the overdue call to the run ([`crate::run::run`]), which keeps
//! the rows recorded so far under the CSV's final name, writes the sidecar with the error,
//! removes the lock and the unpacked FMUs, prints the error and ends the process with
//! `_exit(1)` — not `exit`, whose atexit handlers and library destructors could wait on the
//! very FMU that hangs.
//!
//! With `master.isolation = "process"` the timeout is applied by the host client instead, which
//! kills the child and lets the run go on to its ordinary end ([`crate::host`]).

use std::sync::{Arc, Mutex, MutexGuard};
use std::time::{Duration, Instant};

/// The FMI call an instance is in.
#[derive(Debug, Clone, Copy)]
struct Call {
    name: &'static str,
    since: Instant,
    /// The instance's simulation time at the call (the step's start for fmi2DoStep).
    time: Option<f64>,
}

/// What one instance is doing, shared between the thread that calls the FMU and the watchdog.
#[derive(Debug)]
pub struct Watch {
    instance: String,
    call: Mutex<Option<Call>>,
}

impl Watch {
    /// A watch for the instance `instance`.
    pub fn new(instance: &str) -> Arc<Watch> {
        Arc::new(Watch {
            instance: instance.to_string(),
            call: Mutex::new(None),
        })
    }

    fn slot(&self) -> MutexGuard<'_, Option<Call>> {
        // A poisoned lock only means a panic elsewhere while it was held; the slot is a plain
        // value, still meaningful.
        self.call.lock().unwrap_or_else(|e| e.into_inner())
    }

    /// Marks the start of the FMI call `name` at simulation time `time`.
    pub fn enter(&self, name: &'static str, time: Option<f64>) {
        *self.slot() = Some(Call {
            name,
            since: Instant::now(),
            time,
        });
    }

    /// Marks the end of the call.
    pub fn leave(&self) {
        *self.slot() = None;
    }
}

/// A call that has not returned within the timeout.
#[derive(Debug, Clone, thiserror::Error)]
#[error(
    "FMU '{instance}' did not return from {call} within the call timeout of {} s{} (the FMU runs \
     in the master's process, so the call could not be abandoned and the run was ended around it; \
     with master.isolation = \"process\" the FMU's host process is killed and the run ends as after \
     any failed call)",
    .timeout.as_secs_f64(),
    .time.map(|t| format!(" at t = {} s", crate::fmu::time_label(t))).unwrap_or_default()
)]
pub struct Overdue {
    /// The instance.
    pub instance: String,
    /// The FMI function.
    pub call: &'static str,
    /// The instance's simulation time at the call.
    pub time: Option<f64>,
    /// The timeout.
    pub timeout: Duration,
}

/// The watches of one run and its timeout.
#[derive(Debug)]
pub struct Watches {
    timeout: Duration,
    list: Mutex<Vec<Arc<Watch>>>,
}

impl Watches {
    /// No watches yet; calls may take up to `timeout`.
    pub fn new(timeout: Duration) -> Watches {
        Watches {
            timeout,
            list: Mutex::new(Vec::new()),
        }
    }

    /// A new watch for `instance`, looked at by [`Watches::overdue`].
    pub fn add(&self, instance: &str) -> Arc<Watch> {
        let w = Watch::new(instance);
        self.list
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .push(w.clone());
        w
    }

    /// The first call running for longer than the timeout, if any.
    pub fn overdue(&self) -> Option<Overdue> {
        let list = self.list.lock().unwrap_or_else(|e| e.into_inner());
        list.iter().find_map(|w| {
            let c = (*w.slot())?;
            (c.since.elapsed() > self.timeout).then(|| Overdue {
                instance: w.instance.clone(),
                call: c.name,
                time: c.time,
                timeout: self.timeout,
            })
        })
    }

    /// Looks at the watches until `stop` yields (or its sender is dropped), and calls
    /// `on_overdue` with the first overdue call. Polls ten times per timeout (at most every
    /// 100 ms, at least every 1 ms), so an overdue call is noticed within a tenth of the timeout.
    pub fn watch(&self, stop: &std::sync::mpsc::Receiver<()>, on_overdue: impl FnOnce(Overdue)) {
        let poll = (self.timeout / 10).clamp(Duration::from_millis(1), Duration::from_millis(100));
        loop {
            match stop.recv_timeout(poll) {
                Err(std::sync::mpsc::RecvTimeoutError::Timeout) => {}
                _ => return,
            }
            if let Some(o) = self.overdue() {
                on_overdue(o);
                return;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_call_is_overdue_only_while_it_runs_past_the_timeout() {
        let ws = Watches::new(Duration::from_millis(20));
        let w = ws.add("g");
        assert!(ws.overdue().is_none());
        w.enter("fmi2DoStep", Some(0.4));
        assert!(ws.overdue().is_none(), "a call that has just started");
        std::thread::sleep(Duration::from_millis(30));
        let o = ws.overdue().expect("overdue after the timeout");
        assert_eq!(
            (o.instance.as_str(), o.call, o.time),
            ("g", "fmi2DoStep", Some(0.4))
        );
        assert!(
            o.to_string().starts_with(
                "FMU 'g' did not return from fmi2DoStep within the call timeout of 0.02 s at t = 0.4 s"
            ),
            "{o}"
        );
        w.leave();
        assert!(ws.overdue().is_none(), "a call that has returned");
    }

    #[test]
    fn the_watchdog_ends_when_told_and_reports_an_overdue_call() {
        let ws = Watches::new(Duration::from_millis(10));
        let (tx, rx) = std::sync::mpsc::channel();
        drop(tx);
        let mut seen = None;
        ws.watch(&rx, |o| seen = Some(o));
        assert!(seen.is_none(), "stopped before any call");
        let w = ws.add("g");
        w.enter("fmi2GetReal", None);
        let (_tx, rx) = std::sync::mpsc::channel::<()>();
        ws.watch(&rx, |o| seen = Some(o));
        assert_eq!(seen.map(|o| o.call), Some("fmi2GetReal"));
    }
}
