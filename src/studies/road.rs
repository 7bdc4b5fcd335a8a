//! `qcar road`: ride comfort and road holding on real roads (docs/model.md, "Road input",
//! "Ride comfort"). One member per (road realisation, speed): ISO 8608 random roads of a
//! class or level, seeded so that every run and every shard draws the same roads, a
//! half-sine bump or pothole, or a measured profile. Each road reaches the integrator as a
//! table of heights and slopes ([`RoadTable`]); each member's ride and road-holding
//! metrics are collected over its recorded window, and summarised per speed by the mean
//! and a 95 % interval over the realisations.
//!
//! The members run on any engine: the f64 reference road integrator (`integrate::road`),
//! the CPU SIMD road kernel or the WGSL road kernel, all reading the same road tables
//! side by side ([`RoadColumns`]) on the same time grids ([`RoadGrid`]).

use rayon::prelude::*;

use super::table::{ColumnValues, Table};
use crate::backend::{Backend, Progress};
use crate::ensemble::Precision;
use crate::ensemble::road::{ROAD_COLUMN_MULTIPLE, RoadGroup, RoadPlan};
use crate::error::{QcarError, Result};
use crate::integrate::MemberStatus;
use crate::integrate::road::{RideMetrics, RoadGrid, road_step};
use crate::model::road::{
    DEFAULT_SPACING, N_MAX, N_MIN, Realisation, RoadColumns, RoadTable, mean_square,
};
use crate::model::{VehicleParams, linear};

/// Where the road comes from.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub enum RoadSource {
    /// ISO 8608 random roads.
    Iso {
        /// `Gd(n0)`, m^3.
        gd0: f64,
        /// The class it was given as (A-H), if any.
        class: Option<char>,
        /// Seed of the phases.
        seed: u64,
        /// Realisations (independent roads).
        realizations: usize,
        /// Harmonics per realisation.
        harmonics: usize,
    },
    /// A half-sine obstacle `height` m high (negative: a pothole), `length` m long, met
    /// [`BUMP_LEAD`] m after the start.
    Bump {
        /// Height, m.
        height: f64,
        /// Length, m.
        length: f64,
    },
    /// A measured profile `x_m, z_m`. Its points are not recorded with the study's
    /// settings (they may be millions): a rerun reads them from the profile file again.
    Profile {
        /// Positions, m.
        #[serde(skip)]
        xs: Vec<f64>,
        /// Heights, m.
        #[serde(skip)]
        zs: Vec<f64>,
    },
}

/// Distance from the start to an obstacle, m: the vehicle rests on a flat road before it.
pub const BUMP_LEAD: f64 = 2.0;
/// A measured profile's points may be at most this far apart, m.
pub const MAX_PROFILE_GAP: f64 = 0.5;

/// How long each member's recorded window is.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub enum RunLength {
    /// This distance, m, at every speed.
    Distance(f64),
    /// This duration, s, at every speed.
    Duration(f64),
}

/// What to run.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct RoadSpec {
    /// The vehicle (contact model included).
    pub vehicle: VehicleParams,
    /// The road.
    pub source: RoadSource,
    /// Speeds, m/s.
    pub speeds: Vec<f64>,
    /// The recorded window.
    pub length: RunLength,
    /// Seconds skipped before recording; `None`: five decay times of the vehicle's
    /// slowest-decaying mode for roads (25 s for the case study), none for an obstacle
    /// (the vehicle starts at rest on a flat road).
    pub transient_s: Option<f64>,
    /// Road table spacing, m.
    pub spacing: f64,
}

/// The most members one run holds.
pub const MAX_MEMBERS: usize = 1 << 20;

/// The slowest speed, m/s (a crawl: the road's content then lies below the body mode).
pub const MIN_SPEED: f64 = 0.1;

/// The finest road table, m (finer than any tyre's contact patch resolves, and it keeps
/// the table's longest road at kilometres).
pub const MIN_SPACING: f64 = 1e-3;

