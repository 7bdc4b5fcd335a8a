//! Basins of attraction at one forcing `(f, phi0)`: a 2-D slice of initial states, each
//! pixel integrated to its steady state and labelled with its attractor.
//!
//! Pixels are labelled together after all of them have run ([`label_basin`]), so a basin
//! splits into shards of pixel ranges ([`BasinSpec::shard_pixels`]) whose per-pixel
//! steady states merge into exactly the labels of a whole run.

use serde::{Deserialize, Serialize};

use super::table::{ColumnValues, Table};
use super::{AttractorMapper, StudyProgress};
use crate::analysis::attractors::{Attractor, Features, Kind};
use crate::backend::Backend;
use crate::ensemble::Ensemble;
use crate::error::{QcarError, Result};
use crate::model::{Excitation, N_OBSERVABLES, State, VehicleParams};

/// The plane of initial states a basin is drawn in.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum Plane {
    /// Body displacement and velocity.
    X1V1,
    /// Wheel displacement and velocity.
    X2V2,
    /// Body and wheel displacement.
    X1X2,
}

impl Plane {
    /// State components on the horizontal and vertical axes.
    pub fn components(&self) -> (usize, usize) {
        match self {
            Plane::X1V1 => (0, 1),
            Plane::X2V2 => (2, 3),
            Plane::X1X2 => (0, 2),
        }
    }

    /// Axis names with units, as in CSV headers.
    pub fn names(&self) -> (&'static str, &'static str) {
        let names = super::table::STATE_COLUMNS;
        let (a, b) = self.components();
        (names[a], names[b])
    }
}

impl std::str::FromStr for Plane {
    type Err = String;

    fn from_str(s: &str) -> std::result::Result<Self, String> {
        match s {
            "x1:v1" => Ok(Plane::X1V1),
            "x2:v2" => Ok(Plane::X2V2),
            "x1:x2" => Ok(Plane::X1X2),
            other => Err(format!(
                "unknown plane `{other}`; use x1:v1, x2:v2 or x1:x2"
            )),
        }
    }
}

/// What to scan.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct BasinSpec {
    /// The vehicle.
    pub vehicle: VehicleParams,
    /// The forcing.
    pub excitation: Excitation,
    /// Plane of initial states.
    pub plane: Plane,
    /// Horizontal range (SI units of the plane's first coordinate).
    pub x_range: (f64, f64),
    /// Vertical range.
    pub y_range: (f64, f64),
    /// Pixels across and up.
    pub res: (usize, usize),
    /// The initial state's other two coordinates (the plane's entries are ignored).
    pub fixed: State,
    /// Steady-state search and attractor matching.
    pub mapper: AttractorMapper,
}

/// One pixel's steady state.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Pixel {
    /// Pixel index `j * width + i` (row `j = 0` at the bottom).
    pub index: usize,
    /// Kind of motion.
    pub kind: Kind,
    /// Stroboscopic orbit (periodic motion).
    pub orbit: Vec<State>,
    /// Minima of the observables.
    #[serde(with = "crate::analysis::serde_nan")]
    pub min: [f64; N_OBSERVABLES],
    /// Maxima of the observables.
    #[serde(with = "crate::analysis::serde_nan")]
    pub max: [f64; N_OBSERVABLES],
    /// Fraction of the recorded window with `F_t > W` (`None`: diverged).
    #[serde(default)]
    pub contact_lost_fraction: Option<f64>,
}

impl Pixel {
    /// The pixel's steady state as attractor features.
    pub fn features(&self) -> Features {
        Features {
            kind: self.kind,
            orbit: self.orbit.clone(),
            min: self.min,
            max: self.max,
            contact_lost_fraction: self.contact_lost_fraction.unwrap_or(f64::NAN),
        }
    }
}

impl BasinSpec {
    /// Host bytes a run of `pixels` pixels of this basin holds at its peak: each pixel's
    /// member settling, and its result with an orbit of up to `p_max` points.
    pub fn host_bytes(&self, pixels: u64) -> u64 {
        use std::mem::size_of;
        let c = &self.mapper.converge;
        let per_pixel = c
            .host_bytes_per_member()
            .saturating_add(size_of::<Pixel>() as u64)
            .saturating_add((c.p_max * size_of::<State>()) as u64);
        pixels.saturating_mul(per_pixel)
    }

    /// Checks everything before any work.
    pub fn validate(&self) -> Result<()> {
        self.vehicle.validate()?;
        self.excitation.validate()?;
        crate::model::linear::check_forcing_frequency(&self.vehicle, "f", self.excitation.f)?;
        for (axis, (a, b)) in [("x", self.x_range), ("y", self.y_range)] {
            if !a.is_finite() {
                return Err(QcarError::invalid(format!("{axis}_min"), a, "finite"));
            }
            if !(b.is_finite() && b > a) {
                return Err(QcarError::invalid(
                    format!("{axis}_max"),
                    b,
                    format!("finite and > {axis}_min = {a}"),
                ));
            }
        }
        if self.res.0 == 0 || self.res.1 == 0 {
            return Err(QcarError::invalid(
                "res",
                format!("{}x{}", self.res.0, self.res.1),
                "WxH with W >= 1 and H >= 1",
            ));
        }
        if self.res.0.saturating_mul(self.res.1) > 1 << 26 {
            return Err(QcarError::invalid(
                "res",
                format!("{}x{}", self.res.0, self.res.1),
                "at most 2^26 pixels (split larger scans into shards)",
            ));
        }
        if !self.fixed.iter().all(|v| v.is_finite()) {
            return Err(QcarError::invalid(
                "fixed",
                format!("{:?}", self.fixed),
                "finite numbers",
            ));
        }
        self.mapper.validate()?;
        super::converge::check_lowest_frequency(
            &[self.vehicle],
            self.excitation.f,
            &self.mapper.converge,
        )
    }

