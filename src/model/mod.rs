//! The quarter-car model: SI parameters and their configuration files, the right-hand
//! side and the observables users want, the dimensionless form, and the linearised
//! analysis. Pure functions of parameters and states; nothing here integrates.

pub mod comfort;
pub mod config;
pub mod dimensionless;
pub mod dynamics;
pub mod linear;
pub mod params;
pub mod road;
pub mod seeded;

pub use dimensionless::{Dimensionless, Groups};
pub use dynamics::{
    Coefficients, Forces, KernelConstants, Matrix, N_OBSERVABLES, OBSERVABLE_COLUMNS, State,
    ground_sensitivity_of, is_runaway, jacobian_of, observables, state_distance, state_norm,
};
pub use params::{
    Contact, Excitation, STANDARD_GRAVITY, VEHICLE_PARAM_NAMES, VEHICLE_PARAM_UNITS, VehicleParams,
    param_column, param_unit,
};