/// The most RK4 steps one member takes (the kernels count steps in 32 bits).
pub const MAX_MEMBER_STEPS: u64 = u32::MAX as u64;

/// The most bytes the speeds' Hermite weights may take (`128 p` bytes a speed).
pub const MAX_WEIGHT_BYTES: u64 = 256 << 20;

impl RoadSpec {
    /// The transient, s.
    pub fn transient(&self) -> Result<f64> {
        if let Some(t) = self.transient_s {
            return Ok(t);
        }
        if matches!(self.source, RoadSource::Bump { .. }) {
            return Ok(0.0);
        }
        let slowest = linear::modes(&self.vehicle)?
            .iter()
            .map(|m| m.zeta * std::f64::consts::TAU * m.f_undamped_hz)
            .fold(f64::INFINITY, f64::min);
        Ok(5.0 / slowest)
    }

    /// The recorded window at `speed`, s.
    pub fn record_seconds(&self, speed: f64) -> f64 {
        match self.length {
            RunLength::Distance(d) => d / speed,
            RunLength::Duration(t) => t,
        }
    }

    /// Road length a run needs at `speed`, m (from its start).
    pub fn needed_length(&self, speed: f64) -> Result<f64> {
        Ok(speed * (self.transient()? + self.record_seconds(speed)))
    }

    /// Road length the longest run needs, m: the largest [`RoadSpec::needed_length`]
    /// over the speeds (the transient computed once).
    fn longest_run(&self) -> Result<f64> {
        let transient = self.transient()?;
        Ok(self
            .speeds
            .iter()
            .map(|&v| v * (transient + self.record_seconds(v)))
            .fold(0.0, f64::max))
    }

    /// The setting to blame for a run too long at `speed`: the transient where it is the
    /// longer part, else the recorded length (`distance` or `duration`), with its value.
    fn longer_part(&self, speed: f64) -> Result<(&'static str, f64)> {
        let transient = self.transient()?;
        if transient > self.record_seconds(speed) {
            return Ok(("transient", transient));
        }
        Ok(match self.length {
            RunLength::Distance(d) => ("distance", d),
            RunLength::Duration(t) => ("duration", t),
        })
    }

    /// Realisations (1 for an obstacle or a profile).
    pub fn realizations(&self) -> usize {
        match self.source {
            RoadSource::Iso { realizations, .. } => realizations,
            _ => 1,
        }
    }

    /// Members: realisations x speeds.
    pub fn member_count(&self) -> usize {
        self.realizations().saturating_mul(self.speeds.len())
    }

    /// The highest spatial frequency of the road's content, cycles/m (for the step).
    fn n_max(&self) -> f64 {
        match &self.source {
            RoadSource::Iso { .. } => N_MAX,
            RoadSource::Bump { length, .. } => (4.0 / length).min(0.25 / self.spacing),
            RoadSource::Profile { .. } => 0.25 / self.spacing,
        }
    }

