//! Jacobi coupling: every unit steps from the values exchanged at tₙ.

use anyhow::Result;

use super::Core;
use super::scheme::Scheme;

/// Jacobi: no state of its own; units step in parallel threads when that pays.
pub(super) struct Jacobi;

impl Scheme for Jacobi {
    fn step(&mut self, core: &mut Core, t: f64, h: f64) -> Result<usize> {
        for u in &mut core.units {
            for j in 0..u.in_conn.len() {
                let c = u.in_conn[j];
                // Linear inputs extrapolate the last two exchanges.
                u.set_input(j, core.cur[c], core.cur[c] - core.prev[c], core.cur[c], h);
            }
        }
        core.advance_all(t, h)?;
        core.shift_exchange();
        Ok(1)
    }
}
