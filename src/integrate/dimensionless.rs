//! RK4 on the dimensionless form ([`Dimensionless`]): time in forcing periods, so a step
//! is `h = 1/N` and the forcing comes from the same per-`N` table as the SI integrators.
//! The tests integrate both forms and compare them after rescaling.

use super::forcing::ForcingTable;
use super::rk4::rk4_step;
use crate::model::{Dimensionless, State};

/// One classical RK4 step of the dimensionless form from the start of step `i` of a
/// period of `N = table.steps_per_period()` steps (`h = 1/N` in `tau`).
pub fn rk4_step_dimensionless(
    form: &Dimensionless,
    y: &State,
    i: u32,
    table: &ForcingTable,
) -> State {
    let h = 1.0 / table.steps_per_period() as f64;
    rk4_step(y, i, h, 0.5 * h, h / 6.0, |y, j| {
        let (s, c) = table.at(j);
        form.derivative(y, s, c)
    })
}
