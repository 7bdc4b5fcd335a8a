//! What `qcar paper` regenerates and what it finds: the spec, the result with its peaks,
//! hysteresis onsets and claims, and the study's fixed sizes and thresholds.

use crate::ensemble::Precision;
use crate::model::linear::Mode;
use crate::model::{Excitation, State, VehicleParams};
use crate::studies::orbit::Orbit;
use crate::studies::strobe::StrobeMember;
use crate::studies::sweep::SweepResult;

/// What to regenerate.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PaperSpec {
    /// The vehicle (the paper's case study by default).
    pub vehicle: VehicleParams,
    /// The case-study forcing: `phi0 = 0.05 m` and the strobed `f = 1 Hz`.
    pub case: Excitation,
    /// Precision of every run.
    pub precision: Precision,
}

impl Default for PaperSpec {
    fn default() -> Self {
        PaperSpec {
            vehicle: VehicleParams::default(),
            case: Excitation::case_study(),
            precision: Precision::F64,
        }
    }
}

/// A resonance peak of a transmission function.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Peak {
    /// Frequency, Hz.
    pub f: f64,
    /// Transmissibility there.
    pub height: f64,
}

/// The smallest amplitude with coexisting attractors at one resonance.
#[derive(Debug, Clone, PartialEq)]
pub struct HysteresisOnset {
    /// Which resonance (`body`, `wheel`).
    pub name: &'static str,
    /// Scanned frequency range, Hz.
    pub f_range: (f64, f64),
    /// Frequencies per sweep.
    pub frequencies: usize,
    /// Scanned amplitudes, m.
    pub amplitudes: Vec<f64>,
    /// The largest scanned amplitude below the onset, m (no hysteresis there).
    pub below: Option<f64>,
    /// The smallest scanned amplitude with a hysteresis window, and the window (Hz).
    pub onset: Option<(f64, f64, f64)>,
    /// The sweeps.
    pub sweep: SweepResult,
    /// The exact onset, from the fold curves: `None` where the scan found no window to
    /// start them from, or they found no cusp.
    pub exact: Option<ExactOnset>,
}

/// Where hysteresis exactly begins at one resonance.
#[derive(Debug, Clone, PartialEq)]
pub struct ExactOnset {
    /// The cusp of the resonance's fold curve: `(f Hz, phi0 m)`.
    pub cusp: (f64, f64),
    /// The exact window (its two folds, Hz) at the scan's onset amplitude, to compare with
    /// the sweeps' window there.
    pub window_at_onset: Option<(f64, f64)>,
    /// Exact windows `(phi0 m, f_lo Hz, f_hi Hz)` at 1.25, 1.5 and 2 times the cusp
    /// amplitude (those within the scanned amplitudes).
    pub windows: Vec<(f64, f64, f64)>,
}

/// The verdict on one claim.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Verdict {
    /// The numbers support the claim.
    Confirmed,
    /// The numbers support part of it.
    Partly,
    /// The numbers contradict it.
    NotReproduced,
}

impl Verdict {
    /// `confirmed`, `partly` or `not reproduced`.
    pub fn label(&self) -> &'static str {
        match self {
            Verdict::Confirmed => "confirmed",
            Verdict::Partly => "partly",
            Verdict::NotReproduced => "not reproduced",
        }
    }
}

/// One claim of the paper and what the run found.
#[derive(Debug, Clone, PartialEq)]
pub struct Claim {
    /// Stable id (`two_peaks`, `jump_at_upper_peak`, `period_4t_at_1hz`,
    /// `transient_34_periods`).
    pub id: &'static str,
    /// What the paper says.
    pub paper: String,
    /// What qcar measured, with the numbers.
    pub measured: String,
    /// The number the verdict is computed from (NaN where there is none: no period, no
    /// cusp located), in `unit`.
    pub value: f64,
    /// Its unit: `peaks`, `jumps`, `periods`, `m`, `N`.
    pub unit: &'static str,
    /// The rule that turns the numbers into the verdict, with its thresholds.
    pub rule: String,
    /// The verdict.
    pub verdict: Verdict,
}

/// Everything `qcar paper` computed.
#[derive(Debug, Clone, PartialEq)]
pub struct PaperResult {
    /// What was run.
    pub spec: PaperSpec,
    /// The engine that ran it.
    pub engine: String,
    /// Linear modes of the vehicle, slowest first.
    pub modes: Vec<Mode>,
    /// Figs. 2-3: sweeps up and down at the case amplitude.
    pub sweep: SweepResult,
    /// Body peak (x1), refined.
    pub body_peak: Peak,
    /// Wheel peak (x2), refined.
    pub wheel_peak: Peak,
    /// Largest relative difference of x1, x2 amplitudes between the up and down sweeps.
    pub up_down_difference: f64,
    /// Figs. 4-5: `(t s, x1 m, x2 m)` from rest at the case forcing.
    pub series: Vec<(f64, f64, f64)>,
    /// Figs. 6-9: the stroboscopic map from rest.
    pub strobe: StrobeMember,
    /// The periodic orbit the strobed run settles on, by Newton shooting from its last
    /// point, with its Floquet multipliers; `None` where Newton failed.
    pub case_orbit: Option<Orbit>,
    /// Transient to 1e-3 and to 1e-6, periods.
    pub transient: (Option<usize>, Option<usize>),
    /// Largest distance of points 200.. to the last point, relative to its norm.
    pub spread_after_200: f64,
    /// The off-grid sampling of the same run (`T/h = 100.25`, nearest step to `kT`).
    pub off_grid: Vec<State>,
    /// The period period detection reports for those samples.
    pub off_grid_period: Option<usize>,
    /// Where hysteresis appears at the body and wheel resonances.
    pub hysteresis: Vec<HysteresisOnset>,
    /// The sweeps up and down at the case amplitude over the wheel window with the other
    /// contact model than the vehicle's (unilateral for the paper's smooth model): what
    /// lift-off does to the upper peak (docs/model.md, "Wheel lift-off").
    pub lift_off: SweepResult,
    /// The claims with their verdicts.
    pub claims: Vec<Claim>,
}

/// The resonances whose hysteresis onsets the study scans, by name.
pub const RESONANCES: [&str; 2] = ["body", "wheel"];

/// Frequencies of the transmission function (Figs. 2-3).
pub const SWEEP_FREQUENCIES: usize = 150;
/// Stroboscopic points of Figs. 6-9.
pub const STROBE_PERIODS: u64 = 5000;
/// Frequencies of the sweep with the other contact model, over the wheel window.
pub const LIFT_OFF_FREQUENCIES: usize = 60;
/// Steps per forcing period of the off-grid sampling.
pub const OFF_GRID_RATIO: f64 = 100.25;

/// How far a peak must rise above both ends of its window.
pub const PEAK_PROMINENCE: f64 = 1.1;
/// A resonance's window: frequencies within this factor of the linear mode.
pub const MODE_WINDOW: f64 = 2.0;
/// The transient the paper reports (Fig. 6), periods, and the relative margins of the
/// verdicts `confirmed` and `partly`.
pub const PAPER_TRANSIENT: f64 = 34.0;
pub(super) const TRANSIENT_CONFIRMED: f64 = 0.25;