    /// Checks everything before any work.
    pub fn validate(&self) -> Result<()> {
        self.vehicle.validate()?;
        if self.speeds.is_empty() {
            return Err(QcarError::invalid(
                "speed",
                "none",
                "at least one speed (m/s)",
            ));
        }
        for &v in &self.speeds {
            if !(v.is_finite() && (MIN_SPEED..=100.0).contains(&v)) {
                return Err(QcarError::invalid(
                    "speed",
                    v,
                    format!(">= {MIN_SPEED} and <= 100 (m/s)"),
                ));
            }
        }
        if !(self.spacing.is_finite() && (MIN_SPACING..=0.5).contains(&self.spacing)) {
            return Err(QcarError::invalid(
                "spacing",
                self.spacing,
                format!(">= {MIN_SPACING} and <= 0.5 (m)"),
            ));
        }
        match self.length {
            RunLength::Distance(d) if !(d.is_finite() && d > 0.0) => {
                return Err(QcarError::invalid("distance", d, "finite and > 0 (m)"));
            }
            RunLength::Duration(t) if !(t.is_finite() && t > 0.0) => {
                return Err(QcarError::invalid("duration", t, "finite and > 0 (s)"));
            }
            _ => {}
        }
        if let Some(t) = self.transient_s
            && !(t.is_finite() && t >= 0.0)
        {
            return Err(QcarError::invalid("transient", t, "finite and >= 0 (s)"));
        }
        match &self.source {
            RoadSource::Iso {
                gd0,
                realizations,
                harmonics,
                ..
            } => {
                if !(gd0.is_finite() && *gd0 > 0.0) {
                    return Err(QcarError::invalid("gd0", gd0, "finite and > 0 (m^3)"));
                }
                if !(1..=100_000).contains(realizations) {
                    return Err(QcarError::invalid(
                        "realizations",
                        realizations,
                        ">= 1 and <= 100000",
                    ));
                }
                if !(16..=65_536).contains(harmonics) {
                    return Err(QcarError::invalid(
                        "harmonics",
                        harmonics,
                        ">= 16 and <= 65536",
                    ));
                }
            }
            RoadSource::Bump { height, length } => {
                if !(height.is_finite() && *height != 0.0 && height.abs() <= 1.0) {
                    return Err(QcarError::invalid(
                        "bump",
                        height,
                        "a height H with 0 < |H| <= 1 m (negative: a pothole)",
                    ));
                }
                if !(length.is_finite() && *length >= 2.0 * self.spacing && *length <= 100.0) {
                    return Err(QcarError::invalid(
                        "bump",
                        length,
                        format!(
                            "a length L with {} <= L <= 100 m (two samples of the road table)",
                            2.0 * self.spacing
                        ),
                    ));
                }
            }
            RoadSource::Profile { xs, zs } => {
                crate::model::road::check_profile(xs, zs, MAX_PROFILE_GAP)?;
            }
        }
        if self.member_count() > MAX_MEMBERS {
            return Err(QcarError::invalid(
                "realizations",
                self.realizations(),
                format!("realizations x speeds <= {MAX_MEMBERS}"),
            ));
        }
        // The tables' size before they are built.
        let longest = self.longest_run()?;
        let samples = (longest / self.spacing).ceil() + 2.0;
        if samples > crate::model::road::MAX_TABLE_SAMPLES as f64 {
            let fastest = self.speeds.iter().copied().fold(0.0, f64::max);
            let (field, value) = self.longer_part(fastest)?;
            return Err(QcarError::invalid(
                field,
                value,
                format!(
                    "a run of at most {} m of road at spacing = {} m, transient included ({} m at {fastest} m/s)",
                    crate::error::number(
                        (crate::model::road::MAX_TABLE_SAMPLES as f64 * self.spacing).floor()
                    ),
                    self.spacing,
                    crate::error::number(longest.round()),
                ),
            ));
        }
        let sizes = self.sizes()?;
        for (&speed, &(_, h, transient, record)) in self.speeds.iter().zip(&sizes) {
            let total = transient.saturating_add(record);
            if total > MAX_MEMBER_STEPS {
                let (field, value) = self.longer_part(speed)?;
                return Err(QcarError::invalid(
                    field,
                    value,
                    format!(
                        "a run of at most {MAX_MEMBER_STEPS} RK4 steps per member, transient included (at {speed} m/s it takes {total} steps of {h:.3e} s)"
                    ),
                ));
            }
        }
        let weights = self.weight_bytes()?;
        if weights > MAX_WEIGHT_BYTES {
            return Err(QcarError::invalid(
                "speed",
                format!("{} speeds", self.speeds.len()),
                format!(
                    "speeds whose interpolation weights take at most {} ({} here: slow speeds take many RK4 steps per {} m road sample, each with its weights)",
                    crate::error::bytes(MAX_WEIGHT_BYTES),
                    crate::error::bytes(weights),
                    self.spacing
                ),
            ));
        }
        let mut sorted = self.speeds.clone();
        sorted.sort_by(f64::total_cmp);
        if let Some(w) = sorted.windows(2).find(|w| w[0] == w[1]) {
            return Err(QcarError::invalid(
                "speed",
                w[0],
                "each speed once (the summary is per speed)",
            ));
        }
        if let RoadSource::Profile { xs, .. } = &self.source
            && let (Some(first), Some(last)) = (xs.first(), xs.last())
            && last - first < longest
        {
            return Err(QcarError::invalid(
                "profile",
                format!("{} m long", last - first),
                format!(
                    "at least the {longest:.1} m the run needs at {} m/s (transient included)",
                    self.speeds.iter().copied().fold(0.0, f64::max)
                ),
            ));
        }
        Ok(())
    }

