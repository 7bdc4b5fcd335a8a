//! Dense frequency x amplitude maps (or frequency x any vehicle parameter): K initial
//! conditions per cell, all cells as one ensemble; per cell the distinct attractors with
//! their periods, amplitudes, basin fractions and stability (the largest Floquet
//! multiplier modulus of a periodic attractor, the largest Lyapunov exponent of every
//! attractor).
//!
//! With [`Seeding::Orbits`] (the default of `qcar map`), each row first continues the
//! period-1 branch in f at its amplitude (`studies::continuation`); every cell then starts
//! members on the stable orbits of that branch at its frequency (refined by Newton), so
//! that no stable branch is missed inside a hysteresis window, and its random states come
//! from a box scaled by those orbits' own extent instead of a fixed multiple of phi0.
//!
//! Cells are independent, so a map splits into shards of whole cells
//! ([`MapSpec::cells`] of a shard); running the shards and merging their cells gives the
//! same cells as running the map whole.

use serde::{Deserialize, Serialize};

use rayon::prelude::*;

use super::continuation::{ContinuationSpec, Parameter, continue_seeds_watched};
use super::orbit::{NEWTON_TOLERANCE, newton, orbit_extremes};
use super::table::{ColumnValues, Table};
use super::{AttractorMapper, IcBox, IcMode, StudyProgress, initial_condition};
use crate::analysis::attractors::Kind;
use crate::analysis::floquet::multipliers;
use crate::backend::Backend;
use crate::ensemble::{Ensemble, Member, RunConfig, Spare, Tangents, axis};
use crate::error::{QcarError, Result};
use crate::integrate::{ForcingTable, Rk4Member};
use crate::model::{
    Coefficients, Excitation, N_OBSERVABLES, State, VEHICLE_PARAM_NAMES, VehicleParams,
    param_column, param_unit,
};

/// One axis of a map.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct AxisSpec {
    /// Smallest value.
    pub min: f64,
    /// Largest value.
    pub max: f64,
    /// Number of values.
    pub n: usize,
    /// Log spacing.
    pub log: bool,
}

impl AxisSpec {
    /// The values of the axis, checked (`name` and `count` name it and its number of
    /// values in errors).
    pub fn values(&self, name: &str, count: &str) -> Result<Vec<f64>> {
        axis(name, count, self.min, self.max, self.n, self.log)
    }
}

/// What the second map axis varies.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum SecondAxis {
    /// The ground amplitude `phi0`, m.
    Amplitude,
    /// A vehicle parameter (by its name, SI units) at fixed `phi0`.
    Parameter {
        /// Name of the parameter (`e_s`, `b_s`, ...).
        name: String,
        /// The ground amplitude of every cell, m.
        phi0: f64,
    },
}

impl SecondAxis {
    /// Column name of the axis in CSV, with its unit (`phi0_m`, `e_s_n_m3`).
    pub fn column(&self) -> String {
        match self {
            SecondAxis::Amplitude => "phi0_m".into(),
            SecondAxis::Parameter { name, .. } => {
                param_column(name).unwrap_or_else(|| name.clone())
            }
        }
    }

    /// Axis label with its unit, for plots (`ground amplitude phi0 [m]`, `e_s [N/m^3]`).
    pub fn label(&self) -> String {
        match self {
            SecondAxis::Amplitude => "ground amplitude phi0 [m]".into(),
            SecondAxis::Parameter { name, .. } => match param_unit(name) {
                Some(unit) => format!("{name} [{unit}]"),
                None => name.clone(),
            },
        }
    }
}

/// Where a map's members start besides the random box.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub enum Seeding {
    /// Random states in the [`IcBox`] only.
    #[default]
    None,
    /// The stable orbits of the row's continuation at the cell's frequency where there are
    /// two or more (at most [`SEED_SLOTS`]), besides the random states; those come from a
    /// box `margin` times the largest displacement amplitude of the stable orbits there
    /// (x1 and x2 each, at least phi0) and `2 pi f` times that in velocity; where no stable
    /// orbit is known, from the [`IcBox`].
    Orbits {
        /// Box half-width over the orbits' displacement amplitude.
        margin: f64,
    },
}

/// Most orbit seeds of a cell (with [`Seeding::Orbits`], where the branch has two or
/// more stable orbits at the cell's frequency; they come on top of the random states).
pub const SEED_SLOTS: usize = 3;

