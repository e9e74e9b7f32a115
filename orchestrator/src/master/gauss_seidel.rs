//! Gauss–Seidel coupling: units step one after another in `order`, each using the new outputs
//! of the units that stepped before it.

use anyhow::Result;

use super::Core;
use super::scheme::Scheme;

/// Gauss–Seidel: no state of its own; never threaded (the units wait for each other).
pub(super) struct GaussSeidel;

impl Scheme for GaussSeidel {
    fn step(&mut self, core: &mut Core, t: f64, h: f64) -> Result<usize> {
        for u in &mut core.units {
            u.stepped = false;
        }
        for oi in 0..core.order.len() {
            let d = core.order[oi];
            for j in 0..core.units[d].in_conn.len() {
                let c = core.units[d].in_conn[j];
                let (s, p) = core.src[c];
                let (cur, prev) = (core.cur[c], core.prev[c]);
                // A source that has stepped gives its value at tₙ₊₁ (a linear input moves
                // there); one that has not, the last two exchanges (extrapolated).
                let (change, held) = if core.units[s].stepped {
                    let new = core.units[s].out_val[p];
                    (new - cur, new)
                } else {
                    (cur - prev, cur)
                };
                core.units[d].set_input(j, cur, change, held, h);
            }
            let u = &mut core.units[d];
            u.advance(t, h)?;
            u.stepped = true;
        }
        core.shift_exchange();
        Ok(1)
    }

    fn may_thread(&self) -> bool {
        false
    }
}
