//! Initialization: setup, the initial coupling resolved as a fixed point, the first exchange.

use anyhow::{Context, Result, bail};

use super::iterative::acceleration;
use super::{Core, residuals_over};
use crate::accel::{Acceleration, BlockScaled};

impl Core {
    /// See [`super::Master::initialize`].
    pub(super) fn initialize(&mut self) -> Result<()> {
        self.started = Some(std::time::Instant::now());
        // The run ends at t₀ + n·h, past `stop` when (stop − t₀)/h is not an integer: that is the
        // stop time the FMUs must accept, or one that checks it rejects the last step.
        let start = self.settings.start;
        let stop = start + self.n_steps as f64 * self.settings.step;
        for u in &mut self.units {
            u.slave
                .setup(start, Some(stop))
                .with_context(|| "during initialization")?;
        }
        let (rounds, residual) = self
            .resolve_initial_coupling(start)
            .with_context(|| "during initialization")?;
        self.stats.init_rounds = rounds;
        self.stats.init_residual = residual;
        for u in &mut self.units {
            u.slave
                .exit_initialization()
                .with_context(|| "during initialization")?;
        }
        for u in &mut self.units {
            u.read_outputs(start)?;
        }
        let mut cur = std::mem::take(&mut self.cur);
        self.gather(&mut cur);
        self.cur = cur;
        self.prev.copy_from_slice(&self.cur);
        Ok(())
    }

    /// Rounds of the initialization fixed point (see [`Master::initialize`]); returns the number
    /// of rounds and the largest block residual of the last one. Leaves the units' inputs at the
    /// converged iterate, or at the iterate with the smallest residual if it did not converge.
    fn resolve_initial_coupling(&mut self, t: f64) -> Result<(usize, f64)> {
        let nc = self.conns.len();
        if nc == 0 {
            self.stats.init_converged = true;
            return Ok((0, 0.0));
        }
        let init = self.settings.initialization.clone();
        // One round per link of the longest feed-through chain plus one confirming round is
        // what plain rounds need without a loop; the acceleration gets `max` more.
        let max_rounds = self.units.len() + 1 + init.max;
        // Blocks per (sending, receiving) pair of units: the least squares of IQN-ILS then
        // weighs each block's relative residual, which is what the limit measures. Unscaled,
        // forces in N swamp displacements in m (10⁷ apart on a track–bridge coupling) and
        // rounding costs rounds beyond the Krylov bound (tests/initialization.rs: 26 instead of
        // 21). Per receiving unit only, a unit fed wheel loads by one neighbour and deck
        // displacements by another passes the limit on the loads alone while the displacements
        // are still far off (tests/python/test_swap.py, loads standing on the bridge at t = 0).
        let pairs = self.pair_blocks();
        let blocks = pairs.iter().map(|(_, b)| b.clone()).collect();
        let mut accel = BlockScaled::new(
            // The initial rounds are parallel: every unit reads from the same iterate.
            // One long window: every secant column is kept (a fixed-point problem of
            // dimension n needs up to n of them).
            acceleration(
                init.acceleration,
                init.relaxation,
                0,
                (init.filter, usize::MAX),
                true,
            ),
            blocks,
        );
        let (a, rho) = (
            init.tolerance.unwrap_or(0.0),
            init.relative_tolerance.unwrap_or(0.0),
        );
        let mut x = vec![0.0; nc];
        let mut xt = vec![0.0; nc];
        for u in &mut self.units {
            u.read_outputs(t)?;
        }
        self.gather(&mut x);
        let mut rounds = 1;
        // (largest relative block residual, largest block residual) of the best iterate.
        let mut best = (f64::INFINITY, f64::INFINITY);
        let mut best_x = x.clone();
        let mut norms = Vec::new();
        let mut k = 0;
        loop {
            self.set_init_inputs(&x)?;
            for u in &mut self.units {
                u.read_outputs(t)?;
            }
            self.gather(&mut xt);
            rounds += 1;
            let res = residuals_over(&pairs, &x, &xt, a, rho, &mut norms);
            // NaN never compares smaller, so a NaN iterate is never kept.
            if res.relative < best.0 {
                best = (res.relative, res.worst);
                best_x.copy_from_slice(&x);
            }
            if res.ok {
                self.init_inputs = x;
                self.stats.init_converged = true;
                return Ok((rounds, res.worst));
            }
            if rounds >= max_rounds {
                let name = res.at.map(|u| self.units[u].slave.name()).unwrap_or("");
                let msg = format!(
                    "the initial coupling did not converge in {rounds} rounds (acceleration {}): \
                     residual {:e} on the inputs of {name}, {:e} relative (limit a + ρ‖x̃‖ with \
                     a = {a:e}, ρ = {rho:e}); initialization continues from the iterate with the \
                     smallest relative residual, {:e}",
                    accel.name(),
                    res.worst,
                    res.relative,
                    best.0
                );
                if init.fail_on_divergence {
                    bail!(msg);
                }
                self.warnings.push(msg);
                self.set_init_inputs(&best_x)?;
                self.init_inputs = best_x;
                return Ok((rounds, best.1));
            }
            accel.next(k, &mut x, &xt);
            Self::keep_discrete(&self.discrete, &mut x, &xt);
            k += 1;
        }
    }

    /// The connections grouped by (sending unit, receiving unit), each group with its
    /// receiving unit's index, in the order of the receiving units' inputs.
    fn pair_blocks(&self) -> Vec<(usize, Vec<usize>)> {
        let mut out: Vec<((usize, usize), Vec<usize>)> = Vec::new();
        for (r, u) in self.units.iter().enumerate() {
            for &c in &u.in_conn {
                let key = (self.src[c].0, r);
                match out.iter_mut().find(|(k, _)| *k == key) {
                    Some((_, b)) => b.push(c),
                    None => out.push((key, vec![c])),
                }
            }
        }
        out.into_iter().map(|((_, r), b)| (r, b)).collect()
    }

    fn set_init_inputs(&mut self, x: &[f64]) -> Result<()> {
        let h = self.settings.step;
        for u in &mut self.units {
            if u.in_vr.is_empty() {
                continue;
            }
            for k in 0..u.in_conn.len() {
                let c = u.in_conn[k];
                // Initialization mode has no step: every input holds the iterate.
                u.set_input(k, x[c], 0.0, x[c], h);
            }
            u.write_values()?;
        }
        Ok(())
    }
}
