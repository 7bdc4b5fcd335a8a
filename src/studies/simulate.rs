//! One quarter car integrated over many forcing periods (`qcar simulate`): its trajectory,
//! every K-th step with the ground input and the derived outputs, its stroboscopic points,
//! and their period and transient. The trajectory goes to a [`RowSink`] as it is made: a
//! CSV file streams it, a [`TrajectoryColumns`] keeps it as a table.

use crate::analysis::{PeriodOptions, StrobeSummary, summarize};
use crate::ensemble::validate_p_max;
use crate::error::{QcarError, Result};
use crate::integrate::dop853::run_dop853;
use crate::integrate::{
    DEFAULT_MIN_STEPS_PER_PERIOD, Dop853Options, ForcingTable, MAX_STEPS_PER_PERIOD, MemberStatus,
    Observer, Rk4Member, default_steps_per_period, slowest_forcing_text,
};
use crate::model::linear::{check_forcing_frequency, check_orbit_start, fastest_mode_hz};
use crate::model::params::{validate_count, validate_state, validate_tolerance};
use crate::model::{Coefficients, Excitation, State, VehicleParams};

use super::StudyProgress;
use super::table::{ColumnValues, STATE_COLUMNS, Table};

/// The columns of a trajectory, `qcar simulate`'s CSV header.
pub const TRAJECTORY_COLUMNS: [&str; 9] = [
    "t_s",
    "x1_m",
    "v1_m_s",
    "x2_m",
    "v2_m_s",
    "phi_m",
    "travel_m",
    "tyre_force_n",
    "body_acc_m_s2",
];

/// One row of a trajectory, in [`TRAJECTORY_COLUMNS`]' order.
pub type TrajectoryRow = [f64; 9];

/// What to integrate.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SimulateSpec {
    /// The vehicle.
    pub vehicle: VehicleParams,
    /// The forcing.
    pub excitation: Excitation,
    /// The state at `t = 0` (m, m/s).
    pub y0: State,
    /// Forcing periods to integrate (>= 1).
    pub periods: u64,
    /// Every `every`-th step is a trajectory row (>= 1).
    pub every: u64,
    /// RK4 steps per forcing period; `None`: `max(400, ceil(60 f_fast / f))`. With
    /// [`SimulateSpec::dop853`] it only sets the output times.
    pub steps_per_period: Option<u32>,
    /// `Some`: the adaptive Dormand-Prince 8(5,3) with these tolerances instead of RK4.
    pub dop853: Option<Dop853Options>,
    /// Period detection on the stroboscopic points.
    pub period_search: PeriodOptions,
    /// Relative distance to the final orbit that ends the transient.
    pub transient_tol: f64,
}

/// The relative tolerance of the adaptive method unless one is given.
pub const DEFAULT_RTOL: f64 = 1e-12;

/// Periods per slice of an RK4 simulation: a stop is looked for between slices.
const SLICE_PERIODS: u64 = 64;

impl Default for SimulateSpec {
    /// `qcar simulate` without flags: the paper's vehicle from rest at 1 Hz and 5 cm for
    /// 200 periods with RK4, every step a row.
    fn default() -> Self {
        SimulateSpec {
            vehicle: VehicleParams::default(),
            excitation: Excitation { phi0: 0.05, f: 1.0 },
            y0: [0.0; 4],
            periods: 200,
            every: 1,
            steps_per_period: None,
            dop853: None,
            period_search: PeriodOptions::default(),
            transient_tol: 1e-3,
        }
    }
}

impl SimulateSpec {
    /// Checks the specification: every check `qcar simulate` makes, before any work.
    pub fn validate(&self) -> Result<()> {
        self.vehicle.validate()?;
        self.excitation.validate()?;
        check_forcing_frequency(&self.vehicle, "f", self.excitation.f)?;
        validate_state("y0", &self.y0)?;
        // A start beyond the divergence bound would write infinite forces into the
        // trajectory's first row: refused like the orbit studies' starts.
        check_orbit_start(&self.vehicle, "y0", &self.y0)?;
        validate_count("periods", self.periods, 1)?;
        validate_count("every", self.every, 1)?;
        validate_p_max(self.period_search.p_max)?;
        validate_tolerance("period_tol", self.period_search.tol)?;
        validate_tolerance("transient_tol", self.transient_tol)?;
        if let Some(opts) = &self.dop853 {
            opts.validate()?;
        }
        self.steps().map(|_| ())
    }

    /// RK4 steps per forcing period, as given or by default.
    pub fn steps(&self) -> Result<u32> {
        if let Some(n) = self.steps_per_period {
            return crate::integrate::checked_steps_per_period("steps_per_period", n.into());
        }
        let f = self.excitation.f;
        let n = default_steps_per_period(&self.vehicle, f, DEFAULT_MIN_STEPS_PER_PERIOD)?;
        if n > MAX_STEPS_PER_PERIOD {
            let fastest = fastest_mode_hz(&self.vehicle)?;
            return Err(QcarError::invalid("f", f, slowest_forcing_text(fastest)));
        }
        Ok(n)
    }

