//! Stroboscopic maps of one or a few members over many periods (the paper's Figs. 6-9),
//! and the time series behind them (Figs. 4-5).

use super::table::{ColumnValues, Table};
use crate::analysis::{PeriodOptions, StrobeSummary, summarize};
use crate::backend::{Backend, NoProgress};
use crate::ensemble::{Ensemble, MAX_STROBE_KEEP, Precision, RunConfig, StepRule};
use crate::error::{QcarError, Result};
use crate::integrate::{ForcingTable, MemberStatus, Observer, Rk4Member};
use crate::model::{Coefficients, Excitation, State, VehicleParams};

/// What to strobe.
#[derive(Debug, Clone, PartialEq)]
pub struct StrobeSpec {
    /// The vehicle.
    pub vehicle: VehicleParams,
    /// The forcing.
    pub excitation: Excitation,
    /// Initial states, one member each.
    pub initial_states: Vec<State>,
    /// Periods to integrate.
    pub periods: u64,
    /// Steps per period.
    pub steps: StepRule,
    /// Precision.
    pub precision: Precision,
    /// Period detection.
    pub period: PeriodOptions,
    /// Tolerance that ends the transient.
    pub transient_tol: f64,
}

impl Default for StrobeSpec {
    /// `qcar strobe` without flags: the paper's vehicle from rest at 1 Hz and 5 cm for
    /// 5000 periods at the default step rule, in f64.
    fn default() -> Self {
        let precision = Precision::F64;
        StrobeSpec {
            vehicle: VehicleParams::default(),
            excitation: Excitation { phi0: 0.05, f: 1.0 },
            initial_states: vec![[0.0; 4]],
            periods: 5000,
            steps: StepRule::default(),
            precision,
            period: PeriodOptions {
                tol: precision.period_tolerance(),
                ..PeriodOptions::default()
            },
            transient_tol: 1e-3,
        }
    }
}

impl StrobeSpec {
    /// Checks the specification: the vehicle, the forcing, each start, the periods (every
    /// point is kept: fewer than [`MAX_STROBE_KEEP`]) and the period search.
    pub fn validate(&self) -> Result<()> {
        self.vehicle.validate()?;
        self.excitation.validate()?;
        crate::model::linear::check_forcing_frequency(&self.vehicle, "f", self.excitation.f)?;
        if self.initial_states.is_empty() {
            return Err(QcarError::invalid(
                "y0",
                "none",
                "at least one initial state",
            ));
        }
        for y in &self.initial_states {
            crate::model::params::validate_state("y0", y)?;
        }
        crate::model::params::validate_count("periods", self.periods, 1)?;
        if self.periods >= MAX_STROBE_KEEP as u64 {
            return Err(QcarError::invalid(
                "periods",
                self.periods,
                format!("< {MAX_STROBE_KEEP}"),
            ));
        }
        crate::ensemble::validate_p_max(self.period.p_max)?;
        crate::model::params::validate_tolerance("period_tol", self.period.tol)?;
        crate::model::params::validate_tolerance("transient_tol", self.transient_tol)
    }
}

/// One member's stroboscopic map.
#[derive(Debug, Clone, PartialEq)]
pub struct StrobeMember {
    /// `y(kT)`, `k = 0..=P` (fewer after a divergence).
    pub points: Vec<State>,
    /// Period and transient.
    pub summary: StrobeSummary,
    /// Whether it ran away.
    pub status: MemberStatus,
    /// Steps per period used.
    pub steps_per_period: u32,
    /// Share of the last period with `F_t > W` (airborne with unilateral contact; NaN
    /// when it diverged).
    pub contact_lost_fraction: f64,
}

/// Integrates the members and keeps every stroboscopic point.
pub fn run_strobe(backend: &dyn Backend, spec: &StrobeSpec) -> Result<Vec<StrobeMember>> {
    run_strobe_watched(backend, spec, &NoProgress)
}

