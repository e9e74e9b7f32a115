//! The internal interface of the coupling schemes: one implementation per file
//! (`jacobi.rs`, `gauss_seidel.rs`, `iterative.rs`), chosen from the settings here.

use anyhow::Result;

use super::gauss_seidel::GaussSeidel;
use super::iterative::Iterative;
use super::jacobi::Jacobi;
use super::unit::Unit;
use super::{Algorithm, Connection, Core, Settings};

/// A coupling scheme: how one macro step sets the units' inputs, steps them and settles the
/// exchange at tₙ₊₁. The scheme keeps its own state (iterates, acceleration); everything
/// shared is in [`Core`].
pub(super) trait Scheme: Send {
    /// Called once the initial exchange at t₀ is in `core.cur`.
    fn start(&mut self, core: &Core) {
        let _ = core;
    }
    /// One macro step from `t` to `t + h`: on return `core.cur` holds the exchange at t + h and
    /// `core.prev` the one at t. Returns the number of sweeps (do_step rounds) it took.
    fn step(&mut self, core: &mut Core, t: f64, h: f64) -> Result<usize>;
    /// Whether the master may measure and then step the units in parallel threads
    /// ([`Core::choose_parallel`]).
    fn may_thread(&self) -> bool {
        true
    }
}

/// The scheme of `settings` over `units` (wired to `connections`, whose sources are the
/// (unit, output position) pairs `src`) stepping in `order`.
pub(super) fn for_settings(
    settings: &Settings,
    units: &[Unit],
    connections: &[Connection],
    src: &[(usize, usize)],
    order: &[usize],
) -> Box<dyn Scheme> {
    match settings.algorithm {
        Algorithm::Jacobi => Box::new(Jacobi),
        Algorithm::GaussSeidel => Box::new(GaussSeidel),
        Algorithm::Iterative => Box::new(Iterative::new(
            &settings.iteration,
            units,
            connections,
            src,
            order,
        )),
    }
}
