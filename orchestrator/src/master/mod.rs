//! Master algorithms at a fixed macro step h over any set of [`Slave`]s connected output → input
//! (Real, Integer and Boolean variables): Jacobi, Gauss–Seidel and iterative coupling with
//! acceleration.
//!
//! Time is always t₀ + n·h (never a running sum). Coupling values live in a stacked vector with
//! one entry per connection; `cur` holds the values exchanged at tₙ, `prev` those at tₙ₋₁.
//!
//! One file per coupling scheme, each a [`scheme::Scheme`] (`jacobi.rs`, `gauss_seidel.rs`,
//! `iterative.rs` with its parallel and serial sweeps); what they share is in [`Core`]: the
//! units (`unit.rs`, with the one rule that sets a unit's inputs for a step), the exchange
//! vectors and the statistics. The initial coupling is `init.rs`, the settings and their checks
//! `settings.rs`. The accelerations of the iterative scheme are in [`crate::accel`].

mod gauss_seidel;
mod init;
mod iterative;
mod jacobi;
mod order;
mod scheme;
mod settings;
mod stats;
mod unit;

use std::time::{Duration, Instant};

use anyhow::{Result, anyhow, bail};
use serde::Serialize;

use crate::fmi::LogLine;
pub use order::topological_order;
use scheme::Scheme;
pub use settings::{
    AccelerationKind, Algorithm, DIVERGENCE_FACTOR, InitializationSettings, InputMode,
    IterationSettings, MAX_STEPS, OnDiscard, Predictor, Settings, step_count,
};
pub use stats::{EndSignal, Statistics, Terminated, Timing, UnitStatistics};
use unit::Unit;

/// One co-simulation unit as the master sees it. The FMU-backed implementation is
/// [`crate::fmu::Instance`]; tests use in-process models.
pub trait Slave: Send {
    /// Instance name.
    fn name(&self) -> &str;
    /// Whether the state can be saved and restored (needed by the iterative scheme).
    fn can_get_set_state(&self) -> bool;
    /// Whether first-order input derivatives are honoured.
    fn can_interpolate_inputs(&self) -> bool;
    /// setupExperiment(start, stop) and enterInitializationMode.
    fn setup(&mut self, start: f64, stop: Option<f64>) -> Result<()>;
    /// exitInitializationMode.
    fn exit_initialization(&mut self) -> Result<()>;
    /// Sets Real variables by value reference.
    fn set_real(&mut self, vr: &[u32], values: &[f64]) -> Result<()>;
    /// Reads Real variables by value reference.
    fn get_real(&mut self, vr: &[u32], values: &mut [f64]) -> Result<()>;
    /// Sets first time derivatives of Real inputs (units of the input per second).
    fn set_real_input_derivatives(&mut self, vr: &[u32], der: &[f64]) -> Result<()>;
    /// Sets Integer variables by value reference.
    fn set_integer(&mut self, vr: &[u32], values: &[i32]) -> Result<()> {
        let _ = (vr, values);
        bail!("{}: this unit has no Integer variables", self.name())
    }
    /// Reads Integer variables by value reference.
    fn get_integer(&mut self, vr: &[u32], values: &mut [i32]) -> Result<()> {
        let _ = (vr, values);
        bail!("{}: this unit has no Integer variables", self.name())
    }
    /// Sets Boolean variables by value reference.
    fn set_boolean(&mut self, vr: &[u32], values: &[bool]) -> Result<()> {
        let _ = (vr, values);
        bail!("{}: this unit has no Boolean variables", self.name())
    }
    /// Reads Boolean variables by value reference.
    fn get_boolean(&mut self, vr: &[u32], values: &mut [bool]) -> Result<()> {
        let _ = (vr, values);
        bail!("{}: this unit has no Boolean variables", self.name())
    }
    /// Advances from t over h seconds.
    fn do_step(&mut self, t: f64, h: f64) -> Result<()>;
    /// Saves the state into an internal slot.
    fn save_state(&mut self) -> Result<()>;
    /// Restores the state saved last.
    fn restore_state(&mut self) -> Result<()>;
    /// Ends the simulation.
    fn terminate(&mut self) -> Result<()> {
        Ok(())
    }
    /// FMI calls made so far.
    fn calls(&self) -> u64 {
        0
    }
    /// Wall time spent inside do_step so far.
    fn step_time(&self) -> Duration {
        Duration::ZERO
    }
    /// Recent log lines of the unit, for error reports.
    fn recent_log(&self) -> Vec<LogLine> {
        Vec::new()
    }
    /// How many messages the unit logged (echoed, suppressed, ...), for the sidecar.
    fn log_counts(&self) -> Option<crate::fmi::LogCounts> {
        None
    }
}