    /// Bytes the run keeps beside its trajectory: the stroboscopic points (a `Vec`, up to
    /// twice its length).
    pub fn kept_bytes(&self) -> u64 {
        self.periods
            .saturating_add(1)
            .saturating_mul(2 * std::mem::size_of::<State>() as u64)
    }

    /// Rows of its trajectory: the start and every `every`-th of its steps.
    pub fn rows(&self) -> Result<u64> {
        let steps = self.periods.saturating_mul(self.steps()?.into());
        Ok(1 + steps / self.every.max(1))
    }
}

/// Where a trajectory's rows go, one at a time.
pub trait RowSink {
    /// Takes one row.
    fn row(&mut self, row: &TrajectoryRow) -> Result<()>;
}

/// A trajectory kept in memory, column by column.
#[derive(Debug, Default)]
pub struct TrajectoryColumns {
    columns: [Vec<f64>; 9],
}

impl RowSink for TrajectoryColumns {
    fn row(&mut self, row: &TrajectoryRow) -> Result<()> {
        for (column, v) in self.columns.iter_mut().zip(row) {
            column.push(*v);
        }
        Ok(())
    }
}

impl TrajectoryColumns {
    /// The trajectory as a table, `qcar simulate`'s CSV.
    pub fn into_table(self) -> Table {
        TRAJECTORY_COLUMNS
            .iter()
            .zip(self.columns)
            .fold(Table::new(), |t, (name, values)| {
                t.with(*name, ColumnValues::Float(values))
            })
    }
}

/// An observer that hands every `every`-th step of a run to a sink as a trajectory row
/// (the start included) and keeps the stroboscopic points.
pub struct Recorder<S> {
    sink: S,
    coeffs: Coefficients,
    every: u64,
    /// Seconds per step.
    h: f64,
    rows: u64,
    strobe: Vec<State>,
    error: Option<QcarError>,
}

impl<S: RowSink> Recorder<S> {
    /// A recorder of `spec`'s run in steps of `steps_per_period`, its first row the start.
    pub fn new(sink: S, spec: &SimulateSpec, steps_per_period: u32) -> Self {
        let exc = &spec.excitation;
        let mut r = Recorder {
            sink,
            coeffs: Coefficients::from(&spec.vehicle),
            every: spec.every.max(1),
            h: exc.period() / f64::from(steps_per_period),
            rows: 0,
            strobe: vec![spec.y0],
            error: None,
        };
        r.write(0.0, &spec.y0, 0.0, exc.velocity_amplitude());
        r
    }

    fn write(&mut self, t: f64, y: &State, phi: f64, phid: f64) {
        if self.error.is_some() {
            return;
        }
        let f = self.coeffs.forces(y, phi, phid);
        let row = [
            t,
            y[0],
            y[1],
            y[2],
            y[3],
            phi,
            f.travel,
            f.tyre_force,
            f.body_acc,
        ];
        match self.sink.row(&row) {
            Ok(()) => self.rows += 1,
            Err(e) => self.error = Some(e),
        }
    }

    /// Rows handed on so far.
    pub fn rows(&self) -> u64 {
        self.rows
    }

    /// The first error of the sink, or the sink and the stroboscopic points `y(kT)`,
    /// `k = 0..`.
    pub fn finish(self) -> Result<(S, Vec<State>)> {
        match self.error {
            Some(e) => Err(e),
            None => Ok((self.sink, self.strobe)),
        }
    }
}

impl<S: RowSink> Observer for Recorder<S> {
    fn step(&mut self, n: u64, y: &State, phi: f64, phid: f64) {
        if (n + 1).is_multiple_of(self.every) {
            self.write((n + 1) as f64 * self.h, y, phi, phid);
        }
    }

    fn period_end(&mut self, _k: u64, y: &State) {
        self.strobe.push(*y);
    }
}

/// An observer seeing the steps and periods of a slice that starts `steps` steps and
/// `periods` periods into the run, as the whole run would number them.
struct Shifted<'a, O> {
    inner: &'a mut O,
    steps: u64,
    periods: u64,
}

impl<O: Observer> Observer for Shifted<'_, O> {
    fn step(&mut self, n: u64, y: &State, phi: f64, phid: f64) {
        self.inner.step(n + self.steps, y, phi, phid);
    }

    fn period_end(&mut self, k: u64, y: &State) {
        self.inner.period_end(k + self.periods, y);
    }
}

/// How a simulation ended.
#[derive(Debug, Clone, PartialEq)]
pub struct Simulation {
    /// Whether it ran to the end or diverged (then in which period).
    pub status: MemberStatus,
    /// RK4 steps per forcing period (the output times' with the adaptive method).
    pub steps_per_period: u32,
    /// The state at the end (or where it diverged).
    pub y_end: State,
    /// The stroboscopic points' period and transient (none found after a divergence).
    pub summary: StrobeSummary,
}

