//! Iterative (implicit) coupling: each macro step repeated from saved states until the
//! coupling inputs converge, with a parallel sweep (every unit steps from the same iterate,
//! preCICE's parallel-implicit) or a serial one (units step in order, each using the fresh
//! outputs of those before it: serial-implicit). The acceleration that proposes the next
//! iterate is a separate choice ([`crate::accel`], `master.iteration.acceleration`).

use std::time::Instant;

use anyhow::{Result, bail};

use super::scheme::Scheme;
use super::unit::Unit;
use super::{
    AccelerationKind, Connection, Core, DIVERGENCE_FACTOR, IterationSettings, Predictor, Run,
    residuals_over, runs,
};
use crate::accel::{Acceleration, Aitken, Constant, IqnIls, NoAcceleration};

/// The iterative scheme's state between and within steps.
pub(super) struct Iterative {
    /// Serial sweeps instead of parallel ones.
    serial: bool,
    /// The iterate (coupling inputs of the sweep) and its image (outputs after it).
    x: Vec<f64>,
    xt: Vec<f64>,
    accel: Box<dyn Acceleration>,
    /// The connections the acceleration works on, the others taking their image: in a serial
    /// iteration the feedback ones (source after target in the order, the only ones whose
    /// residual can be non-zero), and with `accelerate` only those into its units; None: all.
    accel_idx: Option<Vec<usize>>,
    /// The acceleration's iterate and fixed-point image on those connections.
    ax: Vec<f64>,
    axt: Vec<f64>,
    /// The connections per receiving unit (with its index): the blocks of the convergence
    /// limit.
    unit_blocks: Vec<(usize, Vec<usize>)>,
    /// Per block of `unit_blocks`: the largest ‖x̃‖₂ of its accepted values so far, the scale
    /// of the divergence bound (a block passing through zero keeps its scale).
    block_scale: Vec<f64>,
    /// The length of the last accepted step (0 before the first): the linear predictor's
    /// base.
    last_h: f64,
    /// ‖x̃‖₂ per block of `unit_blocks` at the last convergence check.
    norms: Vec<f64>,
    /// Per unit: the connections into it whose source steps before it in a serial sweep (so
    /// it reads the source's fresh output), as runs of (source unit, connection, position in
    /// the source's outputs).
    fresh_in: Vec<Vec<Run>>,
}

impl Iterative {
    pub(super) fn new(
        it: &IterationSettings,
        units: &[Unit],
        connections: &[Connection],
        src: &[(usize, usize)],
        order: &[usize],
    ) -> Iterative {
        let accel = acceleration(
            it.acceleration,
            it.relaxation,
            it.reuse,
            (it.filter, it.columns),
            !it.serial,
        );
        // In a serial sweep a unit reads the fresh outputs of the units before it, so the
        // iterate of a connection from an earlier unit equals its image after every sweep (zero
        // residual, zero secant differences) and what the acceleration writes there is
        // overwritten before use: the acceleration only needs the feedback connections.
        // `accelerate` narrows that to the connections into its units.
        let mut pos = vec![0; units.len()];
        for (p, &u) in order.iter().enumerate() {
            pos[u] = p;
        }
        let needed = |c: &Connection| !it.serial || pos[c.from.0] >= pos[c.to.0];
        let chosen = |c: &Connection| it.accelerate.as_ref().is_none_or(|a| a.contains(&c.to.0));
        let accel_idx = (it.serial || it.accelerate.is_some()).then(|| {
            connections
                .iter()
                .enumerate()
                .filter(|(_, c)| needed(c) && chosen(c))
                .map(|(i, _)| i)
                .collect::<Vec<_>>()
        });
        let unit_blocks: Vec<(usize, Vec<usize>)> = units
            .iter()
            .enumerate()
            .filter(|(_, u)| !u.in_conn.is_empty())
            .map(|(i, u)| (i, u.in_conn.clone()))
            .collect();
        let nc = connections.len();
        Iterative {
            serial: it.serial,
            x: vec![0.0; nc],
            xt: vec![0.0; nc],
            accel,
            accel_idx,
            ax: Vec::new(),
            axt: Vec::new(),
            block_scale: vec![0.0; unit_blocks.len()],
            last_h: 0.0,
            norms: Vec::with_capacity(unit_blocks.len()),
            unit_blocks,
            fresh_in: units
                .iter()
                .map(|u| {
                    runs(
                        u.in_conn
                            .iter()
                            .filter(|&&c| pos[connections[c].from.0] < pos[connections[c].to.0])
                            .map(|&c| (src[c].0, c, src[c].1)),
                    )
                })
                .collect(),
        }
    }