/// [`run_strobe`], its member-steps counted on `progress` (which may also cancel it).
pub fn run_strobe_watched(
    backend: &dyn Backend,
    spec: &StrobeSpec,
    progress: &dyn crate::backend::Progress,
) -> Result<Vec<StrobeMember>> {
    spec.validate()?;
    let mut ens = Ensemble::new(spec.vehicle);
    for y0 in &spec.initial_states {
        ens.push(spec.excitation, *y0);
    }
    // Every point is kept.
    if spec.periods < 1 || spec.periods >= MAX_STROBE_KEEP as u64 {
        return Err(QcarError::invalid(
            "periods",
            spec.periods,
            format!(">= 1 and < {MAX_STROBE_KEEP}"),
        ));
    }
    let keep = spec.periods as usize + 1;
    let config = RunConfig {
        steps: spec.steps,
        transient_periods: spec.periods.saturating_sub(1),
        record_periods: 1,
        strobe_keep: keep,
        precision: spec.precision,
        tangents: Default::default(),
    };
    let r = backend.run(&ens, &config, progress)?;
    Ok((0..ens.len())
        .map(|i| {
            let points = r.strobe(i).to_vec();
            StrobeMember {
                summary: summarize(&points, &spec.period, spec.transient_tol),
                points,
                status: r.members[i].status,
                steps_per_period: r.members[i].steps_per_period,
                contact_lost_fraction: r.contact_lost_fraction(i),
            }
        })
        .collect())
}

/// Most samples [`time_series`] keeps: a plot 1000 pixels wide shows no more, and the
/// memory stays bounded whatever `--time-periods` asks for.
pub const MAX_TIME_SAMPLES: usize = 1 << 14;

/// Samples `(t s, x1 m, x2 m)` of the reference RK4 trajectory every `every` steps over
/// `periods` periods (Figs. 4-5). When that is more than [`MAX_TIME_SAMPLES`], the samples
/// are reduced to the minimum and the maximum of each of `MAX_TIME_SAMPLES / 2` equal
/// stretches (in that order), so that a plot keeps the envelope (a plain decimation would
/// alias the oscillation into a stroboscopic map).
pub fn time_series(
    vehicle: &VehicleParams,
    exc: &Excitation,
    y0: State,
    steps_per_period: u32,
    periods: u64,
    every: u64,
) -> Vec<(f64, f64, f64)> {
    struct Series {
        every: u64,
        h: f64,
        /// Samples per stretch (1: every sample is kept).
        stretch: u64,
        /// Samples seen so far.
        seen: u64,
        /// The current stretch's first time and its minima and maxima of x1 and x2.
        open: Option<(f64, [f64; 2], [f64; 2])>,
        out: Vec<(f64, f64, f64)>,
    }
    impl Series {
        fn close(&mut self, t_end: f64) {
            if let Some((t0, lo, hi)) = self.open.take() {
                self.out.push((t0, lo[0], lo[1]));
                self.out.push((0.5 * (t0 + t_end), hi[0], hi[1]));
            }
        }
    }
    impl Observer for Series {
        fn step(&mut self, n: u64, y: &State, _phi: f64, _phid: f64) {
            if !(n + 1).is_multiple_of(self.every) {
                return;
            }
            let t = (n + 1) as f64 * self.h;
            if self.stretch == 1 {
                self.out.push((t, y[0], y[2]));
                return;
            }
            let (_, lo, hi) =
                self.open
                    .get_or_insert((t, [f64::INFINITY; 2], [f64::NEG_INFINITY; 2]));
            for (k, v) in [y[0], y[2]].into_iter().enumerate() {
                lo[k] = lo[k].min(v);
                hi[k] = hi[k].max(v);
            }
            self.seen += 1;
            if self.seen.is_multiple_of(self.stretch) {
                self.close(t);
            }
        }
    }
    let table = ForcingTable::new(steps_per_period);
    let member = Rk4Member::new(vehicle, exc, &table);
    let every = every.max(1);
    let samples = periods.saturating_mul(u64::from(steps_per_period)) / every;
    let stretches = (MAX_TIME_SAMPLES / 2) as u64;
    let stretch = if samples < MAX_TIME_SAMPLES as u64 {
        1
    } else {
        samples.div_ceil(stretches)
    };
    let mut s = Series {
        every,
        h: member.step_size(),
        stretch,
        seen: 0,
        open: None,
        out: vec![(0.0, y0[0], y0[2])],
    };
    let mut y = y0;
    member.run(&mut y, periods, &mut s);
    let t_end = periods as f64 * exc.period();
    s.close(t_end);
    s.out
}