    /// Per speed: steps per sample, the step (s), transient and recorded steps (without
    /// building the grids' weights).
    fn sizes(&self) -> Result<Vec<(u32, f64, u64, u64)>> {
        let transient = self.transient()?;
        let f_fast = linear::fastest_mode_hz(&self.vehicle)?;
        let n_max = self.n_max();
        self.speeds
            .iter()
            .map(|&speed| {
                let (p, h) = RoadGrid::size(speed, self.spacing, road_step(f_fast, speed, n_max))?;
                Ok((
                    p,
                    h,
                    (transient / h).round() as u64,
                    (self.record_seconds(speed) / h).round().max(1.0) as u64,
                ))
            })
            .collect()
    }

    /// The time grid and step counts of each speed.
    pub fn groups(&self) -> Result<Vec<RoadGroup>> {
        let f_fast = linear::fastest_mode_hz(&self.vehicle)?;
        let n_max = self.n_max();
        self.speeds
            .iter()
            .zip(self.sizes()?)
            .map(|(&speed, (_, _, transient_steps, record_steps))| {
                let grid = RoadGrid::new(speed, self.spacing, road_step(f_fast, speed, n_max))?;
                Ok(RoadGroup {
                    transient_steps,
                    record_steps,
                    grid,
                })
            })
            .collect()
    }

    /// RK4 member-steps of the whole run (the work), before anything is built.
    pub fn member_steps(&self) -> Result<u64> {
        let per_road: u64 = self
            .sizes()?
            .iter()
            .map(|&(_, _, t, r)| t.saturating_add(r))
            .fold(0u64, u64::saturating_add);
        Ok(per_road.saturating_mul(self.realizations() as u64))
    }

    /// Bytes of the speeds' Hermite weights (f64).
    pub fn weight_bytes(&self) -> Result<u64> {
        Ok(self
            .sizes()?
            .iter()
            .map(|&(p, ..)| RoadGrid::weight_bytes(p))
            .sum())
    }

    /// Bytes the road tables take (f64, side by side in columns padded to a multiple of
    /// 16), before they are built; while they are built, the tables of each realisation
    /// exist once more.
    pub fn table_bytes(&self) -> Result<u64> {
        let longest = self.longest_run()?;
        let samples = (longest / self.spacing).ceil() as u64 + 3;
        let columns = self.realizations().div_ceil(ROAD_COLUMN_MULTIPLE) * ROAD_COLUMN_MULTIPLE;
        Ok(16 * samples * columns as u64)
    }

