//! The settings of a run and their checks, and the step count they give.

use serde::{Deserialize, Serialize};

/// The coupling scheme.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Algorithm {
    /// Every unit steps from the values exchanged at tₙ (parallel threads when worthwhile).
    Jacobi,
    /// Units step one after another, each using its predecessors' new outputs.
    GaussSeidel,
    /// Jacobi steps repeated from saved states until the coupling inputs converge.
    Iterative,
}

/// How inputs vary over a macro step.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum InputMode {
    /// Held constant (zero-order hold).
    Constant,
    /// Linear (first-order hold) through fmi2SetRealInputDerivatives.
    Linear,
}

/// Acceleration of the iterative scheme.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum AccelerationKind {
    /// Plain fixed-point iteration.
    None,
    /// Constant under-relaxation by `relaxation`.
    Constant,
    /// Aitken's dynamic relaxation starting from `relaxation`.
    Aitken,
    /// Interface quasi-Newton (least squares), preCICE's IQN-ILS.
    IqnIls,
}

/// The first iterate of a macro step's coupling inputs (the iterative scheme's predictor).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Predictor {
    /// The values accepted at the step's start (zero-order extrapolation).
    Constant,
    /// Extrapolated linearly from the last two accepted steps (first order); Integer and
    /// Boolean connections, and the first step, keep the accepted values.
    Linear,
}

/// Settings of the iterative scheme.
#[derive(Debug, Clone, Serialize)]
pub struct IterationSettings {
    /// Most iterations per macro step.
    pub max: usize,
    /// Absolute part a of the limit ‖r‖₂ ≤ a + ρ‖x̃‖₂ on each unit's input block (None: 0).
    pub tolerance: Option<f64>,
    /// Relative part ρ of that limit (None: 0).
    pub relative_tolerance: Option<f64>,
    /// Acceleration method.
    pub acceleration: AccelerationKind,
    /// Relaxation factor ω (constant) or initial factor (Aitken, IQN-ILS).
    pub relaxation: f64,
    /// Past windows reused by IQN-ILS.
    pub reuse: usize,
    /// Most secant columns IQN-ILS keeps over the reused windows (the oldest go first).
    pub columns: usize,
    /// IQN-ILS QR2 filter: a secant column with less than this fraction of its norm orthogonal
    /// to the newer ones is dropped.
    pub filter: f64,
    /// First iterate of each macro step.
    pub predictor: Predictor,
    /// The units whose input connections the acceleration works on; the connections into the
    /// others take the plain fixed-point update x = x̃ (a block that settles in one sweep then
    /// costs the acceleration nothing). None: every unit. The initial coupling accelerates all.
    pub accelerate: Option<Vec<usize>>,
    /// A step that does not converge is an error (else a warning).
    pub fail_on_divergence: bool,
    /// Serial (Gauss–Seidel) sweeps inside the iteration instead of parallel (Jacobi) ones,
    /// as preCICE's serial-implicit coupling: acceleration then acts on the feedback
    /// connections only.
    pub serial: bool,
}

impl Default for IterationSettings {
    fn default() -> Self {
        IterationSettings {
            max: 50,
            tolerance: None,
            relative_tolerance: Some(1e-10),
            acceleration: AccelerationKind::IqnIls,
            relaxation: 0.5,
            reuse: 8,
            columns: 100,
            filter: 1e-3,
            predictor: Predictor::Constant,
            accelerate: None,
            fail_on_divergence: false,
            serial: false,
        }
    }
}

