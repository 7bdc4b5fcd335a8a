//! Adaptive, error-controlled Dormand-Prince 8(5,3) (the `ode_solvers` crate), used as an
//! accuracy reference independent of the fixed-step RK4.
//!
//! The run is cut into segments between consecutive output instants of the same
//! `N`-step grid the RK4 uses, each integrated in the period's local time `[0, T]`
//! (the forcing is `T`-periodic), so stroboscopic points `y(kT)` are hit exactly and the
//! phase `w t` never grows large enough to lose digits.
//!
//! With unilateral contact every switch of the tyre (`F_t = W`) is located and the run
//! split there, so the kink in the right-hand side costs no order.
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

/// The finest relative tolerance DOP853 accepts: ten units of f64 rounding, the bound
/// of Hairer and Wanner's own code (below it the step size shrinks to nothing).
pub const MIN_RTOL: f64 = 10.0 * f64::EPSILON;

impl Dop853Options {
    /// Checks the tolerances: `rtol` in [[`MIN_RTOL`], 1), `atol` finite and > 0.
    pub fn validate(&self) -> Result<()> {
        if !(self.rtol.is_finite() && self.rtol >= MIN_RTOL && self.rtol < 1.0) {
            return Err(QcarError::invalid(
                "rtol",
                self.rtol,
                format!(">= {MIN_RTOL:.1e} (ten units of f64 rounding) and < 1"),
            ));
        }
        if !(self.atol.is_finite() && self.atol > 0.0) {
            return Err(QcarError::invalid("atol", self.atol, "finite and > 0"));
        }
        Ok(())
    }
}

struct QuarterCar {
    coeffs: Coefficients,
    phi0: f64,
    omega: f64,
    /// `phi0 w`, m/s.
    phid_amp: f64,
}

impl System<f64, Extended> for QuarterCar {
    fn system(&self, _t: f64, y: &Extended, dy: &mut Extended) {
        let (s, c) = (self.omega * y[4]).sin_cos();
        let d = self
            .coeffs
            .derivative(&[y[0], y[1], y[2], y[3]], self.phi0 * s, self.phid_amp * c);
        *dy = Extended::from([d[0], d[1], d[2], d[3], 1.0]);
    }
}

/// One DOP853 integration over part of a period, in the period's local time.
struct Segment<'a> {
    coeffs: Coefficients,
    phi0: f64,
    omega: f64,
    /// `phi0 w`, m/s.
    phid_amp: f64,
    opts: &'a Dop853Options,
    /// The runaway bound on |x1|, |x2| (m).
    limit: f64,
    /// With unilateral contact, switches are looked for on pieces at most this long (s):
    /// the step of the grid.
    check_step: f64,
}

/// Bisection-and-secant steps allowed to locate one contact switch.
const MAX_EVENT_ITERATIONS: usize = 200;