    fn update_block_scale(&mut self, cur: &[f64]) {
        for ((_, b), s) in self.unit_blocks.iter().zip(&mut self.block_scale) {
            let n = b.iter().map(|&c| cur[c].powi(2)).sum::<f64>().sqrt();
            // NaN never gets in: max keeps the finite side.
            *s = s.max(n);
        }
    }

    /// [`Iterative::update_block_scale`] from the norms of the last convergence check, when
    /// that checked the values now accepted.
    fn update_block_scale_from_norms(&mut self) {
        for (s, &n) in self.block_scale.iter_mut().zip(&self.norms) {
            *s = s.max(n);
        }
    }

    fn converged(&mut self, it: &IterationSettings) -> (bool, f64) {
        let res = residuals_over(
            &self.unit_blocks,
            &self.x,
            &self.xt,
            it.tolerance.unwrap_or(0.0),
            it.relative_tolerance.unwrap_or(0.0),
            &mut self.norms,
        );
        (res.ok, res.worst)
    }

    /// One parallel sweep: every unit steps from the iterate.
    fn sweep_parallel(&mut self, core: &mut Core, t: f64, h: f64) -> Result<()> {
        for u in &mut core.units {
            u.set_inputs_between(&core.cur, &self.x, h);
        }
        core.advance_all(t, h)
    }

    /// One Gauss–Seidel sweep of the serial scheme: a unit whose source has already stepped in
    /// this sweep takes the fresh value (and the iterate is set to it, so only the feedback
    /// connections carry a residual); the others take the iterate.
    fn sweep_serial(&mut self, core: &mut Core, t: f64, h: f64) -> Result<()> {
        for oi in 0..core.order.len() {
            let d = core.order[oi];
            for r in &self.fresh_in[d] {
                self.x[r.a..r.a + r.len]
                    .copy_from_slice(&core.units[r.key].out_val[r.b..r.b + r.len]);
            }
            let u = &mut core.units[d];
            u.set_inputs_between(&core.cur, &self.x, h);
            u.advance(t, h)?;
        }
        Ok(())
    }

    /// The acceleration's next iterate from the last sweep on `accel_idx`; every other
    /// connection, and the Integer and Boolean ones, take their image.
    fn accelerate(&mut self, core: &Core, k: usize) {
        match &self.accel_idx {
            None => self.accel.next(k, &mut self.x, &self.xt),
            Some(idx) => {
                self.ax.clear();
                self.ax.extend(idx.iter().map(|&c| self.x[c]));
                self.axt.clear();
                self.axt.extend(idx.iter().map(|&c| self.xt[c]));
                self.accel.next(k, &mut self.ax, &self.axt);
                // The plain update outside the subset; in a serial sweep the non-feedback
                // connections already have x = x̃, so this changes nothing there.
                self.x.copy_from_slice(&self.xt);
                for (&c, &v) in idx.iter().zip(&self.ax) {
                    self.x[c] = v;
                }
            }
        }
        Core::keep_discrete(&core.discrete, &mut self.x, &self.xt);
    }

    /// The message stopping the run when a non-converged iterate has diverged: a residual that
    /// is not finite, or past [`DIVERGENCE_FACTOR`] times its block's limit a + ρS, S the larger
    /// of the block's current ‖x̃‖₂ and its largest accepted one.
    fn divergence(&self, core: &Core, t: f64, k: usize) -> Option<String> {
        let it = &core.settings.iteration;
        let (a, rho) = (
            it.tolerance.unwrap_or(0.0),
            it.relative_tolerance.unwrap_or(0.0),
        );
        for ((unit, b), &scale) in self.unit_blocks.iter().zip(&self.block_scale) {
            let r = b
                .iter()
                .map(|&c| (self.xt[c] - self.x[c]).powi(2))
                .sum::<f64>()
                .sqrt();
            let xn = b.iter().map(|&c| self.xt[c].powi(2)).sum::<f64>().sqrt();
            let s = scale.max(if xn.is_finite() { xn } else { 0.0 });
            let limit = a + rho * s;
            let name = core.units[*unit].slave.name();
            if !r.is_finite() {
                return Some(format!(
                    "step at t = {t} s diverged: the residual on the inputs of {name} is {r} \
                     after {k} iterations"
                ));
            }
            if limit > 0.0 && r > DIVERGENCE_FACTOR * limit {
                return Some(format!(
                    "step at t = {t} s diverged: residual {r:e} on the inputs of {name} after {k} \
                     iterations, more than {DIVERGENCE_FACTOR:e} times its limit a + ρS = \
                     {limit:e} (a = {a:e}, ρ = {rho:e}, S = {s:e} the largest norm of those \
                     inputs so far); accepting it would carry a wrong coupling into every later \
                     step"
                ));
            }
        }
        None
    }
}

