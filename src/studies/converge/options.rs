//! How steady states are found ([`ConvergeOptions`]), the check before work that they can
//! be found down to a study's lowest frequency, and what a member's steady state is.

use crate::analysis::PeriodOptions;
use crate::analysis::attractors::{Features, Kind};
use crate::ensemble::{Ensemble, MAX_STROBE_KEEP, Plan, Precision, RunConfig, StepRule};
use crate::error::{QcarError, Result};
use crate::model::{Excitation, N_OBSERVABLES, State, VehicleParams};

/// How steady states are found.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct ConvergeOptions {
    /// Steps per forcing period.
    pub steps: StepRule,
    /// Precision of the runs.
    pub precision: Precision,
    /// Periods integrated before the first chunk.
    pub transient_periods: u64,
    /// Periods per chunk; amplitudes are compared between consecutive chunks.
    pub chunk_periods: u64,
    /// Periods at the end of each chunk over which minima and maxima are taken.
    pub record_periods: u64,
    /// Period budget per member; beyond it the member is unconverged.
    pub max_periods: u64,
    /// Relative change of every minimum and maximum between chunks below which a member
    /// has converged; `None`: 1e-7 in f64, 1e-4 in f32.
    pub amplitude_tol: Option<f64>,
    /// Largest period looked for.
    pub p_max: usize,
    /// Period-detection tolerance; `None`: the precision's default (1e-6, 1e-4).
    pub period_tol: Option<f64>,
    /// Relative amplitude change between chunks below which a member without a period
    /// counts as converged (quasi-periodic or chaotic motion never repeats exactly).
    pub nonperiodic_tol: f64,
    /// Members near a periodic orbit jump to it by Newton's method (see the module's
    /// documentation); `false`: every transient is integrated to its end.
    #[serde(default = "newton_default")]
    pub newton: bool,
}

fn newton_default() -> bool {
    true
}

/// Stroboscopic points that repeat within these relative tolerances (over the window of
/// period detection) mark a member near enough to a periodic orbit to try Newton's method:
/// its first try within the first, and after a try that found no orbit to jump to, one
/// more within the second. (Trying early is cheap, but a try that fails for being too far
/// must not cost the member the jump it would get nearer the orbit: from 1e-2 alone a
/// 100 x 50 map took 24 s instead of 18 s.)
pub const NEWTON_START_TOLS: [f64; 2] = [1e-2, 1e-3];

/// Largest distance, relative to the member's state, of the orbit it may jump to: the
/// orbit must be the one the member is already closing in on.
pub const NEWTON_JUMP_TOL: f64 = 1e-2;

impl Default for ConvergeOptions {
    fn default() -> Self {
        ConvergeOptions {
            steps: StepRule::default(),
            precision: Precision::F64,
            transient_periods: 64,
            chunk_periods: 64,
            record_periods: 16,
            max_periods: 8192,
            amplitude_tol: None,
            p_max: 16,
            period_tol: None,
            nonperiodic_tol: 5e-2,
            newton: true,
        }
    }
}

impl ConvergeOptions {
    /// Host bytes one member of [`converge`] holds at its peak: a chunk's run (its kept
    /// points, `4 p_max`), its state, count, last amplitudes and jumps tried, its steady state with
    /// an orbit of up to `p_max` points (twice: the chunk's and the result's), and, beside the
    /// chunk's run, a Newton jump's run and search (`jumps`).
    pub fn host_bytes_per_member(&self) -> u64 {
        use std::mem::size_of;
        let run = RunConfig {
            steps: self.steps,
            transient_periods: self.chunk_periods,
            record_periods: self.record_periods,
            strobe_keep: (4 * self.p_max).max(1),
            precision: self.precision,
            tangents: Default::default(),
        };
        let orbit = (self.p_max as u64).saturating_mul(size_of::<State>() as u64);
        run.host_bytes_per_member()
            .saturating_add(
                // State, period count, last amplitudes, its jumps tried.
                (size_of::<State>() + 8 + size_of::<Option<Previous>>() + size_of::<usize>())
                    as u64
                    + size_of::<Option<SteadyState>>() as u64,
            )
            .saturating_add(orbit.saturating_mul(2))
            .saturating_add(super::jumps::host_bytes_per_candidate())
    }