    /// Number of pixels.
    pub fn pixel_count(&self) -> usize {
        self.res.0 * self.res.1
    }

    /// Initial state of pixel `index` (its centre).
    pub fn initial_state(&self, index: usize) -> State {
        let (w, h) = self.res;
        let (i, j) = (index % w, index / w);
        let (a, b) = self.plane.components();
        let mut y = self.fixed;
        y[a] = self.x_range.0 + (i as f64 + 0.5) * (self.x_range.1 - self.x_range.0) / w as f64;
        y[b] = self.y_range.0 + (j as f64 + 0.5) * (self.y_range.1 - self.y_range.0) / h as f64;
        y
    }

    /// Pixels `[I P / N, (I + 1) P / N)` of shard `I` of `N`.
    pub fn shard_pixels(&self, index: usize, count: usize) -> std::ops::Range<usize> {
        let p = self.pixel_count();
        (index * p / count)..((index + 1) * p / count)
    }
}

/// Integrates the pixels `pixels` to their steady states.
pub fn run_basin(
    backend: &dyn Backend,
    spec: &BasinSpec,
    pixels: std::ops::Range<usize>,
    progress: &dyn StudyProgress,
) -> Result<Vec<Pixel>> {
    spec.validate()?;
    let mut ens = Ensemble::new(spec.vehicle);
    for p in pixels.clone() {
        ens.push(spec.excitation, spec.initial_state(p));
    }
    if ens.is_empty() {
        return Ok(Vec::new());
    }
    let states = spec.mapper.steady_states(backend, &ens, progress)?;
    Ok(pixels
        .zip(states)
        .map(|(index, s)| Pixel {
            index,
            kind: s.features.kind,
            orbit: s.features.orbit,
            min: s.features.min,
            max: s.features.max,
            contact_lost_fraction: Some(s.features.contact_lost_fraction).filter(|v| v.is_finite()),
        })
        .collect())
}

/// A whole basin: every pixel's steady state, its attractor label, and the attractors.
#[derive(Debug, Clone, PartialEq)]
pub struct BasinResult {
    /// The pixels, in order.
    pub pixels: Vec<Pixel>,
    /// Each pixel's attractor label.
    pub labels: Vec<usize>,
    /// The attractors by label, with their basin fractions over all pixels.
    pub attractors: Vec<Attractor>,
}

impl BasinResult {
    /// The pixels as a table, the pixels CSV's: one row per pixel, its indices across
    /// (`i`) and up (`j`), its initial state in the plane's two coordinates and its
    /// attractor's label.
    pub fn pixels_table(&self, spec: &BasinSpec) -> Table {
        use ColumnValues::{Float, Int};
        let (xn, yn) = spec.plane.names();
        let (a, b) = spec.plane.components();
        let w = spec.res.0.max(1);
        let int =
            |f: &dyn Fn(&Pixel) -> usize| Int(self.pixels.iter().map(|p| f(p) as i64).collect());
        let start = |c: usize| {
            Float(
                self.pixels
                    .iter()
                    .map(|p| spec.initial_state(p.index)[c])
                    .collect(),
            )
        };
        Table::new()
            .with("pixel", int(&|p| p.index))
            .with("i", int(&|p| p.index % w))
            .with("j", int(&|p| p.index / w))
            .with(xn, start(a))
            .with(yn, start(b))
            .with(
                "label",
                Int(self.labels.iter().map(|&l| l as i64).collect()),
            )
    }

    /// The attractors as a table, the attractors CSV's: one row per label, its kind,
    /// period, pixel count and basin fraction, and its amplitudes.
    pub fn attractors_table(&self) -> Table {
        use ColumnValues::{Float, Int, OptionalInt, Text};
        let at = &self.attractors;
        let mut t = Table::new()
            .with("label", Int(at.iter().map(|a| a.label as i64).collect()))
            .with(
                "attractor",
                Text(at.iter().map(|a| a.kind.label().to_string()).collect()),
            )
            .with(
                "period",
                OptionalInt(
                    at.iter()
                        .map(|a| a.kind.period().map(|p| p as i64))
                        .collect(),
                ),
            )
            .with("count", Int(at.iter().map(|a| a.count as i64).collect()))
            .with(
                "basin_fraction",
                Float(at.iter().map(|a| a.fraction).collect()),
            );
        for (k, name) in super::table::amplitude_columns().into_iter().enumerate() {
            t = t.with(name, Float(at.iter().map(|a| a.amplitudes[k]).collect()));
        }
        t
    }

    /// The stroboscopic orbit of attractor `label` (its representative pixel's), empty for
    /// non-periodic motion.
    pub fn orbit(&self, label: usize) -> &[State] {
        self.attractors
            .get(label)
            .and_then(|a| self.pixels.get(a.representative))
            .map_or(&[], |p| &p.orbit)
    }
}

/// Labels every pixel of a whole basin (all of them, in order, from one run or merged
/// shards) with its attractor; fractions are over all pixels.
pub fn label_basin(spec: &BasinSpec, pixels: Vec<Pixel>) -> BasinResult {
    let features: Vec<Features> = pixels.iter().map(Pixel::features).collect();
    let mapped = spec.mapper.label(&features);
    BasinResult {
        pixels,
        labels: mapped.labels,
        attractors: mapped.attractors,
    }
}
