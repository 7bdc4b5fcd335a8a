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

/// The names a program calling qcar needs: the engine, the vehicle, the studies'
/// specifications, progress and cancellation, and result tables.
///
/// ```
/// use qcar::prelude::*;
///
/// // The paper's vehicle, its first mode, and an engine on the CPU.
/// let vehicle = VehicleParams::default();
/// assert!(vehicle.validate().is_ok());
/// let engine = Engine::cpu()?;
/// assert_eq!(engine.precision(), Precision::F64);
/// # Ok::<(), QcarError>(())
/// ```
pub mod prelude {
    pub use crate::backend::{Backend, BackendChoice, GpuOptions, NoProgress};
    pub use crate::ensemble::Precision;
    pub use crate::error::{Cancel, QcarError, Result};
    pub use crate::model::{Contact, Excitation, State, VehicleParams};
    pub use crate::studies::basin::{BasinResult, BasinSpec};
    pub use crate::studies::continuation::{Branch, ContinuationSpec, Parameter};
    pub use crate::studies::folds::{FoldSpec, Folds};
    pub use crate::studies::map::{AxisSpec, Cell, MapSpec};
    pub use crate::studies::orbit::{Orbit, OrbitSpec};
    pub use crate::studies::road::{RoadResult, RoadSource, RoadSpec};
    pub use crate::studies::strobe::StrobeSpec;
    pub use crate::studies::sweep::{Direction, SweepResult, SweepSpec};
    pub use crate::studies::table::{Column, ColumnValues, Table};
    pub use crate::studies::{AttractorMapper, Engine, EngineOptions, StudyProgress};
}

/// docs/library.md, whose Rust example `cargo test` runs as a doctest (the page cannot
/// drift from the library it shows).
#[cfg(doctest)]
#[doc = include_str!("../docs/library.md")]
pub struct LibraryGuide;