/// Settings of the initial-coupling resolution: the fixed-point problem x = G(x) on the stacked
/// coupling-input vector, G(x) = the connected outputs (mapped through the connections) after
/// setting the inputs x in initialization mode.
#[derive(Debug, Clone, Serialize)]
pub struct InitializationSettings {
    /// Acceleration of the rounds (default IQN-ILS).
    pub acceleration: AccelerationKind,
    /// ω of `constant`; first factor of Aitken and IQN-ILS (default 1: the first accelerated
    /// round is a plain one, so chains of direct feed-through resolve in as many rounds as
    /// without acceleration).
    pub relaxation: f64,
    /// Most rounds beyond one per unit plus one (default 100).
    pub max: usize,
    /// Absolute part a of the limit ‖r‖₂ ≤ a + ρ‖x̃‖₂ on each unit's input block (None: 0).
    pub tolerance: Option<f64>,
    /// Relative part ρ of that limit (None: 0).
    pub relative_tolerance: Option<f64>,
    /// IQN-ILS QR2 filter: a secant column whose part orthogonal to the newer ones is below this
    /// fraction of its norm is dropped (default 1e-6: finer than the 1e-3 of the time steps, so
    /// that an affine coupling is solved within the Krylov bound of one round per dimension of
    /// its residual space; a filter is still needed, since once the residual is near rounding
    /// the newest columns are nearly dependent and the least squares would blow up).
    pub filter: f64,
    /// Not settling is an error (else a warning and the iterate with the smallest residual).
    pub fail_on_divergence: bool,
}

impl Default for InitializationSettings {
    fn default() -> Self {
        InitializationSettings {
            acceleration: AccelerationKind::IqnIls,
            relaxation: 1.0,
            max: 100,
            tolerance: None,
            relative_tolerance: Some(1e-10),
            filter: 1e-6,
            fail_on_divergence: false,
        }
    }
}

/// What a `fmi2Discard` from fmi2DoStep without fmi2Terminated does (`master.on_discard`).
/// FMI 2.0 CS §4.2.3 leaves it to the master: the FMU could not complete the step, and a
/// fixed-step master cannot retry it with a smaller one.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum OnDiscard {
    /// The run stops with an error (exit status 1), as FMPy does.
    #[default]
    Error,
    /// The run ends cleanly at the step's start (exit status 0): every row up to the last
    /// completed step, the reason in the summary and the sidecar (`statistics.ended_by` with
    /// `"signal": "fmi2Discard"`), as for an FMU that terminates.
    End,
}

/// Settings of a run.
#[derive(Debug, Clone, Serialize)]
pub struct Settings {
    /// Scheme.
    pub algorithm: Algorithm,
    /// Start time, s.
    pub start: f64,
    /// Stop time, s.
    pub stop: f64,
    /// Macro step h, s.
    pub step: f64,
    /// Input hold.
    pub inputs: InputMode,
    /// Gauss–Seidel order (unit indices); None: topological order.
    pub order: Option<Vec<usize>>,
    /// Iterative-scheme settings.
    pub iteration: IterationSettings,
    /// Initial-coupling settings.
    pub initialization: InitializationSettings,
    /// 1 forces sequential stepping; None lets the master decide.
    pub threads: Option<usize>,
    /// What a step discarded without fmi2Terminated does.
    pub on_discard: OnDiscard,
}

/// Most macro steps of one run: beyond this a run is almost surely a mistyped step or stop
/// (1e9 steps of the two-mass oscillators, about 2 µs each, take over half an hour and their
/// CSV tens of GB), and step counts stay far from where f64 times and u64 counts lose meaning.
pub const MAX_STEPS: u64 = 1_000_000_000;

/// A non-converged step whose residual on some block exceeds this many times its limit
/// a + ρ‖x̃‖ has diverged rather than fallen short: the run stops (docs/cosim.md §2).
pub const DIVERGENCE_FACTOR: f64 = 1e6;

/// `x` for a message: in exponent form when plain digits would be long.
fn short(x: f64) -> String {
    if x != 0.0 && !(1e-4..1e6).contains(&x.abs()) {
        format!("{x:e}")
    } else {
        format!("{x}")
    }
}

/// The spacing of f64 values at |x|.
fn ulp(x: f64) -> f64 {
    let x = x.abs();
    f64::from_bits(x.to_bits() + 1) - x
}