    /// The road tables, one per realisation.
    pub fn tables(&self) -> Result<Vec<RoadTable>> {
        let longest = self.longest_run()? + self.spacing;
        match &self.source {
            RoadSource::Iso {
                gd0,
                seed,
                realizations,
                harmonics,
                ..
            } => (0..*realizations as u64)
                .into_par_iter()
                .map(|r| {
                    let road = Realisation::new(*gd0, N_MIN, N_MAX, *harmonics, *seed, r)?;
                    RoadTable::from_realisation(&road, longest, self.spacing)
                })
                .collect(),
            RoadSource::Bump { height, length } => Ok(vec![RoadTable::bump(
                *height,
                *length,
                BUMP_LEAD,
                longest.max(BUMP_LEAD + length + self.spacing),
                self.spacing,
            )?]),
            RoadSource::Profile { xs, zs } => Ok(vec![RoadTable::from_profile(
                xs,
                zs,
                self.spacing,
                MAX_PROFILE_GAP,
            )?]),
        }
    }
}

impl Default for RoadSpec {
    fn default() -> Self {
        RoadSpec {
            vehicle: VehicleParams::default(),
            source: RoadSource::Iso {
                gd0: 256e-6,
                class: Some('C'),
                seed: 1,
                realizations: 8,
                harmonics: 2048,
            },
            speeds: vec![10.0, 20.0, 30.0],
            length: RunLength::Distance(1000.0),
            transient_s: None,
            spacing: DEFAULT_SPACING,
        }
    }
}

/// One member's result.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RoadMemberResult {
    /// Its realisation (0 for an obstacle or a profile).
    pub realization: usize,
    /// Speed, m/s.
    pub speed: f64,
    /// How its run ended.
    pub status: MemberStatus,
    /// Its metrics (NaN when it diverged).
    pub metrics: RideMetrics,
    /// Its RK4 step, s.
    pub step_s: f64,
}

impl RoadResult {
    /// The members as a table, the members CSV's: one row per member (realisation-major),
    /// its status (`ok` or `diverged`), its RK4 step and its metrics ([`METRIC_COLUMNS`];
    /// NaN for a diverged member).
    pub fn members_table(&self) -> Table {
        use ColumnValues::{Float, Int, Text};
        let m = &self.members;
        let mut t = Table::new()
            .with("member", Int((0..m.len() as i64).collect()))
            .with(
                "realization",
                Int(m.iter().map(|m| m.realization as i64).collect()),
            )
            .with("speed_m_s", Float(m.iter().map(|m| m.speed).collect()))
            .with(
                "status",
                Text(
                    m.iter()
                        .map(|m| match m.status {
                            MemberStatus::Ok => "ok".to_string(),
                            MemberStatus::Diverged { .. } => "diverged".to_string(),
                        })
                        .collect(),
                ),
            )
            .with("step_s", Float(m.iter().map(|m| m.step_s).collect()));
        for (k, name) in METRIC_COLUMNS.iter().enumerate() {
            t = t.with(
                *name,
                Float(m.iter().map(|m| metric_values(&m.metrics)[k]).collect()),
            );
        }
        t
    }

    /// The summary as a table, the summary CSV's: per speed the members that finished
    /// (`realizations`) and diverged, and per metric its mean and its 95 % interval
    /// (`_ci95_low`, `_ci95_high`; absent with one realisation).
    pub fn summary_table(&self) -> Table {
        use ColumnValues::{Float, Int, OptionalFloat};
        let s = &self.summary;
        let mut t = Table::new()
            .with("speed_m_s", Float(s.iter().map(|s| s.speed).collect()))
            .with(
                "realizations",
                Int(s.iter().map(|s| s.finished as i64).collect()),
            )
            .with(
                "diverged",
                Int(s.iter().map(|s| s.diverged as i64).collect()),
            );
        let bound = |v: f64| (!v.is_nan()).then_some(v);
        for (k, m) in METRIC_COLUMNS.iter().enumerate() {
            t = t
                .with(
                    format!("{m}_mean"),
                    Float(s.iter().map(|s| s.mean[k]).collect()),
                )
                .with(
                    format!("{m}_ci95_low"),
                    OptionalFloat(s.iter().map(|s| bound(s.low[k])).collect()),
                )
                .with(
                    format!("{m}_ci95_high"),
                    OptionalFloat(s.iter().map(|s| bound(s.high[k])).collect()),
                );
        }
        t
    }
}