/// The FMI base type a connected or recorded variable has. The master holds every value as an
/// f64 (exact for any Integer and for Booleans as 0/1); Integer and Boolean inputs are set
/// piecewise constant (never interpolated, no derivatives), and the iterative scheme's
/// acceleration never hands them a blended value (they take the plain fixed-point update).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash, Serialize)]
pub enum Kind {
    /// fmi2Real.
    #[default]
    Real,
    /// fmi2Integer.
    Integer,
    /// fmi2Boolean.
    Boolean,
}

/// A connection: output `from.1` of unit `from.0` → input `to.1` of unit `to.0`, both of
/// type `kind`.
#[derive(Debug, Clone)]
pub struct Connection {
    /// (unit index, value reference, name) of the source.
    pub from: (usize, u32, String),
    /// (unit index, value reference, name) of the target input.
    pub to: (usize, u32, String),
    /// The variables' base type.
    pub kind: Kind,
}

/// A recorded variable: (unit index, value reference, name, base type).
pub type Record = (usize, u32, String, Kind);

/// The state every scheme works on: the units, the exchanged values, the counters and
/// statistics of the run.
struct Core {
    units: Vec<Unit>,
    conns: Vec<Connection>,
    /// The Integer and Boolean connections.
    discrete: Vec<usize>,
    /// (unit, position in out_val) of each connection's source.
    src: Vec<(usize, usize)>,
    /// `src` as runs: connections `a..a+len` read positions `b..b+len` of unit `key`.
    src_runs: Vec<Run>,
    /// The coupling inputs set last in initialization mode, one per connection.
    init_inputs: Vec<f64>,
    settings: Settings,
    order: Vec<usize>,
    cur: Vec<f64>,
    prev: Vec<f64>,
    record: Vec<(usize, usize)>,
    record_val: Vec<f64>,
    steps: u64,
    n_steps: u64,
    parallel: bool,
    iter_total: u64,
    iter_max: usize,
    stats: Statistics,
    warnings: Vec<String>,
    started: Option<Instant>,
    accel_time: Duration,
    state_time: Duration,
}

impl Core {
    /// The connected outputs as read last, one per connection.
    fn gather(&self, out: &mut [f64]) {
        for r in &self.src_runs {
            out[r.a..r.a + r.len].copy_from_slice(&self.units[r.key].out_val[r.b..r.b + r.len]);
        }
    }

    /// The outputs read after a step become the exchange at tₙ₊₁.
    fn shift_exchange(&mut self) {
        std::mem::swap(&mut self.prev, &mut self.cur);
        let mut cur = std::mem::take(&mut self.cur);
        self.gather(&mut cur);
        self.cur = cur;
    }

    /// Steps every unit from its inputs as set, in parallel threads if so decided.
    fn advance_all(&mut self, t: f64, h: f64) -> Result<()> {
        if self.parallel {
            std::thread::scope(|s| {
                let handles: Vec<_> = self
                    .units
                    .iter_mut()
                    .map(|u| s.spawn(move || u.advance(t, h)))
                    .collect();
                let mut first = Ok(());
                for hd in handles {
                    let r = hd
                        .join()
                        .unwrap_or_else(|_| Err(anyhow!("a stepping thread panicked")));
                    if first.is_ok() && r.is_err() {
                        first = r;
                    }
                }
                first
            })
        } else {
            for u in &mut self.units {
                u.advance(t, h)?;
            }
            Ok(())
        }
    }

    /// Decides once whether [`Core::advance_all`] uses threads.
    fn choose_parallel(&mut self, scheme_may_thread: bool) {
        // Spreading units over threads costs a few µs per step; it only pays when stepping
        // itself costs more, so measure the first steps sequentially and decide once.
        let threads = self.settings.threads.unwrap_or(0);
        if threads == 1 || self.units.len() < 2 || !scheme_may_thread {
            return;
        }
        let total: Duration = self.units.iter().map(|u| u.slave.step_time()).sum();
        let per_step = total.as_secs_f64() / self.steps.max(1) as f64;
        self.parallel = threads > 1 || per_step > 50e-6;
    }