impl Settings {
    /// Checks every numeric setting and the accelerated units' list; the error names the JSON
    /// field (`master.…`) and what is wrong with it.
    pub fn validate(&self) -> std::result::Result<(), (&'static str, String)> {
        // Whatever the algorithm: the initial coupling takes its `max` from an iteration block.
        if self.iteration.max == 0 {
            return Err(("master.iteration.max", "must be at least 1".into()));
        }
        let (start, stop, h) = (self.start, self.stop, self.step);
        if !(h > 0.0 && h.is_finite()) {
            return Err((
                "master.step",
                format!("must be positive and finite, got {h}"),
            ));
        }
        if !start.is_finite() {
            return Err(("master.start", format!("must be finite, got {start}")));
        }
        if !stop.is_finite() {
            return Err(("master.stop", format!("must be finite, got {stop}")));
        }
        if stop < start {
            return Err((
                "master.stop",
                format!("stop {stop} is before start {start}"),
            ));
        }
        let n = step_count(start, stop, h);
        if n > MAX_STEPS {
            return Err((
                "master.step",
                format!(
                    "{:e} steps of {} s from {} s to {} s is more than the limit of \
                     {MAX_STEPS:e} steps; use a step of at least {:e} s or a shorter run",
                    (stop - start) / h,
                    short(h),
                    short(start),
                    short(stop),
                    (stop - start) / MAX_STEPS as f64
                ),
            ));
        }
        // Every step must last h to 1e-6: coarser f64 spacing near the largest time gives
        // steps of 0 or 2h (start = 1e20 with h = 1e-3 gives one time for every row).
        let t_max = start.abs().max((start + n as f64 * h).abs());
        if ulp(t_max) > 1e-6 * h {
            return Err((
                "master.step",
                format!(
                    "times near {t_max:e} s are {:e} s apart as f64, too coarse for a step of \
                     {h:e} s (at most 1e-6 of the step); use a larger step or a start time \
                     nearer 0",
                    ulp(t_max)
                ),
            ));
        }
        let non_negative = |field: &'static str, v: Option<f64>| match v {
            Some(v) if !(v.is_finite() && v >= 0.0) => {
                Err((field, format!("must be finite and at least 0, got {v}")))
            }
            _ => Ok(()),
        };
        let positive = |field: &'static str, v: f64| {
            if v.is_finite() && v > 0.0 {
                Ok(())
            } else {
                Err((field, format!("must be positive and finite, got {v}")))
            }
        };
        let (it, init) = (&self.iteration, &self.initialization);
        non_negative("master.iteration.tolerance", it.tolerance)?;
        non_negative("master.iteration.relative_tolerance", it.relative_tolerance)?;
        non_negative("master.initialization.tolerance", init.tolerance)?;
        non_negative(
            "master.initialization.relative_tolerance",
            init.relative_tolerance,
        )?;
        positive("master.iteration.relaxation", it.relaxation)?;
        positive("master.initialization.relaxation", init.relaxation)?;
        for (field, f) in [
            ("master.initialization.filter", init.filter),
            ("master.iteration.filter", it.filter),
        ] {
            if !(0.0..1.0).contains(&f) {
                return Err((field, format!("must be at least 0 and below 1, got {f}")));
            }
        }
        if it.columns == 0 {
            return Err(("master.iteration.columns", "must be at least 1".into()));
        }
        if let Some(a) = &it.accelerate {
            if a.is_empty() {
                return Err((
                    "master.iteration.accelerate",
                    "lists no instance; to accelerate nothing use \"acceleration\": \"none\""
                        .into(),
                ));
            }
            if let Some((_, &u)) = a.iter().enumerate().find(|(k, u)| a[..*k].contains(u)) {
                return Err((
                    "master.iteration.accelerate",
                    format!("lists unit {u} twice"),
                ));
            }
        }
        Ok(())
    }
}

/// Number of macro steps from start to stop: the nearest integer when (stop−start)/h is one
/// within 1e-9 relative, else rounded up (the run then ends just past stop).
pub fn step_count(start: f64, stop: f64, h: f64) -> u64 {
    let r = (stop - start) / h;
    let n = r.round();
    if (r - n).abs() <= 1e-9 * r.abs().max(1.0) {
        n.max(0.0) as u64
    } else {
        r.ceil().max(0.0) as u64
    }
}
