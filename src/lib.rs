//! qcar: lockstep integration of large ensembles of nonlinear quarter-car models.
//!
//! The layers, each using only those before it (ARCHITECTURE.md): [`error`], [`model`]
//! (physics and configuration), [`integrate`] (reference integrators), [`analysis`]
//! (pure functions of states), [`ensemble`] (ensembles, run plans, results), [`backend`]
//! (the engines), [`studies`] (sweeps, maps, basins, strobes, the paper), [`output`]
//! (files and plots) and [`cli`] (the `qcar` command line).

pub mod analysis;
pub mod backend;
pub mod cli;
pub mod ensemble;
pub mod error;
pub mod integrate;
pub mod model;
pub mod output;
pub mod studies;

pub use error::{QcarError, Result};