    /// Integer and Boolean connections take the plain fixed-point update `xt`, never an
    /// accelerated blend.
    fn keep_discrete(discrete: &[usize], x: &mut [f64], xt: &[f64]) {
        for &c in discrete {
            x[c] = xt[c];
        }
    }
}

/// A run of index pairs (a + i, b + i), i < len, with one `key` (a unit): wildcard connections
/// give long runs, and a run is copied as a slice, not element by element through an index.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct Run {
    pub(super) key: usize,
    pub(super) a: usize,
    pub(super) b: usize,
    pub(super) len: usize,
}

/// The maximal runs of consecutive (key, a, b) triples, in their order.
pub(super) fn runs(items: impl IntoIterator<Item = (usize, usize, usize)>) -> Vec<Run> {
    let mut out: Vec<Run> = Vec::new();
    for (key, a, b) in items {
        match out.last_mut() {
            Some(r) if r.key == key && r.a + r.len == a && r.b + r.len == b => r.len += 1,
            _ => out.push(Run { key, a, b, len: 1 }),
        }
    }
    out
}

/// Residuals of the units' input blocks.
struct BlockResiduals {
    /// ‖x̃ − x‖₂ ≤ a + ρ‖x̃‖₂ on every block.
    ok: bool,
    /// Largest ‖x̃ − x‖₂ of a block, in the block's units.
    worst: f64,
    /// The unit it belongs to.
    at: Option<usize>,
    /// Largest ‖x̃ − x‖₂ / ‖x̃‖₂ of a block (the residual itself where x̃ = 0): comparable between
    /// blocks of different units.
    relative: f64,
}

/// Residuals ‖x̃ − x‖₂ of blocks of connections, each with the index of the unit that receives
/// it (for the report), against the limit a + ρ‖x̃‖₂ per block; ‖x̃‖₂ of each block is left in
/// `norms` (its length set to the blocks').
fn residuals_over(
    blocks: &[(usize, Vec<usize>)],
    x: &[f64],
    xt: &[f64],
    a: f64,
    rho: f64,
    norms: &mut Vec<f64>,
) -> BlockResiduals {
    let mut res = BlockResiduals {
        ok: true,
        worst: 0.0,
        at: None,
        relative: 0.0,
    };
    norms.clear();
    for (unit, b) in blocks {
        let (r, xn) = block_norms(b, x, xt);
        norms.push(xn);
        // NaN must count as not converged.
        if r > res.worst || r.is_nan() {
            res.worst = r;
            res.at = Some(*unit);
        }
        let rel = if xn > 0.0 { r / xn } else { r };
        if rel > res.relative || rel.is_nan() {
            res.relative = rel;
        }
        if r > a + rho * xn || r.is_nan() {
            res.ok = false;
        }
    }
    res
}

/// ‖x̃ − x‖₂ and ‖x̃‖₂ over the connections `b`: both sums in one pass, two independent
/// chains of additions (each in the order of `b`, so the same bits as two passes) where one pass
/// per sum waited on each addition in turn.
#[inline]
fn block_norms(b: &[usize], x: &[f64], xt: &[f64]) -> (f64, f64) {
    let (mut r, mut n) = (-0.0, -0.0);
    for &c in b {
        let (v, d) = (xt[c], xt[c] - x[c]);
        r += d * d;
        n += v * v;
    }
    (r.sqrt(), n.sqrt())
}

/// The co-simulation master.
pub struct Master {
    core: Core,
    scheme: Box<dyn Scheme>,
}

/// Refuses a unit that cannot do what the scheme of `settings` needs of it.
pub(crate) fn check_capabilities(settings: &Settings, slave: &dyn Slave) -> Result<()> {
    if settings.algorithm == Algorithm::Iterative && !slave.can_get_set_state() {
        bail!(
            "{} does not support fmi2GetFMUstate/fmi2SetFMUstate (canGetAndSetFMUstate=false), which the iterative algorithm needs; use jacobi or gauss-seidel",
            slave.name()
        );
    }
    Ok(())
}