/// Most points of each continuation that seeds a row.
pub const SEED_BRANCH_POINTS: usize = 1500;

/// Periods a representative state of an attractor runs before its Lyapunov window (to
/// align the tangent vector), and the least length of that window.
pub const STABILITY_ALIGN_PERIODS: u64 = 16;
/// See [`STABILITY_ALIGN_PERIODS`].
pub const STABILITY_WINDOW_PERIODS: u64 = 64;

/// A non-periodic attractor whose largest Lyapunov exponent exceeds this many e-folds per
/// forcing period is chaotic; below it, quasi-periodic. (Over the 64-period window the
/// finite-time error of the exponent is about `ln(kappa)/64` per period, `kappa` how
/// unevenly the tangent norm weighs the leading directions: some 0.05 at `kappa` = 20.)
pub const CHAOS_THRESHOLD_PER_PERIOD: f64 = 0.1;

/// What to map.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MapSpec {
    /// The vehicle (the varied parameter, if any, is overridden per row).
    pub vehicle: VehicleParams,
    /// Frequency axis, Hz.
    pub f: AxisSpec,
    /// Second axis.
    pub y: AxisSpec,
    /// What the second axis varies.
    pub second: SecondAxis,
    /// Initial conditions per cell.
    pub ics: usize,
    /// Their placement.
    pub ic_mode: IcMode,
    /// Their box.
    pub ic_box: IcBox,
    /// Steady-state search and attractor matching.
    pub mapper: AttractorMapper,
    /// Orbit seeds (absent in shard files of earlier versions: none).
    #[serde(default)]
    pub seeding: Seeding,
}

/// One attractor of one cell.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CellAttractor {
    /// Label within the cell (0: the lowest periodic branch).
    pub label: usize,
    /// Kind of motion.
    pub kind: Kind,
    /// Random initial conditions that reached it.
    pub count: usize,
    /// Orbit seeds that reached it.
    #[serde(default)]
    pub seeded: usize,
    /// Amplitudes of x1, x2, travel (m), tyre force (N), body acceleration (m/s^2); NaN
    /// for diverged members (stored as null in shard files).
    #[serde(with = "crate::analysis::serde_nan")]
    pub amplitudes: [f64; N_OBSERVABLES],
    /// Fraction of its representative's recorded window with the tyre force over the
    /// wheel load (`F_t > W`; airborne with unilateral contact); `None` where not known
    /// (diverged).
    #[serde(default)]
    pub contact_lost_fraction: Option<f64>,
    /// Largest modulus of its Floquet multipliers (period-K monodromy along its
    /// representative), for periodic attractors.
    #[serde(default)]
    pub max_abs_mu: Option<f64>,
    /// Its largest Lyapunov exponent, 1/s: for a period-K attractor exactly
    /// `ln(max |mu|) / (K T)`; for a non-periodic one the growth of a tangent vector over
    /// [`STABILITY_WINDOW_PERIODS`] (or more) periods.
    #[serde(default)]
    pub lyapunov_1_s: Option<f64>,
}

impl CellAttractor {
    /// For a non-periodic attractor with an exponent, by [`CHAOS_THRESHOLD_PER_PERIOD`]
    /// at the cell's frequency `f`: `chaotic` above it, `quasiperiodic` within it of 0,
    /// `contracting` below minus it (every direction contracts: a periodic orbit longer
    /// than the period search or one still settling); else `None`.
    pub fn motion(&self, f: f64) -> Option<&'static str> {
        match (self.kind, self.lyapunov_1_s) {
            (Kind::NonPeriodic, Some(l)) if l / f > CHAOS_THRESHOLD_PER_PERIOD => Some("chaotic"),
            (Kind::NonPeriodic, Some(l)) if l / f < -CHAOS_THRESHOLD_PER_PERIOD => {
                Some("contracting")
            }
            (Kind::NonPeriodic, Some(_)) => Some("quasiperiodic"),
            _ => None,
        }
    }

    /// The fraction of the cell's random initial conditions that reached it (an estimate
    /// of its basin's share of the box; seeds do not count).
    pub fn fraction(&self, cell: &Cell) -> f64 {
        let total: usize = cell.attractors.iter().map(|a| a.count).sum();
        self.count as f64 / total.max(1) as f64
    }
}

