//! SIGINT and SIGTERM for `cosim run`: the first one only sets a flag, which the run loop
//! checks at each step boundary ([`crate::run::run`]), so that the rows recorded so far, the
//! sidecar and the renames happen as for any failed run instead of the process dying mid-row
//! with its `.part` file, lock and temporary folders left behind. The handler is installed with
//! `SA_RESETHAND`: a second signal of the same kind takes its default action and ends a run
//! stuck inside an FMU call at once.
//!
//! A library caller (a sweep) that does not call [`install`] keeps the default dispositions:
//! the flag is never set, so its runs never stop this way.

use std::sync::atomic::{AtomicI32, Ordering};

/// The first signal received (0: none).
static PENDING: AtomicI32 = AtomicI32::new(0);

extern "C" fn on_signal(sig: libc::c_int) {
    // Only an atomic store: anything else (allocation, locks, stdio) is not async-signal-safe.
    let _ = PENDING.compare_exchange(0, sig, Ordering::SeqCst, Ordering::SeqCst);
}

/// Installs the handler for SIGINT and SIGTERM (idempotent).
pub fn install() -> std::io::Result<()> {
    for sig in [libc::SIGINT, libc::SIGTERM] {
        // SAFETY: a zeroed sigaction is valid (empty mask, no flags); the handler only does an
        // atomic store, which is async-signal-safe.
        let r = unsafe {
            let mut act: libc::sigaction = std::mem::zeroed();
            act.sa_sigaction = on_signal as extern "C" fn(libc::c_int) as libc::sighandler_t;
            // SA_RESTART: a write interrupted by the signal resumes instead of failing with
            // EINTR, so the signal never turns into an I/O error of the CSV.
            act.sa_flags = libc::SA_RESTART | libc::SA_RESETHAND;
            libc::sigemptyset(&mut act.sa_mask);
            libc::sigaction(sig, &act, std::ptr::null_mut())
        };
        if r != 0 {
            return Err(std::io::Error::last_os_error());
        }
    }
    Ok(())
}

/// The signal received since [`install`], if any.
pub fn pending() -> Option<i32> {
    match PENDING.load(Ordering::SeqCst) {
        0 => None,
        s => Some(s),
    }
}

/// A run stopped at a step boundary because of a signal.
#[derive(Debug, thiserror::Error)]
#[error("interrupted by signal {signal} at t = {} s", crate::fmu::time_label(*.time))]
pub struct Interrupted {
    /// The signal number (2 SIGINT, 15 SIGTERM).
    pub signal: i32,
    /// The time of the last row recorded, s.
    pub time: f64,
}

impl Interrupted {
    /// The exit status a shell gives a process ended by this signal: 128 + its number.
    pub fn exit_status(&self) -> u8 {
        u8::try_from(128 + self.signal).unwrap_or(u8::MAX)
    }
}
