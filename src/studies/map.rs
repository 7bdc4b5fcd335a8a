//! Dense frequency x amplitude maps (or frequency x any vehicle parameter): K initial
//! conditions per cell, all cells as one ensemble; per cell the distinct attractors with
//! their periods, amplitudes and basin fractions.
//!
//! Cells are independent, so a map splits into shards of whole cells
//! ([`MapSpec::cells`] of a shard); running the shards and merging their cells gives the
//! same cells as running the map whole.

use serde::{Deserialize, Serialize};

use super::{AttractorMapper, IcBox, IcMode, StudyProgress, initial_condition};
use crate::analysis::attractors::Kind;
use crate::backend::Backend;
use crate::ensemble::{Ensemble, Member, axis};
use crate::error::{QcarError, Result};
use crate::model::{
    Excitation, N_OBSERVABLES, VEHICLE_PARAM_NAMES, VehicleParams, param_column, param_unit,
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
}

/// One attractor of one cell.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CellAttractor {
    /// Label within the cell (0: the lowest periodic branch).
    pub label: usize,
    /// Kind of motion.
    pub kind: Kind,
    /// Initial conditions that reached it.
    pub count: usize,
    /// Amplitudes of x1, x2, travel (m), tyre force (N), body acceleration (m/s^2); NaN
    /// for diverged members (stored as null in shard files).
    #[serde(with = "crate::analysis::serde_nan")]
    pub amplitudes: [f64; N_OBSERVABLES],
}

impl CellAttractor {
    /// The fraction of the cell's initial conditions that reached it.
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

    /// Initial conditions whose members are of `kind`'s class (`Unconverged`, `Diverged`).
    pub fn count_of(&self, kind: Kind) -> usize {
        self.attractors
            .iter()
            .filter(|a| a.kind == kind)
            .map(|a| a.count)
            .sum()
    }
}

impl MapSpec {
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
        let (_, ys) = self.axes()?;
        if self.ics == 0 {
            return Err(QcarError::invalid("ics", 0, ">= 1"));
        }
        self.ic_box.validate()?;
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
        let c = self.cell_count();
        (index * c / count)..((index + 1) * c / count)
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
    for &y in &ys {
        let (v, phi0) = spec.cell_setup(y)?;
        let index = match spec.second {
            SecondAxis::Amplitude => 0,
            SecondAxis::Parameter { .. } => ens.add_vehicle(v),
        };
        row_vehicle.push((index, phi0));
    }
    for c in cells.clone() {
        let (i_f, i_y) = (c % nf, c / nf);
        let (vehicle, phi0) = row_vehicle[i_y];
        let f = fs[i_f];
        let half = spec.ic_box.half_widths(phi0, f);
        for j in 0..k {
            ens.members.push(Member {
                excitation: Excitation { phi0, f },
                y0: initial_condition(spec.ic_mode, &half, c as u64, j, k),
                vehicle,
            });
        }
    }
    if ens.is_empty() {
        return Ok(Vec::new());
    }
    let groups = spec.mapper.map_groups(backend, &ens, k, progress)?;
    Ok(cells
        .zip(groups)
        .map(|(c, (mapped, _))| {
            let (i_f, i_y) = (c % nf, c / nf);
            Cell {
                index: c,
                f: fs[i_f],
                y: ys[i_y],
                phi0: row_vehicle[i_y].1,
                attractors: mapped
                    .attractors
                    .into_iter()
                    .map(|a| CellAttractor {
                        label: a.label,
                        kind: a.kind,
                        count: a.count,
                        amplitudes: a.amplitudes,
                    })
                    .collect(),
            }
        })
        .collect())
}