/// The result of one cell.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Cell {
    /// Cell index (`i_y * n_f + i_f`).
    pub index: usize,
    /// Frequency, Hz.
    pub f: f64,
    /// Value of the second axis.
    pub y: f64,
    /// Ground amplitude of the cell, m.
    pub phi0: f64,
    /// Orbit seeds among its members (before its random states).
    #[serde(default)]
    pub seeds: usize,
    /// Attractors, unconverged and diverged groups included, by label.
    pub attractors: Vec<CellAttractor>,
}

impl Cell {
    /// Distinct attractors proper (periodic or non-periodic).
    pub fn attractor_count(&self) -> usize {
        self.attractors
            .iter()
            .filter(|a| a.kind.is_attractor())
            .count()
    }

    /// Largest `amp(x_k)/phi0` over the cell's attractors (`k` = 0 body, 1 wheel).
    pub fn max_transmissibility(&self, k: usize) -> f64 {
        self.attractors
            .iter()
            .filter(|a| a.kind.is_attractor())
            .map(|a| a.amplitudes[k] / self.phi0)
            .fold(f64::NAN, f64::max)
    }

    /// Largest period among the cell's periodic attractors (NaN if none).
    pub fn max_period(&self) -> f64 {
        self.attractors
            .iter()
            .filter_map(|a| a.kind.period())
            .map(|p| p as f64)
            .fold(f64::NAN, f64::max)
    }

    /// The least stable periodic attractor's largest multiplier modulus (NaN if none).
    pub fn max_abs_mu(&self) -> f64 {
        self.attractors
            .iter()
            .filter_map(|a| a.max_abs_mu)
            .fold(f64::NAN, f64::max)
    }

    /// The largest contact-lost fraction over the cell's attractors (the share of the
    /// period with `F_t > W`; NaN if none is known).
    pub fn max_contact_lost_fraction(&self) -> f64 {
        self.attractors
            .iter()
            .filter(|a| a.kind.is_attractor())
            .filter_map(|a| a.contact_lost_fraction)
            .fold(f64::NAN, f64::max)
    }

    /// The largest Lyapunov exponent over the cell's attractors, 1/s (NaN if none).
    pub fn max_lyapunov(&self) -> f64 {
        self.attractors
            .iter()
            .filter(|a| a.kind.is_attractor())
            .filter_map(|a| a.lyapunov_1_s)
            .fold(f64::NAN, f64::max)
    }

    /// Chaotic attractors of the cell ([`CellAttractor::motion`]).
    pub fn chaotic_count(&self) -> usize {
        self.attractors
            .iter()
            .filter(|a| a.motion(self.f) == Some("chaotic"))
            .count()
    }

    /// Initial conditions whose members are of `kind`'s class (`Unconverged`, `Diverged`).
    pub fn count_of(&self, kind: Kind) -> usize {
        self.attractors
            .iter()
            .filter(|a| a.kind == kind)
            .map(|a| a.count)
            .sum()
    }
}

/// The members a map may have in all its shards together (a checked bound: each shard
/// runs at most [`crate::ensemble::MAX_AXIS_POINTS`]).
pub const MAX_MAP_MEMBERS: usize = 1 << 40;

impl MapSpec {
    /// Host bytes a run of `cells` cells of this map holds at its peak: each cell's
    /// members (its initial states and up to [`SEED_SLOTS`] orbit seeds) settling at once,
    /// and its attractor table.
    pub fn host_bytes(&self, cells: u64) -> u64 {
        use std::mem::size_of;
        let members = (self.ics + SEED_SLOTS) as u64;
        let per_cell = members
            .saturating_mul(self.mapper.converge.host_bytes_per_member())
            .saturating_add((size_of::<Cell>() + self.ics * size_of::<CellAttractor>()) as u64);
        cells.saturating_mul(per_cell)
    }

    /// Frequencies and second-axis values, checked.
    pub fn axes(&self) -> Result<(Vec<f64>, Vec<f64>)> {
        let f = self.f.values("f", "nf")?;
        if let Some(&bad) = f.iter().find(|&&v| v <= 0.0) {
            return Err(QcarError::invalid("f_min", bad, "> 0 (Hz)"));
        }
        let y = self.y.values("y", "ny")?;
        Ok((f, y))
    }

    /// Number of cells.
    pub fn cell_count(&self) -> usize {
        self.f.n * self.y.n
    }

