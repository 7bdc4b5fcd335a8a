//! Adaptive, error-controlled Dormand-Prince 8(5,3) (the `ode_solvers` crate), used as an
//! accuracy reference independent of the fixed-step RK4.
//!
//! The run is cut into segments between consecutive output instants of the same
//! `N`-step grid the RK4 uses, each integrated in the period's local time `[0, T]`
//! (the forcing is `T`-periodic), so stroboscopic points `y(kT)` are hit exactly and the
//! phase `w t` never grows large enough to lose digits.
//!
//! The system is integrated in autonomous form, with time as a fifth state component:
//! `ode_solvers` 0.6.2 tabulates the last DOP853 node as `c12 = 0` instead of 1, so it
//! hands a non-autonomous right-hand side the wrong time at that stage and the step-size
//! control collapses (`MaxNumStepReached` on the forced quarter car). Time carried in
//! the state never reads that node.

use ode_solvers::{OutputType, SVector, System};

/// `(x1, v1, x2, v2, t)`.
type Extended = SVector<f64, 5>;

use super::{MemberStatus, Observer};
use crate::error::{QcarError, Result};
use crate::model::{Coefficients, Excitation, State, VehicleParams, is_runaway};

/// Tolerances of the adaptive integrator.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Dop853Options {
    /// Relative tolerance.
    pub rtol: f64,
    /// Absolute tolerance (in the SI units of each state component).
    pub atol: f64,
}

impl Default for Dop853Options {
    fn default() -> Self {
        Dop853Options {
            rtol: 1e-12,
            atol: 1e-15,
        }
    }
}

struct QuarterCar {
    coeffs: Coefficients,
    phi0: f64,
    omega: f64,
}

impl System<f64, Extended> for QuarterCar {
    fn system(&self, _t: f64, y: &Extended, dy: &mut Extended) {
        let (s, c) = (self.omega * y[4]).sin_cos();
        let d = self.coeffs.derivative(
            &[y[0], y[1], y[2], y[3]],
            self.phi0 * s,
            self.phi0 * self.omega * c,
        );
        *dy = Extended::from([d[0], d[1], d[2], d[3], 1.0]);
    }
}

/// Integrates `periods` forcing periods from `y0` at `t = 0`. The observer sees the
/// state after global steps `n` of the `steps_per_period` grid with `(n + 1) % every == 0`
/// (as [`Observer::step`]) and every stroboscopic point (as [`Observer::period_end`]).
#[allow(clippy::too_many_arguments)]
pub fn run_dop853(
    params: &VehicleParams,
    exc: &Excitation,
    y: &mut State,
    steps_per_period: u32,
    every: u64,
    periods: u64,
    opts: &Dop853Options,
    observer: &mut impl Observer,
) -> Result<MemberStatus> {
    let n = steps_per_period as u64;
    let every = every.max(1);
    let period = exc.period();
    let h_grid = period / n as f64;
    let coeffs = Coefficients::from(params);
    let limit = params.runaway_limit();
    let (phi0, omega) = (exc.phi0, exc.omega());
    for k in 0..periods {
        // A signal stops a long run between two periods.
        crate::error::check_interrupt()?;
        let mut i_prev = 0u64;
        // Output instants of this period: grid points that are multiples of `every`, and its end.
        let first = (k * n).div_ceil(every) * every; // first global multiple of `every` >= kN
        let mut targets: Vec<u64> = (first..=(k + 1) * n)
            .step_by(every as usize)
            .filter(|&g| g > k * n)
            .map(|g| g - k * n)
            .collect();
        if targets.last() != Some(&n) {
            targets.push(n);
        }
        for i in targets {
            let a = i_prev as f64 * h_grid;
            let b = if i == n { period } else { i as f64 * h_grid };
            let sys = QuarterCar {
                coeffs,
                phi0,
                omega,
            };
            let mut solver = ode_solvers::Dop853::from_param(
                sys,
                a,
                b,
                b - a,
                Extended::from([y[0], y[1], y[2], y[3], a]),
                opts.rtol,
                opts.atol,
                0.9,
                0.0,
                0.333,
                6.0,
                b - a,
                0.0,
                10_000_000,
                u32::MAX,
                OutputType::Sparse,
            );
            let outcome = solver.integrate();
            let end = solver.y_out().last().map(|v| [v[0], v[1], v[2], v[3]]);
            let runaway = |s: &State| is_runaway(s, limit);
            match (outcome, end) {
                (Ok(_), Some(s)) if !runaway(&s) => *y = s,
                (_, Some(s)) if runaway(&s) => return Ok(MemberStatus::Diverged { period: k }),
                (Err(e), _) => {
                    return Err(QcarError::Integration(format!(
                        "DOP853, period {k}, t = {} s: {e}",
                        k as f64 * period + a
                    )));
                }
                _ => {
                    return Err(QcarError::Integration(format!(
                        "DOP853, period {k}: the solver returned no state"
                    )));
                }
            }
            let g = k * n + i;
            if g.is_multiple_of(every) {
                let (s, c) = (omega * b).sin_cos();
                observer.step(g - 1, y, phi0 * s, phi0 * omega * c);
            }
            i_prev = i;
        }
        observer.period_end(k + 1, y);
    }
    Ok(MemberStatus::Ok)
}