impl Master {
    /// Builds a master over `slaves` with `connections`, recording `record`. Checks the
    /// settings and capabilities.
    pub fn new(
        slaves: Vec<Box<dyn Slave>>,
        connections: Vec<Connection>,
        record: Vec<Record>,
        settings: Settings,
    ) -> Result<Master> {
        settings
            .validate()
            .map_err(|(field, what)| anyhow!("{field}: {what}"))?;
        let n = slaves.len();
        let mut targets = std::collections::HashSet::new();
        for (ci, c) in connections.iter().enumerate() {
            if c.from.0 >= n || c.to.0 >= n {
                bail!("connection {ci} refers to a unit that does not exist");
            }
            if !targets.insert((c.to.0, c.to.1)) {
                bail!(
                    "input {}.{} is the target of more than one connection",
                    slaves[c.to.0].name(),
                    c.to.2
                );
            }
        }
        if let Some((_, _, name, _)) = record.iter().find(|r| r.0 >= n) {
            bail!("recorded variable {name} refers to a missing unit");
        }
        for s in &slaves {
            check_capabilities(&settings, s.as_ref())?;
        }
        if let Some(o) = &settings.order {
            let mut seen = vec![false; n];
            for &i in o {
                if i >= n || seen[i] {
                    bail!("the order lists a unit twice or a unit that does not exist");
                }
                seen[i] = true;
            }
            if o.len() != n {
                bail!("the order must list every instance exactly once");
            }
        }
        if let Some(&u) = settings
            .iteration
            .accelerate
            .iter()
            .flatten()
            .find(|&&u| u >= n)
        {
            bail!("master.iteration.accelerate: unit {u} does not exist ({n} units)");
        }
        Master::assemble(slaves, connections, record, settings)
    }

    /// [`Master::new`] without its checks, for a [`crate::system::System`] whose
    /// `from_spec` has made them (with messages naming the file and the JSON path).
    pub(crate) fn assemble(
        slaves: Vec<Box<dyn Slave>>,
        connections: Vec<Connection>,
        record: Vec<Record>,
        settings: Settings,
    ) -> Result<Master> {
        let mut warnings = Vec::new();
        let mut units: Vec<Unit> = slaves.into_iter().map(Unit::new).collect();
        for u in &mut units {
            u.end_on_discard = settings.on_discard == OnDiscard::End;
        }
        let n = units.len();
        let mut src = Vec::with_capacity(connections.len());
        for (ci, c) in connections.iter().enumerate() {
            let p = units[c.from.0].out_pos(c.from.1, &c.from.2, c.kind)?;
            src.push((c.from.0, p));
            let u = &mut units[c.to.0];
            u.in_vr.push(c.to.1);
            u.in_kind.push(c.kind);
            u.in_conn.push(ci);
            u.in_val.push(0.0);
            u.in_der.push(0.0);
        }
        let rec: Vec<(usize, usize)> = record
            .iter()
            .map(|(u, vr, name, kind)| Ok((*u, units[*u].out_pos(*vr, name, *kind)?)))
            .collect::<Result<_>>()?;
        if settings.inputs == InputMode::Linear {
            for u in &mut units {
                if u.in_vr.is_empty() {
                    continue;
                }
                if u.slave.can_interpolate_inputs() {
                    u.linear = true;
                } else {
                    warnings.push(format!(
                        "{} cannot interpolate inputs (canInterpolateInputs=false): its inputs are held constant",
                        u.slave.name()
                    ));
                }
            }
        }
        for u in &mut units {
            u.finish();
        }
        let order = match &settings.order {
            Some(o) => o.clone(),
            None => {
                let (o, broken) = topological_order(n, &connections);
                let sequential = settings.algorithm == Algorithm::GaussSeidel
                    || (settings.algorithm == Algorithm::Iterative && settings.iteration.serial);
                for (a, b) in broken.into_iter().filter(|_| sequential) {
                    let (a, b) = (units[a].slave.name(), units[b].slave.name());
                    warnings.push(format!(
                        "the connection graph has a cycle, broken at {a} → {b}: {b} steps before {a} and uses {a}'s outputs from the previous step"
                    ));
                }
                o
            }
        };
        let scheme = scheme::for_settings(&settings, &units, &connections, &src, &order);
        let nc = connections.len();
        let stats = Statistics {
            order: order
                .iter()
                .map(|&i| units[i].slave.name().to_string())
                .collect(),
            ..Statistics::default()
        };
        let discrete = connections
            .iter()
            .enumerate()
            .filter(|(_, c)| c.kind != Kind::Real)
            .map(|(i, _)| i)
            .collect();
        let core = Core {
            units,
            discrete,
            conns: connections,
            src_runs: runs(src.iter().enumerate().map(|(c, &(u, p))| (u, c, p))),
            src,
            init_inputs: Vec::new(),
            order,
            cur: vec![0.0; nc],
            prev: vec![0.0; nc],
            record_val: vec![0.0; rec.len()],
            record: rec,
            steps: 0,
            n_steps: step_count(settings.start, settings.stop, settings.step),
            parallel: false,
            iter_total: 0,
            iter_max: 0,
            stats,
            warnings,
            settings,
            started: None,
            accel_time: Duration::ZERO,
            state_time: Duration::ZERO,
        };
        Ok(Master { core, scheme })
    }