    /// Checks everything before any work.
    pub fn validate(&self) -> Result<()> {
        self.vehicle.validate()?;
        let (fs, ys) = self.axes()?;
        // At the base vehicle: a map over a vehicle parameter varies its modes by row.
        if let Some(&f_max) = fs.last() {
            crate::model::linear::check_forcing_frequency(&self.vehicle, "f_max", f_max)?;
        }
        if self.ics == 0 {
            return Err(QcarError::invalid("ics", 0, ">= 1"));
        }
        // Checked products: the members of a map are cells x initial states; a shard runs
        // at most MAX_MEMBERS_PER_RUN of them (see `members_per_run`).
        let members = self
            .f
            .n
            .checked_mul(self.y.n)
            .and_then(|c| c.checked_mul(self.ics))
            .filter(|&m| m <= MAX_MAP_MEMBERS);
        if members.is_none() {
            return Err(QcarError::invalid(
                "ics",
                self.ics,
                format!(
                    "a map of at most 2^40 members in all shards (nf x ny x ics = {} x {} x {} is more)",
                    self.f.n, self.y.n, self.ics
                ),
            ));
        }
        self.ic_box.validate()?;
        if let Seeding::Orbits { margin } = self.seeding
            && !(margin.is_finite() && margin > 0.0)
        {
            return Err(QcarError::invalid("ic_margin", margin, "finite and > 0"));
        }
        self.mapper.validate()?;
        let y_min = ys.first().copied().unwrap_or(self.y.min);
        let mut vehicles = Vec::with_capacity(ys.len());
        match &self.second {
            SecondAxis::Amplitude => super::positive_amplitude("y_min", y_min)?,
            SecondAxis::Parameter { phi0, .. } => super::positive_amplitude("phi0", *phi0)?,
        }
        // Every bound on a vehicle parameter is a lower one: a bad value of the axis shows
        // at its lower end.
        for &y in &ys {
            let (v, _) = self.cell_setup(y)?;
            if let Err(QcarError::InvalidParameter { allowed, .. }) = v.validate() {
                return Err(QcarError::invalid(
                    "y_min",
                    y_min,
                    format!("{allowed} (the second axis is {})", self.second.column()),
                ));
            }
            vehicles.push(v);
        }
        let f_min = self.f.min.min(self.f.max);
        super::converge::check_lowest_frequency(&vehicles, f_min, &self.mapper.converge)?;
        Ok(())
    }

    /// Vehicle and ground amplitude of a row with second-axis value `y`.
    fn cell_setup(&self, y: f64) -> Result<(VehicleParams, f64)> {
        match &self.second {
            SecondAxis::Amplitude => Ok((self.vehicle, y)),
            SecondAxis::Parameter { name, phi0 } => {
                let mut v = self.vehicle;
                let slot = v.field_mut(name).ok_or_else(|| {
                    QcarError::invalid(
                        "y_param",
                        name,
                        format!("one of {}", VEHICLE_PARAM_NAMES.join(", ")),
                    )
                })?;
                *slot = y;
                Ok((v, *phi0))
            }
        }
    }

    /// Cells `[I C / N, (I + 1) C / N)` of shard `I` of `N` (all cells for `(0, 1)`).
    pub fn shard_cells(&self, index: usize, count: usize) -> std::ops::Range<usize> {
        // In u128: index x cells stays exact for any shard count.
        let c = self.cell_count() as u128;
        let at = |k: usize| (k as u128 * c / count.max(1) as u128) as usize;
        at(index)..at(index + 1)
    }
}

/// What a whole map found: cells with coexisting attractors, members unconverged and
/// members diverged.
pub fn summary(cells: &[Cell]) -> (usize, usize, usize) {
    (
        cells.iter().filter(|c| c.attractor_count() > 1).count(),
        cells.iter().map(|c| c.count_of(Kind::Unconverged)).sum(),
        cells.iter().map(|c| c.count_of(Kind::Diverged)).sum(),
    )
}

/// The stable period-1 orbits of one row at each of its frequencies: the row's branch in
/// f (continued over the map's frequency range), each stable stretch that spans a
/// frequency interpolated there (in log f) and refined by Newton at it; a step across a
/// fold from its stable end (the stable orbit may reach the frequency). Per frequency the
/// seeds (at most [`SEED_SLOTS`], distinct) with the largest |x1| and |x2| over their
/// orbits, m. `None` where the continuation fails (the row then has random states only).
pub type RowSeeds = Vec<(Vec<State>, [f64; 2])>;

/// See [`RowSeeds`].
pub fn row_seeds(vehicle: &VehicleParams, phi0: f64, fs: &[f64]) -> Option<RowSeeds> {
    row_seeds_watched(vehicle, phi0, fs, &crate::backend::NoProgress)
}

