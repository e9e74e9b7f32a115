//! `cosim`: a domain-free FMI 2.0 Co-Simulation master.
//!
//! - [`archive`]: safe extraction of `.fmu` archives;
//! - [`model_description`]: typed, checked `modelDescription.xml`;
//! - [`fmi`]: the FMI 2.0 C ABI of the importing side (types, function table, callbacks);
//! - [`fmu`]: loading an FMU and driving its instances;
//! - [`host`]: process isolation, each FMU in a `cosim-host` child process;
//! - [`master`]: Jacobi, Gauss–Seidel and iterative coupling over the [`master::Slave`] trait;
//! - [`accel`]: constant, Aitken and IQN-ILS acceleration of the iterative scheme and of the
//!   initial coupling, and block scaling;
//! - [`system`]: the JSON system description and building a master from it;
//! - [`observe`]: what a run hands its recorded rows to: the [`Observer`](observe::Observer)
//!   trait, the time series in memory and the last values;
//! - [`output`]: streaming CSV results and the sidecar JSON (the CSV file observer);
//! - [`run`]: running a loaded system to its stop time, with the CSV file or any observers;
//! - [`ssp`]: SSP 1.0 systems (`.ssp`, `.ssd`) read into the JSON description and written
//!   from it;
//! - [`signals`]: SIGINT/SIGTERM stop `cosim run` at a step boundary, results kept;
//! - [`sweep`]: parameter sweeps of any system, local or as a Slurm array job;
//! - `inprocess` (feature `testing`): an `fmi2` model driven in-process with its FMU's
//!   semantics, to show that the C ABI changes nothing and to debug models without `dlopen`;
//! - `testing` (feature `testing`): in-process reference units and the two-mass closed form,
//!   for tests and benches.
//!
//! The master knows nothing about the models it couples: any FMI 2.0 CS FMU runs.

#![warn(missing_docs)]

pub mod accel;
pub mod archive;
pub mod fmi;
pub mod fmu;
pub mod host;
#[cfg(feature = "testing")]
pub mod inprocess;
pub mod master;
pub mod model_description;
pub mod observe;
pub mod output;
pub mod run;
pub mod signals;
pub mod ssp;
pub mod sweep;
pub mod system;
#[cfg(feature = "testing")]
pub mod testing;
pub mod watchdog;
