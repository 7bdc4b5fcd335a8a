//! qcar: lockstep integration of large ensembles of nonlinear quarter-car models.
//!
//! The layers, each using only those before it (ARCHITECTURE.md): [`error`], [`model`]
//! (physics and configuration), [`integrate`] (reference integrators), [`analysis`]
//! (pure functions of states), [`ensemble`] (ensembles, run plans, results), [`backend`]
//! (the engines), [`studies`] (sweeps, maps, basins, strobes, the paper), [`output`]
//! (files and plots) and `cli` (the `qcar` command line).
//!
//! Cargo features, all on by default: `cli` (the binary: clap, indicatif, signal-hook),
//! `plot` (figures with plotters) and `gpu` (the wgpu engine). `cargo build --lib
//! --no-default-features` builds the CPU engines, the studies and the CSV outputs alone.

pub mod analysis;
pub mod backend;
#[cfg(feature = "cli")]
pub mod cli;
pub mod ensemble;
pub mod error;
pub mod integrate;
pub mod model;
pub mod output;
pub mod studies;

pub use error::{QcarError, Result};