/// [`row_seeds`], stopping when `progress`'s run is cancelled (its continuations fail,
/// and the row then has no seeds; the study stops at its next check).
fn row_seeds_watched(
    vehicle: &VehicleParams,
    phi0: f64,
    fs: &[f64],
    progress: &dyn StudyProgress,
) -> Option<RowSeeds> {
    let lo = fs.iter().copied().fold(f64::INFINITY, f64::min);
    let hi = fs.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    if !(lo.is_finite() && hi.is_finite() && lo > 0.0) {
        return None;
    }
    // A one-frequency map continues around its frequency.
    let (lo, hi) = if lo < hi {
        (lo, hi)
    } else {
        (lo / 1.1, hi * 1.1)
    };
    let continued = |range: (f64, f64)| {
        continue_seeds_watched(
            &ContinuationSpec {
                vehicle: *vehicle,
                parameter: Parameter::Frequency { phi0 },
                range,
                period: 1,
                start: None,
                steps_per_period: None,
                max_points: SEED_BRANCH_POINTS,
                switch_at_period_doubling: false,
                // Seeds stop at the map's range (a row's multistart finds the rest).
                follow_beyond: 1.0,
            },
            &super::converge::Quiet(progress),
        )
        .ok()
    };
    // From the lowest frequency up; where that branch stops short (extreme amplitudes
    // take many small steps), also from the highest down, so both ends are seeded.
    let up = continued((lo, hi));
    let reached = up
        .as_ref()
        .and_then(|b| b.points.last())
        .is_some_and(|p| p.excitation.f >= hi * (1.0 - 1e-9));
    let down = if reached { None } else { continued((hi, lo)) };
    if up.is_none() && down.is_none() {
        return None;
    }
    let pieces: Vec<&[super::continuation::BranchPoint]> = [&up, &down]
        .into_iter()
        .flatten()
        .map(|b| &b.points[..])
        .collect();
    Some(
        fs.iter()
            .map(|&f| {
                let mut seeds: Vec<State> = Vec::new();
                let mut extent = [0.0f64; 2];
                for pair in pieces.iter().flat_map(|p| p.windows(2)) {
                    let (a, b) = (&pair[0], &pair[1]);
                    let (fa, fb) = (a.excitation.f, b.excitation.f);
                    if (fa - f) * (fb - f) > 0.0 || !(a.is_stable() || b.is_stable()) {
                        continue;
                    }
                    // Between two stable points, their interpolation; where the stretch
                    // ends in a fold between them, the stable end (its orbit may reach f).
                    let t = if !a.is_stable() {
                        1.0
                    } else if !b.is_stable() || fa == fb {
                        0.0
                    } else {
                        (f / fa).ln() / (fb / fa).ln()
                    };
                    let guess: State = std::array::from_fn(|c| {
                        a.fixed_point[c] + t * (b.fixed_point[c] - a.fixed_point[c])
                    });
                    let n = a.steps_per_period.max(b.steps_per_period);
                    let exc = Excitation { phi0, f };
                    let table = ForcingTable::new(n);
                    let member = Rk4Member::new(vehicle, &exc, &table);
                    let Ok((y, mono, residual, _)) =
                        newton(&member, &guess, 1, NEWTON_TOLERANCE, 20)
                    else {
                        continue;
                    };
                    if !(residual <= 1e-8 && multipliers(&mono)[0].norm() < 1.0) {
                        continue;
                    }
                    let scale = y.iter().fold(phi0, |m, v| m.max(v.abs()));
                    let known = seeds.iter().any(|s| {
                        (0..4).map(|c| (s[c] - y[c]).abs()).fold(0.0, f64::max) <= 1e-6 * scale
                    });
                    if known || seeds.len() == SEED_SLOTS {
                        continue;
                    }
                    let e = orbit_extremes(&member, &Coefficients::from(vehicle), &y, 1).extrema;
                    extent[0] = extent[0].max(e.min[0].abs()).max(e.max[0].abs());
                    extent[1] = extent[1].max(e.min[1].abs()).max(e.max[1].abs());
                    seeds.push(y);
                }
                (seeds, extent)
            })
            .collect(),
    )
}