/// The sampling mistake behind the paper's "period 4T": RK4 with a step `h = T / ratio`
/// that does not divide the period (`ratio` = 100.25, say), sampled at the step nearest to
/// each `kT`. The samples then drift through four phase offsets and look like four points.
pub fn off_grid_samples(
    vehicle: &VehicleParams,
    exc: &Excitation,
    y0: State,
    ratio: f64,
    periods: u64,
) -> Vec<State> {
    let c = Coefficients::from(vehicle);
    let (phi0, w, pw) = (exc.phi0, exc.omega(), exc.velocity_amplitude());
    let h = exc.period() / ratio;
    let rate = |t: f64, y: &State| {
        let (s, co) = (w * t).sin_cos();
        c.derivative(y, phi0 * s, pw * co)
    };
    let add = |y: &State, a: f64, k: &State| -> State { std::array::from_fn(|i| y[i] + a * k[i]) };
    let mut y = y0;
    let mut out = vec![y0];
    let mut n: u64 = 0;
    for k in 1..=periods {
        let target = (k as f64 * ratio).round() as u64;
        while n < target {
            let t = n as f64 * h;
            let k1 = rate(t, &y);
            let k2 = rate(t + 0.5 * h, &add(&y, 0.5 * h, &k1));
            let k3 = rate(t + 0.5 * h, &add(&y, 0.5 * h, &k2));
            let k4 = rate(t + h, &add(&y, h, &k3));
            y = std::array::from_fn(|i| {
                y[i] + h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i])
            });
            n += 1;
        }
        out.push(y);
    }
    out
}

/// The stroboscopic points `k >= skip` of `members` as a table, the strobe CSV's: one row
/// per member and point, its state `y(kT)`.
pub fn strobe_table(members: &[StrobeMember], skip: usize) -> Table {
    use ColumnValues::{Float, Int};
    let rows: Vec<(usize, usize, &State)> = members
        .iter()
        .enumerate()
        .flat_map(|(i, m)| {
            m.points
                .iter()
                .enumerate()
                .skip(skip)
                .map(move |(k, p)| (i, k, p))
        })
        .collect();
    let mut t = Table::new()
        .with("member", Int(rows.iter().map(|r| r.0 as i64).collect()))
        .with("k", Int(rows.iter().map(|r| r.1 as i64).collect()));
    for (c, name) in crate::studies::table::STATE_COLUMNS.iter().enumerate() {
        t = t.with(*name, Float(rows.iter().map(|r| r.2[c]).collect()));
    }
    t
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A long series keeps at most `MAX_TIME_SAMPLES` points and the extremes of the full
    /// one; a short one keeps every sample.
    #[test]
    fn long_time_series_keep_their_envelope_in_bounded_memory() {
        let (vehicle, exc) = (VehicleParams::default(), Excitation::case_study());
        let n = 708;
        let short = time_series(&vehicle, &exc, [0.0; 4], n, 20, 1);
        assert_eq!(short.len(), 1 + 20 * n as usize);
        let long = time_series(&vehicle, &exc, [0.0; 4], n, 200, 1);
        assert!(long.len() <= MAX_TIME_SAMPLES + 1, "{}", long.len());
        assert!(long.windows(2).all(|w| w[0].0 <= w[1].0), "in time order");
        // The full trajectory's extremes, from an observer of every step.
        struct Extremes([f64; 4]);
        impl Observer for Extremes {
            fn step(&mut self, _n: u64, y: &State, _phi: f64, _phid: f64) {
                self.0 = [
                    self.0[0].min(y[0]),
                    self.0[1].max(y[0]),
                    self.0[2].min(y[2]),
                    self.0[3].max(y[2]),
                ];
            }
        }
        let table = ForcingTable::new(n);
        let member = Rk4Member::new(&vehicle, &exc, &table);
        let mut e = Extremes([0.0, 0.0, 0.0, 0.0]);
        member.run(&mut [0.0; 4], 200, &mut e);
        let lo1 = long.iter().map(|p| p.1).fold(f64::INFINITY, f64::min);
        let hi1 = long.iter().map(|p| p.1).fold(f64::NEG_INFINITY, f64::max);
        let lo2 = long.iter().map(|p| p.2).fold(f64::INFINITY, f64::min);
        let hi2 = long.iter().map(|p| p.2).fold(f64::NEG_INFINITY, f64::max);
        assert_eq!([lo1, hi1, lo2, hi2], e.0);
        // The last stretch ends at the run's end.
        assert!(long.last().unwrap().0 <= 200.0 * exc.period());
    }
}