    /// The coupling inputs set last in initialization mode (the resolved initial coupling), one
    /// value per connection in the order of the connections; empty before [`Master::initialize`]
    /// and when nothing is connected. Another master that sets exactly these inputs before
    /// exiting initialization mode starts from the same state.
    pub fn initial_inputs(&self) -> &[f64] {
        &self.core.init_inputs
    }

    /// Warnings so far (capabilities, cycles, non-converged steps).
    pub fn warnings(&self) -> &[String] {
        &self.core.warnings
    }

    /// Number of macro steps of the whole run.
    pub fn step_total(&self) -> u64 {
        self.core.n_steps
    }

    /// Steps taken.
    pub fn steps_taken(&self) -> u64 {
        self.core.steps
    }

    /// Current time t₀ + n·h, s.
    pub fn time(&self) -> f64 {
        self.core.settings.start + self.core.steps as f64 * self.core.settings.step
    }

    /// Values of the recorded variables at the current time, in the order given to `new`.
    pub fn recorded(&mut self) -> &[f64] {
        let c = &mut self.core;
        for (k, &(u, p)) in c.record.iter().enumerate() {
            c.record_val[k] = c.units[u].out_val[p];
        }
        &c.record_val
    }

    /// Coupling values exchanged at the current time, one per connection.
    pub fn coupling(&self) -> &[f64] {
        &self.core.cur
    }

    /// Reads the current value of a unit's Real variable.
    pub fn get_real(&mut self, unit: usize, vr: u32) -> Result<f64> {
        let mut v = [0.0];
        self.core.units[unit].slave.get_real(&[vr], &mut v)?;
        Ok(v[0])
    }

    /// Initialization per FMI 2.0: setupExperiment and enterInitializationMode on every unit
    /// (parameters must already be set), the initial coupling resolved, exitInitializationMode,
    /// and the first exchange at t₀.
    ///
    /// The initial coupling (outputs that depend on inputs) is the fixed-point problem x = G(x)
    /// on the stacked coupling-input vector, G(x) = the connected outputs after setting the inputs
    /// x. Round 1 reads the outputs with the inputs at their start values and takes them as the
    /// first iterate; every further round sets the iterate, reads G(x), and hands x and G(x) to the
    /// configured [`crate::accel::Acceleration`] until ‖G(x) − x‖₂ ≤ a + ρ‖G(x)‖₂ on every unit's
    /// input block. With IQN-ILS and all secant columns kept, an affine G is solved in at most
    /// d + 2 rounds, d the dimension of the Krylov space of its residual (at most the number of
    /// connections), whether or not plain rounds converge.
    pub fn initialize(&mut self) -> Result<()> {
        self.core.initialize()?;
        self.scheme.start(&self.core);
        Ok(())
    }