/// Runs the cells `cells` of the map (all of them: `0..spec.cell_count()`).
pub fn run_map(
    backend: &dyn Backend,
    spec: &MapSpec,
    cells: std::ops::Range<usize>,
    progress: &dyn StudyProgress,
) -> Result<Vec<Cell>> {
    spec.validate()?;
    let (fs, ys) = spec.axes()?;
    let nf = fs.len();
    let k = spec.ics;
    let mut ens = Ensemble::new(spec.vehicle);
    let mut row_vehicle = Vec::with_capacity(ys.len());
    let mut row_params = Vec::with_capacity(ys.len());
    for &y in &ys {
        let (v, phi0) = spec.cell_setup(y)?;
        let index = match spec.second {
            SecondAxis::Amplitude => 0,
            SecondAxis::Parameter { .. } => ens.add_vehicle(v),
        };
        row_vehicle.push((index, phi0));
        row_params.push(v);
    }
    // The rows this shard touches, continued in parallel (each is one CPU thread's work).
    let first_row = cells.start / nf;
    let last_row = if cells.is_empty() {
        first_row
    } else {
        (cells.end - 1) / nf + 1
    };
    let seeds: Vec<Option<RowSeeds>> = match spec.seeding {
        Seeding::None => vec![None; last_row - first_row],
        Seeding::Orbits { .. } => {
            progress.phase("rows seeded", (last_row - first_row) as u64);
            (first_row..last_row)
                .into_par_iter()
                .map(|r| {
                    let seeds = row_seeds_watched(&row_params[r], row_vehicle[r].1, &fs, progress);
                    progress.advance(1);
                    seeds
                })
                .collect()
        }
    };
    let mut sizes = Vec::with_capacity(cells.len());
    for c in cells.clone() {
        let (i_f, i_y) = (c % nf, c / nf);
        let (vehicle, phi0) = row_vehicle[i_y];
        let f = fs[i_f];
        let row = seeds[i_y - first_row].as_ref();
        let (orbits, extent) = row.map_or((&[][..], [0.0; 2]), |r| (&r[i_f].0[..], r[i_f].1));
        let half = match spec.seeding {
            Seeding::Orbits { margin } if !orbits.is_empty() => {
                let w = std::f64::consts::TAU * f;
                let (a1, a2) = (extent[0].max(phi0), extent[1].max(phi0));
                [margin * a1, margin * w * a1, margin * a2, margin * w * a2]
            }
            _ => spec.ic_box.half_widths(phi0, f),
        };
        let excitation = Excitation { phi0, f };
        // Seeds where the branch has several stable orbits at f (a hysteresis window):
        // elsewhere the random states find the one.
        let seeded = if orbits.len() > 1 { orbits } else { &[][..] };
        for y0 in seeded {
            ens.members.push(Member {
                excitation,
                y0: *y0,
                vehicle,
            });
        }
        for j in 0..k {
            ens.members.push(Member {
                excitation,
                y0: initial_condition(spec.ic_mode, &half, c as u64, j, k),
                vehicle,
            });
        }
        sizes.push(seeded.len() + k);
    }
    if ens.is_empty() {
        return Ok(Vec::new());
    }
    progress.phase("members settled", ens.len() as u64);
    let groups = spec
        .mapper
        .map_sized_groups(backend, &ens, &sizes, progress)?;
    let mut cells_out: Vec<Cell> = cells
        .clone()
        .zip(&groups)
        .zip(&sizes)
        .map(|((c, (mapped, _)), &size)| {
            let (i_f, i_y) = (c % nf, c / nf);
            let seeds = size - k;
            Cell {
                index: c,
                f: fs[i_f],
                y: ys[i_y],
                phi0: row_vehicle[i_y].1,
                seeds,
                attractors: mapped
                    .attractors
                    .iter()
                    .map(|a| {
                        let seeded = mapped.labels[..seeds]
                            .iter()
                            .filter(|&&l| l == a.label)
                            .count();
                        CellAttractor {
                            label: a.label,
                            kind: a.kind,
                            count: a.count - seeded,
                            seeded,
                            amplitudes: a.amplitudes,
                            contact_lost_fraction: Some(a.contact_lost_fraction)
                                .filter(|v| v.is_finite()),
                            max_abs_mu: None,
                            lyapunov_1_s: None,
                        }
                    })
                    .collect(),
            }
        })
        .collect();
    stability(
        backend,
        spec,
        &ens,
        &sizes,
        &groups,
        &mut cells_out,
        progress,
    )?;
    Ok(cells_out)
}

