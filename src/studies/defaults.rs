//! The studies' defaults that depend on the vehicle: frequency ranges read off its linear
//! modes, so that a vehicle of one's own gets a range around its own resonances (the
//! paper's gets 0.3-30 Hz), and the `Default` of the sweep's, the map's, the basin's and
//! the fold search's specifications: the paper's case study with the command line's settings (a test holds each, and the road
//! study's and the orbit's, to the spec its command builds from no flags).

use super::basin::{BasinSpec, Plane};
use super::folds::FoldSpec;
use super::map::{AxisSpec, MapSpec, SecondAxis, Seeding};
use super::orbit::OrbitSpec;
use super::sweep::{Direction, SweepSpec};
use super::{AttractorMapper, IcBox, IcMode};
use crate::error::Result;
use crate::model::{Excitation, VehicleParams};

/// Which linear mode a default frequency is read off.
#[derive(Debug, Clone, Copy)]
pub enum ModeOf {
    /// The slowest (the body's).
    Body,
    /// The fastest (the wheel's).
    Wheel,
}

/// A default frequency from the vehicle's linear modes, as `paper` takes its ranges:
/// `factor` times the undamped frequency of the body or wheel mode, Hz, to two significant
/// digits (the factors give the paper's vehicle round values: 0.3 and 30 Hz, ...).
pub fn mode_frequency(vehicle: &VehicleParams, mode: ModeOf, factor: f64) -> Result<f64> {
    let modes = crate::model::linear::modes(vehicle)?;
    let f = match mode {
        ModeOf::Body => modes.first(),
        ModeOf::Wheel => modes.last(),
    }
    .map_or(f64::NAN, |m| m.f_undamped_hz);
    let x = factor * f;
    Ok(format!("{x:.1e}").parse().unwrap_or(x))
}

/// Default ranges and frequencies from the linear modes (see [`mode_frequency`]): the
/// frequency range of every study that scans the response (`sweep`, `map`, `ensemble`,
/// `continue`) runs from the body mode / 1.79 to 2.54 times the wheel mode, 0.3-30 Hz on
/// the paper's vehicle; `folds` stops at 5.59 times the body mode (3 Hz), where the
/// hardening bends the body resonance; `orbit` runs at 1.86 times the body mode (1 Hz).
pub const LOW_OVER_BODY: f64 = 1.0 / 1.79;
/// See [`LOW_OVER_BODY`].
pub const SCAN_HIGH_OVER_WHEEL: f64 = 2.54;
/// See [`LOW_OVER_BODY`].
pub const FOLDS_HIGH_OVER_BODY: f64 = 5.59;
/// See [`LOW_OVER_BODY`].
pub const ORBIT_OVER_BODY: f64 = 1.86;

/// The frequency range of a study that scans the response, Hz: `f_min` and `f_max` where
/// given, else from the vehicle's linear modes (see [`LOW_OVER_BODY`]).
pub fn scan_range(
    vehicle: &VehicleParams,
    f_min: Option<f64>,
    f_max: Option<f64>,
) -> Result<(f64, f64)> {
    Ok((
        match f_min {
            Some(f) => f,
            None => mode_frequency(vehicle, ModeOf::Body, LOW_OVER_BODY)?,
        },
        match f_max {
            Some(f) => f,
            None => mode_frequency(vehicle, ModeOf::Wheel, SCAN_HIGH_OVER_WHEEL)?,
        },
    ))
}

/// Frequencies of a sweep unless told otherwise.
pub const SWEEP_FREQUENCIES: usize = 150;
/// Frequencies and amplitudes of a map unless told otherwise.
pub const MAP_CELLS: (usize, usize) = (200, 100);
/// The ground amplitude of a study at one amplitude unless told otherwise, m.
pub const PHI0: f64 = 0.05;

/// The paper's vehicle's scan range, 0.3-30 Hz ([`scan_range`]).
fn paper_range() -> (f64, f64) {
    // The case study's modes exist: the fallback is never taken.
    scan_range(&VehicleParams::default(), None, None).unwrap_or((0.3, 30.0))
}

