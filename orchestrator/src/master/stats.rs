//! What a run reports about itself.

use serde::Serialize;

/// Statistics of a run.
#[derive(Debug, Clone, Default, Serialize)]
pub struct Statistics {
    /// Macro steps taken.
    pub steps: u64,
    /// Iterations per step: mean (iterative scheme; 1 otherwise).
    pub iterations_mean: f64,
    /// Iterations per step: maximum.
    pub iterations_max: usize,
    /// Total iterations (do_step rounds).
    pub iterations_total: u64,
    /// Steps that did not converge.
    pub not_converged: u64,
    /// Largest final residual norm seen in a non-converged step.
    pub worst_residual: f64,
    /// Start time (s) of the first step that did not converge.
    pub first_not_converged: Option<f64>,
    /// Start time (s) of the trailing run of non-converged steps: None while the latest step
    /// converged. When a run stops, the results before this time come from converged steps
    /// and those after it do not; a caller that keeps the rows of a stopped run can cut there.
    pub unconverged_since: Option<f64>,
    /// The unit that ended the simulation (FMI 2.0 CS §4.2.3), if one did: the run stopped at
    /// the last step every unit completed (docs/cosim.md §3).
    pub ended_by: Option<Terminated>,
    /// Rounds needed to resolve the initial coupling (output reads of every unit).
    pub init_rounds: usize,
    /// Largest final residual ‖x̃ − x‖₂ of a unit's input block after initialization.
    pub init_residual: f64,
    /// Whether the initial coupling converged (true when there was none to resolve).
    pub init_converged: bool,
    /// Whether units stepped in parallel threads.
    pub parallel: bool,
    /// Gauss–Seidel order used (instance names).
    pub order: Vec<String>,
    /// Per unit: name, FMI calls, seconds inside do_step.
    pub units: Vec<UnitStatistics>,
    /// Wall time of the run, s.
    pub wall_time: f64,
    /// Where the master's own time went (wall time, s).
    pub timing: Timing,
}

/// Wall time of the master's own parts of the steps, s: what a profile of a run splits the time
/// outside the units' `do_step` into.
#[derive(Debug, Clone, Default, Serialize)]
pub struct Timing {
    /// Acceleration updates (`Acceleration::next` and `end_window`).
    pub acceleration: f64,
    /// Setting inputs and their derivatives, reading outputs and their finiteness check.
    pub exchange: f64,
    /// The part of `exchange` inside the units' own set and get calls (for an FMU, the time
    /// in its `fmi2Set*`, `fmi2SetRealInputDerivatives` and `fmi2Get*`).
    pub exchange_calls: f64,
    /// Saving and restoring unit states (iterative scheme).
    pub state: f64,
}

/// Per-unit statistics.
#[derive(Debug, Clone, Serialize)]
pub struct UnitStatistics {
    /// Instance name.
    pub name: String,
    /// FMI calls.
    pub calls: u64,
    /// Seconds spent in do_step.
    pub step_seconds: f64,
    /// The unit's log messages.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub log: Option<crate::fmi::LogCounts>,
}

/// A unit ended the simulation (FMI 2.0 CS §4.2.3): its fmi2DoStep returned fmi2Discard and
/// fmi2GetBooleanStatus(fmi2Terminated) reported true — or, with `master.on_discard = "end"`,
/// it returned fmi2Discard without that. [`super::Slave::do_step`] returns it as its error
/// (for the second case the master makes it from the Discard); the master then ends the run
/// cleanly instead of failing.
#[derive(Debug, Clone, PartialEq, Serialize, thiserror::Error)]
#[error("{}", self.describe())]
pub struct Terminated {
    /// Instance name.
    pub instance: String,
    /// The time it reached (fmi2GetRealStatus(fmi2LastSuccessfulTime)), s.
    pub time: f64,
    /// How it said so.
    pub signal: EndSignal,
}

/// How a unit ended the simulation.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub enum EndSignal {
    /// fmi2Discard with fmi2Terminated true: the FMU's own end (FMI 2.0 CS §4.2.3).
    #[serde(rename = "fmi2Terminated")]
    Terminated,
    /// fmi2Discard alone, taken as the end by `master.on_discard = "end"`.
    #[serde(rename = "fmi2Discard")]
    Discard,
}

impl Terminated {
    fn describe(&self) -> String {
        let t = crate::fmu::time_label(self.time);
        match self.signal {
            EndSignal::Terminated => {
                format!(
                    "{} ended the simulation at t = {t} s (fmi2Terminated)",
                    self.instance
                )
            }
            EndSignal::Discard => format!(
                "{} discarded the step from t = {t} s (fmi2Discard from fmi2DoStep), which \
                 master.on_discard = \"end\" takes as the end of the run",
                self.instance
            ),
        }
    }
}