/// The stability of every attractor of every cell: its representative's settled state is
/// integrated again with tangents ([`STABILITY_ALIGN_PERIODS`] to align the Lyapunov
/// vector, then a window of at least [`STABILITY_WINDOW_PERIODS`] and `K` periods), one
/// ensemble per period `K`: the monodromy of the last `K` periods gives the multipliers of
/// a period-K attractor, the window the largest Lyapunov exponent of any.
fn stability(
    backend: &dyn Backend,
    spec: &MapSpec,
    ens: &Ensemble,
    sizes: &[usize],
    groups: &[(super::Mapped, Vec<super::SteadyState>)],
    cells: &mut [Cell],
    progress: &dyn StudyProgress,
) -> Result<()> {
    // (period, cell, attractor, member)
    let mut todo: Vec<(usize, usize, usize, Member)> = Vec::new();
    let mut offset = 0;
    for (g, ((mapped, states), &size)) in groups.iter().zip(sizes).enumerate() {
        let first = offset;
        offset += size;
        for (a, att) in mapped.attractors.iter().enumerate() {
            let period = match att.kind {
                Kind::Periodic(p) => p,
                Kind::NonPeriodic => 1,
                Kind::Unconverged | Kind::Diverged => continue,
            };
            let r = att.representative;
            let Some(state) = states.get(r) else {
                continue;
            };
            let template = &ens.members[first + r];
            todo.push((
                period,
                g,
                a,
                Member {
                    y0: state.final_state,
                    ..*template
                },
            ));
        }
    }
    todo.sort_by_key(|t| t.0);
    let converge = &spec.mapper.converge;
    let mut spare = Spare::default();
    for chunk in todo.chunk_by(|a, b| a.0 == b.0) {
        let period = chunk[0].0 as u64;
        let run_ens = Ensemble {
            vehicles: ens.vehicles.clone(),
            members: chunk.iter().map(|t| t.3).collect(),
        };
        let config = RunConfig {
            steps: converge.steps,
            transient_periods: STABILITY_ALIGN_PERIODS,
            record_periods: STABILITY_WINDOW_PERIODS.div_ceil(period) * period,
            strobe_keep: 1,
            precision: converge.precision,
            tangents: Tangents {
                monodromy: true,
                monodromy_periods: period as u32,
                lyapunov: true,
            },
        };
        let result = backend.run_reusing(
            &run_ens,
            &config,
            &super::converge::Quiet(progress),
            &mut spare,
        )?;
        for (i, &(_, g, a, _)) in chunk.iter().enumerate() {
            let cell_f = cells[g].f;
            let att = &mut cells[g].attractors[a];
            if att.kind.period().is_some() {
                // A periodic orbit's exponent is exactly its leading multiplier's growth
                // rate; the finite window's estimate would carry an error of ln(kappa)/t.
                att.max_abs_mu = result.monodromy(i).map(|m| multipliers(m)[0].norm());
                att.lyapunov_1_s = att
                    .max_abs_mu
                    .filter(|mu| *mu > 0.0)
                    .map(|mu| mu.ln() * cell_f / period as f64);
            } else {
                att.lyapunov_1_s = result.lyapunov(i).filter(|l| l.is_finite());
            }
        }
        spare.keep(result);
    }
    Ok(())
}

/// The columns that place a cell: its frequency, the second axis's value when that is a
/// vehicle parameter, and its amplitude (`rows` repeats each cell as often as it has rows).
fn place(table: Table, spec: &MapSpec, rows: &[&Cell]) -> Table {
    let float = |f: &dyn Fn(&Cell) -> f64| ColumnValues::Float(rows.iter().map(|c| f(c)).collect());
    let mut t = table.with("f_hz", float(&|c| c.f));
    if let SecondAxis::Parameter { .. } = spec.second {
        t = t.with(spec.second.column(), float(&|c| c.y));
    }
    t.with("phi0_m", float(&|c| c.phi0))
}

/// A value that may be undefined (NaN) as an absent one.
fn defined(v: f64) -> Option<f64> {
    (!v.is_nan()).then_some(v)
}