    /// The amplitude tolerance in effect.
    pub fn amplitude_tolerance(&self) -> f64 {
        self.amplitude_tol.unwrap_or(match self.precision {
            Precision::F64 => 1e-7,
            Precision::F32 => 1e-4,
        })
    }

    /// Period detection settings in effect.
    pub fn period_options(&self) -> PeriodOptions {
        PeriodOptions {
            p_max: self.p_max,
            tol: self
                .period_tol
                .unwrap_or_else(|| self.precision.period_tolerance()),
            window: 4 * self.p_max,
        }
    }

    /// Checks the settings.
    pub fn validate(&self) -> Result<()> {
        if self.chunk_periods < 1 {
            return Err(QcarError::invalid(
                "chunk_periods",
                self.chunk_periods,
                ">= 1",
            ));
        }
        if self.record_periods < 1 || self.record_periods > self.chunk_periods {
            return Err(QcarError::invalid(
                "record_periods",
                self.record_periods,
                format!(">= 1 and <= chunk_periods = {}", self.chunk_periods),
            ));
        }
        // The last 4 p_max stroboscopic points are kept for period detection.
        let most_p = MAX_STROBE_KEEP / 4;
        if !(1..=most_p).contains(&self.p_max) {
            return Err(QcarError::invalid(
                "p_max",
                self.p_max,
                format!(">= 1 and <= {most_p}"),
            ));
        }
        if (self.record_periods as usize) < self.p_max {
            return Err(QcarError::invalid(
                "record_periods",
                self.record_periods,
                format!(
                    ">= p_max = {} (the window must hold a whole orbit)",
                    self.p_max
                ),
            ));
        }
        // The first run is the transient and a chunk; period indices travel as u32.
        let first = self
            .transient_periods
            .checked_add(self.chunk_periods)
            .filter(|&p| p < u32::MAX as u64)
            .ok_or_else(|| {
                QcarError::invalid(
                    "transient_periods",
                    self.transient_periods,
                    format!("< {} - chunk_periods = {}", u32::MAX, self.chunk_periods),
                )
            })?;
        if self.max_periods < first {
            return Err(QcarError::invalid(
                "max_periods",
                self.max_periods,
                format!(">= transient_periods + chunk_periods = {first}"),
            ));
        }
        for (name, tol) in [
            ("amplitude_tol", self.amplitude_tolerance()),
            ("period_tol", self.period_options().tol),
            ("nonperiodic_tol", self.nonperiodic_tol),
        ] {
            if !(tol.is_finite() && tol > 0.0 && tol < 1.0) {
                return Err(QcarError::invalid(name, tol, "> 0 and < 1"));
            }
        }
        Ok(())
    }
}

/// Checks before any work that the steady-state search can run members of `vehicles`
/// down to `f_min` (Hz): the step rule must not ask for more steps per period than the
/// engines take.
pub fn check_lowest_frequency(
    vehicles: &[VehicleParams],
    f_min: f64,
    opts: &ConvergeOptions,
) -> Result<()> {
    let config = RunConfig {
        steps: opts.steps,
        transient_periods: 0,
        record_periods: 1,
        strobe_keep: 1,
        precision: opts.precision,
        tangents: Default::default(),
    };
    for v in vehicles {
        let mut probe = Ensemble::new(*v);
        probe.push(
            Excitation {
                phi0: 0.0,
                f: f_min,
            },
            [0.0; 4],
        );
        Plan::new(&probe, &config)?;
    }
    Ok(())
}

/// A member's steady state.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct SteadyState {
    /// Kind, orbit and extremes.
    pub features: Features,
    /// State at the end (phase 0), for continuation.
    pub final_state: State,
    /// Periods integrated.
    pub periods: u64,
    /// Steps per period used.
    pub steps_per_period: u32,
    /// For a diverged member, the 0-based period (counted over all its chunks).
    pub diverged_in_period: Option<u64>,
}

/// Extremes and kind of a member's previous chunk.
pub(super) type Previous = ([f64; N_OBSERVABLES], [f64; N_OBSERVABLES], Kind);