    /// Takes one macro step from tₙ to tₙ₊₁ with the configured scheme. A unit that ends the
    /// simulation ([`Terminated`]) ends it for all: at tₙ₊₁ if it completed the step (the step
    /// is taken), else at tₙ (the step is not); [`Master::ended_by`] then names it and no
    /// further step is taken.
    pub fn step(&mut self) -> Result<()> {
        if let Some(end) = &self.core.stats.ended_by {
            bail!("{end}: no step after it");
        }
        let h = self.core.settings.step;
        let t = self.time();
        if self.core.steps == 8 {
            self.core.choose_parallel(self.scheme.may_thread());
        }
        let iterations = match self.scheme.step(&mut self.core, t, h) {
            Ok(k) => k,
            Err(e) => {
                let end = e.downcast::<Terminated>()?;
                self.core.stats.ended_by = Some(end);
                return Ok(());
            }
        };
        let c = &mut self.core;
        c.iter_total += iterations as u64;
        c.iter_max = c.iter_max.max(iterations);
        c.steps += 1;
        c.stats.ended_by = c.units.iter_mut().find_map(|u| u.ended.take());
        Ok(())
    }

    /// The unit that ended the simulation, if one did.
    pub fn ended_by(&self) -> Option<&Terminated> {
        self.core.stats.ended_by.as_ref()
    }

    /// Initializes (if not yet done) and steps to the stop time, or until a unit ends the
    /// simulation ([`Master::ended_by`]), calling `observe` at t₀ and after every step with
    /// (step index, time, recorded values).
    pub fn run(&mut self, mut observe: impl FnMut(u64, f64, &[f64]) -> Result<()>) -> Result<()> {
        if self.core.started.is_none() {
            self.initialize()?;
            let t = self.time();
            let vals = self.recorded().to_vec();
            observe(0, t, &vals)?;
        }
        while self.core.steps < self.core.n_steps && self.core.stats.ended_by.is_none() {
            let before = self.core.steps;
            self.step()?;
            if self.core.steps == before {
                // Ended within the step: the row at tₙ was the last.
                break;
            }
            let (n, t) = (self.core.steps, self.time());
            self.recorded();
            observe(n, t, &self.core.record_val)?;
        }
        Ok(())
    }

    /// Terminates every unit.
    pub fn terminate(&mut self) -> Result<()> {
        for u in &mut self.core.units {
            u.slave.terminate()?;
        }
        Ok(())
    }

    /// Statistics so far.
    pub fn statistics(&self) -> Statistics {
        let c = &self.core;
        let mut s = c.stats.clone();
        s.steps = c.steps;
        s.iterations_total = c.iter_total;
        s.iterations_max = c.iter_max;
        s.iterations_mean = if c.steps > 0 {
            c.iter_total as f64 / c.steps as f64
        } else {
            0.0
        };
        s.parallel = c.parallel;
        s.wall_time = c.started.map(|t| t.elapsed().as_secs_f64()).unwrap_or(0.0);
        s.timing = Timing {
            acceleration: c.accel_time.as_secs_f64(),
            exchange: c.units.iter().map(|u| u.exchange_time.as_secs_f64()).sum(),
            exchange_calls: c.units.iter().map(|u| u.call_time.as_secs_f64()).sum(),
            state: c.state_time.as_secs_f64(),
        };
        s.units = c
            .units
            .iter()
            .map(|u| UnitStatistics {
                name: u.slave.name().to_string(),
                calls: u.slave.calls(),
                step_seconds: u.slave.step_time().as_secs_f64(),
                log: u.slave.log_counts(),
            })
            .collect();
        s
    }
}

#[cfg(test)]
mod tests {
    use super::{Run, runs};
    use proptest::prelude::*;

    #[test]
    fn runs_join_consecutive_pairs_of_one_key_only() {
        let r = runs([
            (0, 0, 5),
            (0, 1, 6),
            (0, 2, 8),
            (1, 3, 9),
            (1, 4, 10),
            (0, 6, 11),
        ]);
        let run = |key, a, b, len| Run { key, a, b, len };
        assert_eq!(
            r,
            [
                run(0, 0, 5, 2),
                run(0, 2, 8, 1),
                run(1, 3, 9, 2),
                run(0, 6, 11, 1)
            ]
        );
        assert!(runs([]).is_empty());
    }

    proptest! {
        // Whatever the wiring, the runs cover every triple once, in order.
        #[test]
        fn runs_expand_to_their_triples(items in prop::collection::vec((0..3usize, 0..6usize, 0..6usize), 0..40)) {
            let back: Vec<_> = runs(items.iter().copied())
                .iter()
                .flat_map(|r| (0..r.len).map(move |i| (r.key, r.a + i, r.b + i)))
                .collect();
            prop_assert_eq!(back, items);
        }
    }
}