impl Default for SweepSpec {
    /// `qcar sweep` without flags: the paper's vehicle up and down over 0.3-30 Hz (150
    /// frequencies, log-spaced) at 5 cm.
    fn default() -> Self {
        let (lo, hi) = paper_range();
        SweepSpec {
            vehicle: VehicleParams::default(),
            // Valid constants: the axis exists.
            frequencies: crate::ensemble::axis("f", "nf", lo, hi, SWEEP_FREQUENCIES, true)
                .unwrap_or_default(),
            amplitudes: vec![PHI0],
            directions: vec![Direction::Up, Direction::Down],
            multistart: 0,
            ic_mode: IcMode::Random { seed: 1 },
            ic_box: IcBox::default(),
            mapper: AttractorMapper::default(),
        }
    }
}

impl Default for MapSpec {
    /// `qcar map` without flags: 200 frequencies over 0.3-30 Hz by 100 amplitudes over
    /// 0.01-2 m, both log-spaced, 4 random initial states per cell besides the orbit seeds.
    fn default() -> Self {
        let (lo, hi) = paper_range();
        MapSpec {
            vehicle: VehicleParams::default(),
            f: AxisSpec {
                min: lo,
                max: hi,
                n: MAP_CELLS.0,
                log: true,
            },
            y: AxisSpec {
                min: 0.01,
                max: 2.0,
                n: MAP_CELLS.1,
                log: true,
            },
            second: SecondAxis::Amplitude,
            ics: 4,
            ic_mode: IcMode::Random { seed: 1 },
            ic_box: IcBox::default(),
            mapper: AttractorMapper::default(),
            seeding: Seeding::Orbits { margin: 2.0 },
        }
    }
}

impl Default for BasinSpec {
    /// `qcar basin` without flags: the body's (x1, v1) plane, +-30 m by +-150 m/s in
    /// 200 x 200 pixels, at 0.8 Hz and 1 m, where the paper's vehicle is bistable.
    fn default() -> Self {
        BasinSpec {
            vehicle: VehicleParams::default(),
            excitation: Excitation { phi0: 1.0, f: 0.8 },
            plane: Plane::X1V1,
            x_range: (-30.0, 30.0),
            y_range: (-150.0, 150.0),
            res: (200, 200),
            fixed: [0.0; 4],
            mapper: AttractorMapper::default(),
        }
    }
}

impl Default for FoldSpec {
    /// `qcar folds` without flags: the fold curves of the paper's vehicle from 0.3 to 3 Hz
    /// (the body resonance, which the hardening bends) and from 5 cm to 1 m.
    fn default() -> Self {
        let vehicle = VehicleParams::default();
        let body = |factor| mode_frequency(&vehicle, ModeOf::Body, factor);
        FoldSpec {
            vehicle,
            // The case study's modes exist: the fallbacks are never taken.
            f_range: (
                body(LOW_OVER_BODY).unwrap_or(0.3),
                body(FOLDS_HIGH_OVER_BODY).unwrap_or(3.0),
            ),
            phi0_range: (PHI0, 1.0),
            max_points: 5000,
        }
    }
}

impl Default for OrbitSpec {
    /// `qcar orbit` without flags: the period-1 orbit of the paper's vehicle at 1 Hz
    /// (1.86 times its body mode) and 5 cm, Newton started from the state settled from
    /// rest, with steps per period from the orbit's tangent stiffness.
    fn default() -> Self {
        let vehicle = VehicleParams::default();
        OrbitSpec {
            vehicle,
            excitation: Excitation {
                phi0: PHI0,
                // The case study's modes exist: the fallback is never taken.
                f: mode_frequency(&vehicle, ModeOf::Body, ORBIT_OVER_BODY).unwrap_or(1.0),
            },
            period: 1,
            y0: None,
            steps_per_period: None,
        }
    }
}