/// The metrics in the CSV order, with their column names.
pub const METRIC_COLUMNS: [&str; 8] = [
    "body_acc_rms_m_s2",
    "body_acc_peak_m_s2",
    "a_w_m_s2",
    "tyre_force_rms_n",
    "dlc",
    "travel_rms_m",
    "travel_peak_m",
    "contact_lost_fraction",
];

/// The index of `contact_lost_fraction` in [`METRIC_COLUMNS`].
const CONTACT_LOST: usize = 7;

/// A member's metrics in the order of [`METRIC_COLUMNS`].
pub fn metric_values(m: &RideMetrics) -> [f64; 8] {
    [
        m.body_acc_rms_m_s2,
        m.body_acc_peak_m_s2,
        m.a_w_m_s2,
        m.tyre_force_rms_n,
        m.dlc,
        m.travel_rms_m,
        m.travel_peak_m,
        m.contact_lost_fraction,
    ]
}

/// The realisations' summary at one speed.
#[derive(Debug, Clone, PartialEq)]
pub struct SpeedSummary {
    /// Speed, m/s.
    pub speed: f64,
    /// Members that finished (diverged ones are left out, and counted).
    pub finished: usize,
    /// Members that diverged.
    pub diverged: usize,
    /// Mean of each metric ([`METRIC_COLUMNS`] order).
    pub mean: [f64; 8],
    /// The 95 % confidence interval of each mean, `mean -+ t s / sqrt(R)` with Student's
    /// `t` for `R - 1` degrees of freedom, clipped to the metric's range (every metric is
    /// non-negative, the contact-loss share at most 1; NaN with fewer than two
    /// realisations).
    pub low: [f64; 8],
    /// Its upper end.
    pub high: [f64; 8],
}

/// Student's `t` for a two-sided 95 % interval with `df` degrees of freedom (1..=30 from
/// the table, the normal 1.96 beyond 120, and linear in `1/df` between).
pub fn t_975(df: usize) -> f64 {
    const TABLE: [f64; 30] = [
        12.706, 4.303, 3.182, 2.776, 2.571, 2.447, 2.365, 2.306, 2.262, 2.228, 2.201, 2.179, 2.160,
        2.145, 2.131, 2.120, 2.110, 2.101, 2.093, 2.086, 2.080, 2.074, 2.069, 2.064, 2.060, 2.056,
        2.052, 2.048, 2.045, 2.042,
    ];
    match df {
        0 => f64::NAN,
        1..=30 => TABLE[df - 1],
        _ => {
            // 2.042 at 30, 1.980 at 120, 1.960 at infinity: linear in 1/df.
            let x = 1.0 / df as f64;
            if df >= 120 {
                1.960 + (1.980 - 1.960) * x * 120.0
            } else {
                1.980 + (2.042 - 1.980) * (x - 1.0 / 120.0) / (1.0 / 30.0 - 1.0 / 120.0)
            }
        }
    }
}

/// Everything `qcar road` computed.
#[derive(Debug, Clone, PartialEq)]
pub struct RoadResult {
    /// The members, realisation-major (all speeds of realisation 0 first).
    pub members: Vec<RoadMemberResult>,
    /// Per speed, in the order given.
    pub summary: Vec<SpeedSummary>,
    /// The transient skipped, s.
    pub transient_s: f64,
    /// Bytes of the road tables.
    pub table_bytes: u64,
    /// The engine that ran it, in words.
    pub backend: String,
    /// The precision it ran in.
    pub precision: Precision,
    /// For ISO roads: the RMS height of the realisations' spectrum over the band, m
    /// (`sqrt` of the integral of `Gd`).
    pub road_rms_m: Option<f64>,
}

/// A road study ready to run: its plan for the engines and what the report needs.
#[derive(Debug, Clone)]
pub struct PreparedRoad {
    /// The plan every engine runs.
    pub plan: RoadPlan,
    /// The transient skipped, s.
    pub transient_s: f64,
    /// Bytes of the road tables (f64, side by side).
    pub table_bytes: u64,
}

