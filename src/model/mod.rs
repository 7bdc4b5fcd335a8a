//! The quarter-car model: SI parameters, right-hand side and derived outputs, the
//! dimensionless form, and the linearised analysis.

pub mod dimensionless;
pub mod dynamics;
pub mod linear;
pub mod params;

pub use dimensionless::{Dimensionless, Groups};
pub use dynamics::{
    Coefficients, Forces, KernelConstants, N_OBSERVABLES, OBSERVABLE_NAMES, OBSERVABLE_UNITS,
    State, is_runaway, observables,
};
pub use params::{Excitation, VEHICLE_PARAM_NAMES, VEHICLE_PARAM_UNITS, VehicleParams};