/// Integrates `spec` (checked first), handing its steps to `recorder`; member-steps are
/// counted on `progress`, which can stop the run between slices of 64 periods (RK4).
pub fn simulate<S: RowSink>(
    spec: &SimulateSpec,
    recorder: &mut Recorder<S>,
    progress: &dyn StudyProgress,
) -> Result<Simulation> {
    spec.validate()?;
    let n = spec.steps()?;
    let mut y = spec.y0;
    let status = match &spec.dop853 {
        None => {
            let table = ForcingTable::new(n);
            let member = Rk4Member::new(&spec.vehicle, &spec.excitation, &table);
            // In slices of periods, so that a stop comes between two (each period starts
            // at phase 0 of the table: the slices are the whole run, bit for bit).
            let mut done = 0;
            let mut status = MemberStatus::Ok;
            while done < spec.periods && status == MemberStatus::Ok {
                progress.check_stop()?;
                let slice = SLICE_PERIODS.min(spec.periods - done);
                let mut shifted = Shifted {
                    inner: &mut *recorder,
                    steps: done * u64::from(n),
                    periods: done,
                };
                status = match member.run(&mut y, slice, &mut shifted) {
                    MemberStatus::Diverged { period } => MemberStatus::Diverged {
                        period: period + done,
                    },
                    ok => ok,
                };
                progress.advance(slice * u64::from(n));
                done += slice;
            }
            status
        }
        Some(opts) => {
            progress.check_stop()?;
            run_dop853(
                &spec.vehicle,
                &spec.excitation,
                &mut y,
                n,
                spec.every,
                spec.periods,
                opts,
                &mut *recorder,
            )?
        }
    };
    let summary = match status {
        MemberStatus::Ok => summarize(&recorder.strobe, &spec.period_search, spec.transient_tol),
        _ => StrobeSummary {
            period: None,
            transient: None,
            transient_tol: spec.transient_tol,
        },
    };
    Ok(Simulation {
        status,
        steps_per_period: n,
        y_end: y,
        summary,
    })
}

/// A simulation kept in memory: its trajectory as a table, its stroboscopic points and how
/// it ended.
#[derive(Debug, Clone, PartialEq)]
pub struct Trajectory {
    /// Every `every`-th step, [`TRAJECTORY_COLUMNS`].
    pub table: Table,
    /// `y(kT)`, `k = 0..`.
    pub strobe: Vec<State>,
    /// How it ended.
    pub simulation: Simulation,
}

/// Integrates `spec` into memory (the trajectory as a table): see [`simulate`].
pub fn simulate_to_table(spec: &SimulateSpec, progress: &dyn StudyProgress) -> Result<Trajectory> {
    spec.validate()?;
    let mut recorder = Recorder::new(TrajectoryColumns::default(), spec, spec.steps()?);
    let simulation = simulate(spec, &mut recorder, progress)?;
    let (columns, strobe) = recorder.finish()?;
    Ok(Trajectory {
        table: columns.into_table(),
        strobe,
        simulation,
    })
}

/// Stroboscopic points as a table, `qcar simulate --strobe-out`'s: `k` and the state.
pub fn strobe_points_table(points: &[State]) -> Table {
    let mut t = Table::new().with(
        "k",
        ColumnValues::Int((0..points.len() as i64).collect::<Vec<_>>()),
    );
    for (c, name) in STATE_COLUMNS.iter().enumerate() {
        t = t.with(
            *name,
            ColumnValues::Float(points.iter().map(|p| p[c]).collect()),
        );
    }
    t
}

/// The simulation's outcome as a one-row table: the forcing, the periods, the steps per
/// period, `status` (`ok` or `diverged`), the period in which it diverged, the
/// stroboscopic period and the transient (empty where there is none).
pub fn summary_table(spec: &SimulateSpec, s: &Simulation) -> Table {
    let (status, diverged) = match s.status {
        MemberStatus::Ok => ("ok", None),
        MemberStatus::Diverged { period } => ("diverged", Some(period as i64)),
    };
    Table::new()
        .with("f_hz", ColumnValues::Float(vec![spec.excitation.f]))
        .with("phi0_m", ColumnValues::Float(vec![spec.excitation.phi0]))
        .with("periods", ColumnValues::Int(vec![spec.periods as i64]))
        .with(
            "steps_per_period",
            ColumnValues::Int(vec![s.steps_per_period.into()]),
        )
        .with("status", ColumnValues::Text(vec![status.into()]))
        .with("diverged_period", ColumnValues::OptionalInt(vec![diverged]))
        .with(
            "period",
            ColumnValues::OptionalInt(vec![s.summary.period.map(|p| p as i64)]),
        )
        .with(
            "transient_periods",
            ColumnValues::OptionalInt(vec![s.summary.transient.map(|p| p as i64)]),
        )
}