/// Checks the spec, builds the roads and the time grids (nothing runs yet).
pub fn prepare_road(spec: &RoadSpec, precision: Precision) -> Result<PreparedRoad> {
    spec.validate()?;
    let transient = spec.transient()?;
    let tables = spec.tables()?;
    let groups = spec.groups()?;
    let samples = groups
        .iter()
        .map(|g| g.grid.samples_read(0, g.total_steps()))
        .max()
        .unwrap_or(2);
    let roads = RoadColumns::new(&tables, samples, ROAD_COLUMN_MULTIPLE)?;
    drop(tables);
    let table_bytes = roads.bytes();
    Ok(PreparedRoad {
        plan: RoadPlan::new(&spec.vehicle, roads, groups, precision)?,
        transient_s: transient,
        table_bytes,
    })
}

/// Runs the study on `backend` (`progress` counts member-steps).
pub fn run_road(
    spec: &RoadSpec,
    prepared: &PreparedRoad,
    backend: &dyn Backend,
    progress: &dyn Progress,
) -> Result<RoadResult> {
    let plan = &prepared.plan;
    let run = backend.run_road(plan, progress)?;
    if run.outcomes.len() != plan.members.len() {
        return Err(QcarError::Internal(format!(
            "{} returned {} road outcomes for {} members",
            run.backend,
            run.outcomes.len(),
            plan.members.len()
        )));
    }
    let members: Vec<RoadMemberResult> = plan
        .members
        .iter()
        .zip(&run.outcomes)
        .map(|(m, o)| {
            let g = &plan.groups[m.group];
            RoadMemberResult {
                realization: m.road,
                speed: g.grid.speed,
                status: o.status,
                metrics: o.metrics,
                step_s: g.grid.step,
            }
        })
        .collect();
    let summary = spec
        .speeds
        .iter()
        .map(|&speed| {
            let at: Vec<&RoadMemberResult> = members.iter().filter(|m| m.speed == speed).collect();
            let ok: Vec<[f64; 8]> = at
                .iter()
                .filter(|m| m.status == MemberStatus::Ok)
                .map(|m| metric_values(&m.metrics))
                .collect();
            let r = ok.len();
            let mean: [f64; 8] = std::array::from_fn(|k| {
                if r == 0 {
                    f64::NAN
                } else {
                    ok.iter().map(|v| v[k]).sum::<f64>() / r as f64
                }
            });
            let half: [f64; 8] = std::array::from_fn(|k| {
                if r < 2 {
                    return f64::NAN;
                }
                let var = ok.iter().map(|v| (v[k] - mean[k]).powi(2)).sum::<f64>() / (r - 1) as f64;
                t_975(r - 1) * (var / r as f64).sqrt()
            });
            SpeedSummary {
                speed,
                finished: r,
                diverged: at.len() - r,
                mean,
                // Clipped to what each metric can be: all are non-negative, the
                // contact-loss share at most 1.
                // (`clamp` keeps a NaN, where `max` would turn it into the bound.)
                low: std::array::from_fn(|k| (mean[k] - half[k]).clamp(0.0, f64::INFINITY)),
                high: std::array::from_fn(|k| {
                    let h = mean[k] + half[k];
                    if k == CONTACT_LOST {
                        h.clamp(0.0, 1.0)
                    } else {
                        h
                    }
                }),
            }
        })
        .collect();
    Ok(RoadResult {
        members,
        summary,
        transient_s: prepared.transient_s,
        table_bytes: prepared.table_bytes,
        backend: run.backend,
        precision: run.precision,
        road_rms_m: match spec.source {
            RoadSource::Iso { gd0, .. } => Some(mean_square(gd0, N_MIN, N_MAX).sqrt()),
            _ => None,
        },
    })
}
