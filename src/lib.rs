//! qcar: lockstep integration of large ensembles of nonlinear quarter-car models.
//!
//! Layout: [`model`] (physics), [`integrate`] (reference integrators), [`analysis`]
//! (amplitudes, periods), [`output`] (CSV), [`config`] (TOML and overrides), [`cli`]
//! (the `qcar` command line).

pub mod analysis;
pub mod backend;
pub mod cli;
pub mod config;
pub mod ensemble;
pub mod error;
pub mod integrate;
pub mod model;
pub mod output;
pub mod studies;

pub use error::{QcarError, Result};