impl Segment<'_> {
    /// The state at local time `b` from `y` at `a`, with one DOP853 run; `Err` with the
    /// solver's message, or a runaway state (which the caller flags).
    fn run(&self, y: &State, a: f64, b: f64) -> std::result::Result<State, String> {
        if b <= a {
            return Ok(*y);
        }
        let sys = QuarterCar {
            coeffs: self.coeffs,
            phi0: self.phi0,
            omega: self.omega,
            phid_amp: self.phid_amp,
        };
        let mut solver = ode_solvers::Dop853::from_param(
            sys,
            a,
            b,
            b - a,
            Extended::from([y[0], y[1], y[2], y[3], a]),
            self.opts.rtol,
            self.opts.atol,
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
        match (outcome, end) {
            (Ok(_), Some(s)) => Ok(s),
            // A runaway state is the caller's to flag, whatever the solver said.
            (Err(_), Some(s)) if is_runaway(&s, self.limit) => Ok(s),
            (Err(e), _) => Err(e.to_string()),
            (Ok(_), None) => Err("the solver returned no state".into()),
        }
    }

    /// `F_t - W` (N, before any clamp) at local time `t` and state `y`: its sign change
    /// is a contact switch.
    fn switch(&self, t: f64, y: &State) -> f64 {
        let (s, c) = (self.omega * t).sin_cos();
        self.coeffs
            .free_tyre_force(y, self.phi0 * s, self.phid_amp * c)
            - self.coeffs.wheel_load
    }

    /// The state at `b` from `y` at `a`. With unilateral contact the segment is cut into
    /// pieces of at most `check_step`, and a switch inside a piece (a sign change of
    /// [`Segment::switch`] between its ends) is located and the run split there.
    fn across(&self, y: &State, a: f64, b: f64) -> std::result::Result<State, String> {
        if !self.coeffs.unilateral {
            return self.run(y, a, b);
        }
        let pieces = ((b - a) / self.check_step).round().max(1.0) as u64;
        let mut state = *y;
        for p in 0..pieces {
            let from = a + (b - a) * p as f64 / pieces as f64;
            let to = if p + 1 == pieces {
                b
            } else {
                a + (b - a) * (p + 1) as f64 / pieces as f64
            };
            state = self.piece(&state, from, to)?;
            if is_runaway(&state, self.limit) {
                break;
            }
        }
        Ok(state)
    }

    /// One piece of [`Segment::across`]: a switch inside it is located by regula falsi
    /// with bisection safeguards to 1e-14 of the piece, and the run split there, so each
    /// DOP853 run integrates one smooth piece at its full order. (Two switches within one
    /// step of the grid would be missed; the grids used are far finer than the airborne
    /// stretches.)
    fn piece(&self, y: &State, a: f64, b: f64) -> std::result::Result<State, String> {
        let end = self.run(y, a, b)?;
        if is_runaway(&end, self.limit) {
            return Ok(end);
        }
        let (g_a, g_b) = (self.switch(a, y), self.switch(b, &end));
        if (g_a > 0.0) == (g_b > 0.0) || g_a == 0.0 {
            return Ok(end);
        }
        let (mut lo, mut hi, mut g_lo, mut g_hi) = (a, b, g_a, g_b);
        // The bracket is as narrow as the times can be told apart (1e-14 of the piece, or
        // a few ulps of t where that is coarser).
        let tolerance = (1e-14 * (b - a)).max(4.0 * f64::EPSILON * b.abs());
        for iteration in 0..MAX_EVENT_ITERATIONS {
            if hi - lo <= tolerance {
                break;
            }
            // Secant point, with a bisection every third try (regula falsi stalls).
            let secant = lo - g_lo * (hi - lo) / (g_hi - g_lo);
            let t = if iteration % 3 == 2 || !(secant > lo && secant < hi) {
                0.5 * (lo + hi)
            } else {
                secant
            };
            if t <= lo || t >= hi {
                break;
            }
            let at = self.run(y, a, t)?;
            if is_runaway(&at, self.limit) {
                return Ok(at);
            }
            let g = self.switch(t, &at);
            if (g > 0.0) == (g_lo > 0.0) {
                (lo, g_lo) = (t, g);
            } else {
                (hi, g_hi) = (t, g);
            }
        }
        let at_switch = self.run(y, a, hi)?;
        if is_runaway(&at_switch, self.limit) {
            return Ok(at_switch);
        }
        self.run(&at_switch, hi, b)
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
    opts.validate()?;
    let n = steps_per_period as u64;
    let every = every.max(1);
    let period = exc.period();
    let h_grid = period / n as f64;
    let coeffs = Coefficients::from(params);
    let limit = params.runaway_limit();
    let (phi0, omega, phid_amp) = (exc.phi0, exc.omega(), exc.velocity_amplitude());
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
            let segment = Segment {
                coeffs,
                phi0,
                omega,
                phid_amp,
                opts,
                limit,
                check_step: h_grid,
            };
            let fail = |e: String| {
                QcarError::Integration(format!(
                    "DOP853, period {k}, t = {} s: {e}",
                    k as f64 * period + a
                ))
            };
            let runaway = |s: &State| is_runaway(s, limit);
            match segment.across(y, a, b) {
                Ok(s) if !runaway(&s) => *y = s,
                Ok(_) => return Ok(MemberStatus::Diverged { period: k }),
                Err(e) => return Err(fail(e)),
            }
            let g = k * n + i;
            if g.is_multiple_of(every) {
                let (s, c) = (omega * b).sin_cos();
                observer.step(g - 1, y, phi0 * s, phid_amp * c);
            }
            i_prev = i;
        }
        observer.period_end(k + 1, y);
    }
    Ok(MemberStatus::Ok)
}