impl Scheme for Iterative {
    fn start(&mut self, core: &Core) {
        self.update_block_scale(&core.cur);
        self.last_h = 0.0;
    }

    fn step(&mut self, core: &mut Core, t: f64, h: f64) -> Result<usize> {
        let t0 = Instant::now();
        for u in &mut core.units {
            u.slave.save_state()?;
        }
        core.state_time += t0.elapsed();
        self.x.copy_from_slice(&core.cur);
        if core.settings.iteration.predictor == Predictor::Linear && self.last_h > 0.0 {
            // `prev` holds the values accepted one step before `cur`.
            let f = h / self.last_h;
            for ((x, &c), &p) in self.x.iter_mut().zip(&core.cur).zip(&core.prev) {
                *x = c + f * (c - p);
            }
            Core::keep_discrete(&core.discrete, &mut self.x, &core.cur);
        }
        let max = core.settings.iteration.max;
        let mut k = 0;
        // Whether `norms` belong to the last sweep's x̃ (not when a unit ended the run).
        let mut checked;
        loop {
            if k > 0 {
                let t0 = Instant::now();
                for u in &mut core.units {
                    u.slave.restore_state()?;
                }
                core.state_time += t0.elapsed();
            }
            if self.serial {
                self.sweep_serial(core, t, h)?;
            } else {
                self.sweep_parallel(core, t, h)?;
            }
            core.gather(&mut self.xt);
            checked = false;
            k += 1;
            // A unit that ended the simulation cannot step again: this sweep is the last.
            if core.units.iter().any(|u| u.ended.is_some()) {
                break;
            }
            let (ok, worst) = self.converged(&core.settings.iteration);
            checked = true;
            if ok {
                core.stats.unconverged_since = None;
                break;
            }
            // A NaN or infinite iterate cannot recover, so there is no point iterating on.
            if k >= max || !worst.is_finite() {
                if let Some(msg) = self.divergence(core, t, k) {
                    bail!(msg);
                }
                let stats = &mut core.stats;
                stats.not_converged += 1;
                stats.first_not_converged.get_or_insert(t);
                stats.unconverged_since.get_or_insert(t);
                stats.worst_residual = stats.worst_residual.max(worst);
                let msg = format!(
                    "step at t = {t} s did not converge in {max} iterations: residual {worst:e}"
                );
                if core.settings.iteration.fail_on_divergence {
                    bail!(msg);
                }
                if stats.not_converged <= 10 {
                    core.warnings.push(msg);
                }
                break;
            }
            let t0 = Instant::now();
            self.accelerate(core, k - 1);
            core.accel_time += t0.elapsed();
        }
        let t0 = Instant::now();
        self.accel.end_window();
        core.accel_time += t0.elapsed();
        std::mem::swap(&mut core.prev, &mut core.cur);
        core.cur.copy_from_slice(&self.xt);
        if checked {
            self.update_block_scale_from_norms();
        } else {
            self.update_block_scale(&core.cur);
        }
        self.last_h = h;
        Ok(k)
    }
}

/// The acceleration `kind` with relaxation (or first factor) `omega`, reusing `reuse` past
/// windows (IQN-ILS, with its QR2 `filter` and at most `columns` secant columns), for a
/// parallel iteration or a serial one (Aitken is bounded in parallel: [`Aitken`]).
pub(super) fn acceleration(
    kind: AccelerationKind,
    omega: f64,
    reuse: usize,
    (filter, columns): (f64, usize),
    parallel: bool,
) -> Box<dyn Acceleration> {
    match kind {
        AccelerationKind::None => Box::new(NoAcceleration),
        AccelerationKind::Constant => Box::new(Constant { omega }),
        AccelerationKind::Aitken if parallel => Box::new(Aitken::bounded(omega)),
        AccelerationKind::Aitken => Box::new(Aitken::new(omega)),
        AccelerationKind::IqnIls => {
            let mut a = IqnIls::new(omega, reuse);
            a.filter = filter;
            a.max_columns = columns;
            Box::new(a)
        }
    }
}
