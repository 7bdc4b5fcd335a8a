//! Studies built on the ensemble engine: transmission-function sweeps, frequency x
//! amplitude maps, basins of attraction, stroboscopic maps, and the paper's study. Each
//! takes a specification and a backend and returns its results as data; writing them is
//! the job of `output`.

pub mod basin;
pub mod checkpoint;
pub mod continuation;
pub mod converge;
pub mod defaults;
pub mod engine;
pub mod ensemble;
pub mod explain;
pub mod folds;
pub mod map;
pub mod mapper;
pub mod orbit;
pub mod paper;
pub mod road;
pub mod simulate;
pub mod strobe;
pub mod sweep;
pub mod table;

pub use converge::{ConvergeOptions, SteadyState, StudyProgress, converge};
pub use engine::{Engine, EngineOptions};
pub use mapper::{AttractorMapper, Mapped};

use serde::{Deserialize, Serialize};

use crate::error::{QcarError, Result};
use crate::model::State;
use crate::model::seeded::{splitmix64, unit};

/// The smallest ground amplitude the studies accept, m: a nanometre. (At subnormal
/// amplitudes the orbit solvers' tolerances, relative to the amplitude, lose their
/// meaning; the response there is linear, so nothing is lost.)
pub const MIN_AMPLITUDE: f64 = 1e-9;

/// Checks a ground amplitude that transmissibilities are divided by: finite and at least
/// [`MIN_AMPLITUDE`] (m).
pub fn positive_amplitude(field: &str, phi0: f64) -> Result<()> {
    if phi0.is_finite() && phi0 >= MIN_AMPLITUDE {
        Ok(())
    } else {
        Err(QcarError::invalid(
            field,
            crate::error::number(phi0),
            format!(
                "finite and >= {MIN_AMPLITUDE} (m): transmissibilities are amplitudes over phi0"
            ),
        ))
    }
}

/// How multistart initial conditions are placed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum IcMode {
    /// Uniformly at random in the box, from a seed. Member `k` of cell `c` depends only on
    /// `(seed, c, k)`, so any subset (a shard) reproduces exactly the same points.
    Random {
        /// Seed of the generator.
        seed: u64,
    },
    /// A lattice in the (x1, v1) plane of the box (x2 = v2 = 0): the first K points of a
    /// `ceil(sqrt K)` square grid of cell centres.
    Lattice,
}

/// Half-widths of the box of initial conditions around the origin, as multiples of the
/// ground amplitude: `|x1|, |x2| <= gain phi0`, `|v1|, |v2| <= 2 pi f gain phi0`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct IcBox {
    /// Displacement half-width per metre of ground amplitude.
    pub gain: f64,
}

impl Default for IcBox {
    fn default() -> Self {
        // The upper branch of the body resonance reaches ~30 phi0 at phi0 = 1 m.
        IcBox { gain: 30.0 }
    }
}

impl IcBox {
    /// Checks the gain.
    pub fn validate(&self) -> Result<()> {
        if self.gain.is_finite() && self.gain > 0.0 {
            Ok(())
        } else {
            Err(QcarError::invalid("ic_gain", self.gain, "finite and > 0"))
        }
    }

    /// Absolute half-widths `(x1, v1, x2, v2)` at ground amplitude `phi0` (m) and
    /// frequency `f` (Hz).
    pub fn half_widths(&self, phi0: f64, f: f64) -> State {
        let x = self.gain * phi0.max(1e-6);
        let v = std::f64::consts::TAU * f * x;
        [x, v, x, v]
    }
}

/// Initial condition `k` of `count` for cell `cell`, inside half-widths `half`.
pub fn initial_condition(mode: IcMode, half: &State, cell: u64, k: usize, count: usize) -> State {
    match mode {
        IcMode::Random { seed } => {
            let base = splitmix64(seed ^ splitmix64(cell.wrapping_mul(0x1000_0001) ^ k as u64));
            std::array::from_fn(|c| {
                let u = unit(splitmix64(base.wrapping_add(c as u64)));
                half[c] * (2.0 * u - 1.0)
            })
        }
        IcMode::Lattice => {
            let m = (count as f64).sqrt().ceil().max(1.0) as usize;
            let (i, j) = (k % m, k / m);
            let at = |idx: usize| (2.0 * (idx as f64 + 0.5) / m as f64) - 1.0;
            [half[0] * at(i), half[1] * at(j), 0.0, 0.0]
        }
    }
}