/// The cells of a map as a table, the cells CSV's: one row per cell (in the order given),
/// its grid indices and place, the number of attractors (`> 1`: hysteresis), the largest
/// period, transmissibilities, `max_abs_mu`, `max_lyapunov_1_s` and contact-loss share of
/// its attractors (absent where none applies), and its unconverged, diverged and chaotic
/// counts.
pub fn cells_table(spec: &MapSpec, cells: &[Cell]) -> Table {
    use ColumnValues::{Int, OptionalFloat};
    let nf = spec.f.n.max(1);
    let int = |f: &dyn Fn(&Cell) -> usize| Int(cells.iter().map(|c| f(c) as i64).collect());
    let optional =
        |f: &dyn Fn(&Cell) -> f64| OptionalFloat(cells.iter().map(|c| defined(f(c))).collect());
    let rows: Vec<&Cell> = cells.iter().collect();
    let t = Table::new()
        .with("cell", int(&|c| c.index))
        .with("i_f", int(&|c| c.index % nf))
        .with("i_y", int(&|c| c.index / nf));
    place(t, spec, &rows)
        .with("n_attractors", int(&|c| c.attractor_count()))
        .with("max_period", optional(&|c| c.max_period()))
        .with(
            "max_transmissibility_x1",
            optional(&|c| c.max_transmissibility(0)),
        )
        .with(
            "max_transmissibility_x2",
            optional(&|c| c.max_transmissibility(1)),
        )
        .with("n_unconverged", int(&|c| c.count_of(Kind::Unconverged)))
        .with("n_diverged", int(&|c| c.count_of(Kind::Diverged)))
        .with("max_abs_mu", optional(&|c| c.max_abs_mu()))
        .with("max_lyapunov_1_s", optional(&|c| c.max_lyapunov()))
        .with("n_chaotic", int(&|c| c.chaotic_count()))
        .with(
            "max_contact_lost_fraction",
            optional(&|c| c.max_contact_lost_fraction()),
        )
}

/// The attractors of a map's cells as a table, the attractors CSV's: one row per (cell,
/// attractor), with its label, kind, period, count and basin fraction (over the cell's
/// random initial states), seeds that reached it, amplitudes, transmissibilities, its
/// multipliers' largest modulus and Lyapunov exponent, motion and contact-loss share.
pub fn attractors_table(spec: &MapSpec, cells: &[Cell]) -> Table {
    use ColumnValues::{Float, Int, OptionalFloat, OptionalInt, Text};
    let pairs: Vec<(&Cell, &CellAttractor)> = cells
        .iter()
        .flat_map(|c| c.attractors.iter().map(move |a| (c, a)))
        .collect();
    let rows: Vec<&Cell> = pairs.iter().map(|(c, _)| *c).collect();
    let int =
        |f: &dyn Fn(&CellAttractor) -> usize| Int(pairs.iter().map(|(_, a)| f(a) as i64).collect());
    let float = |f: &dyn Fn(&Cell, &CellAttractor) -> f64| {
        Float(pairs.iter().map(|(c, a)| f(c, a)).collect())
    };
    let optional = |f: &dyn Fn(&CellAttractor) -> Option<f64>| {
        OptionalFloat(pairs.iter().map(|(_, a)| f(a)).collect())
    };
    let mut t = place(
        Table::new().with(
            "cell",
            Int(pairs.iter().map(|(c, _)| c.index as i64).collect()),
        ),
        spec,
        &rows,
    )
    .with("label", int(&|a| a.label))
    .with(
        "attractor",
        Text(
            pairs
                .iter()
                .map(|(_, a)| a.kind.label().to_string())
                .collect(),
        ),
    )
    .with(
        "period",
        OptionalInt(
            pairs
                .iter()
                .map(|(_, a)| a.kind.period().map(|p| p as i64))
                .collect(),
        ),
    )
    .with("count", int(&|a| a.count))
    .with("basin_fraction", float(&|c, a| a.fraction(c)))
    .with("seeded", int(&|a| a.seeded));
    for (k, name) in super::table::amplitude_columns().into_iter().enumerate() {
        t = t.with(name, float(&|_, a| a.amplitudes[k]));
    }
    t.with(
        "transmissibility_x1",
        float(&|c, a| a.amplitudes[0] / c.phi0),
    )
    .with(
        "transmissibility_x2",
        float(&|c, a| a.amplitudes[1] / c.phi0),
    )
    .with("max_abs_mu", optional(&|a| a.max_abs_mu))
    .with("lyapunov_1_s", optional(&|a| a.lyapunov_1_s))
    .with(
        "motion",
        Text(
            pairs
                .iter()
                .map(|(c, a)| a.motion(c.f).unwrap_or_default().to_string())
                .collect(),
        ),
    )
    .with(
        "contact_lost_fraction",
        optional(&|a| a.contact_lost_fraction),
    )
}
