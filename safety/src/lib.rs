//! # safety — the evaluation indices of the reference paper (§4.1, Table 2)
//!
//! Turns time histories of the coupled run (wheel–rail forces, car-body accelerations, bridge
//! monitors) into the paper's indices and compares them with the limits of its Table 2
//! (GB/T 50157-2013). Each index function documents its filtering and windowing; the
//! choices are collected in `docs/safety.md`.
//!
//! Units: SI throughout (N, m, m/s²); the Sperling index converts to cm/s² internally, as its
//! definition requires.

#![warn(missing_docs)]

pub mod accel_study;
pub mod commands;
pub mod critical;
pub mod filter;
pub mod html;
pub mod indices;
pub mod plot;
pub mod quasi_static;
pub mod report;
pub mod results;
pub mod sperling;
pub mod stats;
pub mod sweep;
pub mod tasks;
pub mod units;

pub use indices::{Evaluation, IndexValue, Limits, Signals, evaluate};
pub use sperling::{Direction, sperling, sperling_windows};
