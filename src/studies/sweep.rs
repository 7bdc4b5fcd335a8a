//! Transmission-function sweeps (the paper's Figs. 2 and 3): continuation over a
//! frequency grid up and/or down, for one or several amplitudes, all sweeps advancing
//! together as one ensemble; optionally K initial conditions at every frequency, so that
//! every stable branch shows, not only those a sweep happens to follow.
//!
//! A sweep leaves its branch between `f_i` and `f_(i+1)` when the state it reached at
//! `f_(i+1)`, continued back to `f_i`, settles on a different attractor than the sweep
//! had there: going back and forth stays on one branch unless the branch ended. These
//! back-checks run in the same ensemble, one step behind.

use serde::{Deserialize, Serialize};

use super::table::{ColumnValues, Table};
use super::{AttractorMapper, IcBox, IcMode, SteadyState, StudyProgress, initial_condition};
use crate::analysis::attractors::{Attractor, same_attractor};
use crate::backend::Backend;
use crate::ensemble::{Ensemble, Member};
use crate::error::{QcarError, Result};
use crate::model::{Excitation, VehicleParams, linear};

/// Direction of a continuation sweep.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum Direction {
    /// From the lowest frequency up.
    Up,
    /// From the highest frequency down.
    Down,
}

impl Direction {
    /// `up` or `down`.
    pub fn label(&self) -> &'static str {
        match self {
            Direction::Up => "up",
            Direction::Down => "down",
        }
    }
}

/// What to sweep.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SweepSpec {
    /// The vehicle.
    pub vehicle: VehicleParams,
    /// Frequencies, Hz, ascending.
    pub frequencies: Vec<f64>,
    /// Ground amplitudes, m.
    pub amplitudes: Vec<f64>,
    /// Continuation directions.
    pub directions: Vec<Direction>,
    /// Initial conditions per (frequency, amplitude) for the multistart search (0: none).
    pub multistart: usize,
    /// Placement of the multistart initial conditions.
    pub ic_mode: IcMode,
    /// Box of the multistart initial conditions.
    pub ic_box: IcBox,
    /// How steady states are found and told apart.
    pub mapper: AttractorMapper,
}

impl SweepSpec {
    /// Checks the grid and settings.
    pub fn validate(&self) -> Result<()> {
        self.vehicle.validate()?;
        if self.frequencies.is_empty() {
            return Err(QcarError::invalid("n", 0, ">= 1"));
        }
        if self.frequencies.windows(2).any(|w| w[1] <= w[0]) {
            return Err(QcarError::invalid(
                "frequencies",
                "not increasing",
                "strictly increasing",
            ));
        }
        for &f in &self.frequencies {
            Excitation { phi0: 0.0, f }.validate()?;
        }
        if let Some(&f_max) = self.frequencies.last() {
            crate::model::linear::check_forcing_frequency(&self.vehicle, "f_max", f_max)?;
        }
        if self.amplitudes.is_empty() {
            return Err(QcarError::invalid("phi0", "none", "at least one value"));
        }
        for &phi0 in &self.amplitudes {
            super::positive_amplitude("phi0", phi0)?;
        }
        if self.directions.is_empty() && self.multistart == 0 {
            return Err(QcarError::invalid(
                "direction",
                "none",
                "up, down or both, or multistart initial conditions",
            ));
        }
        let most = crate::ensemble::MAX_AXIS_POINTS;
        if members_per_amplitude(self) > most {
            let n = self.frequencies.len();
            return Err(QcarError::invalid(
                "ics",
                self.multistart,
                format!(
                    "<= {} with {n} frequencies (frequencies x (initial states + 2 per sweep \
                     direction) <= {most} members per amplitude)",
                    (most / n).saturating_sub(2 * self.directions.len())
                ),
            ));
        }
        self.ic_box.validate()?;
        self.mapper.validate()?;
        super::converge::check_lowest_frequency(
            &[self.vehicle],
            self.frequencies[0],
            &self.mapper.converge,
        )
    }
}

/// One steady state of a sweep or of the multistart search.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SweepPoint {
    /// Frequency, Hz.
    pub f: f64,
    /// Ground amplitude, m.
    pub phi0: f64,
    /// The sweep it belongs to, or `None` for a multistart attractor.
    pub direction: Option<Direction>,
    /// Along a sweep: the branch segment (0 until its first jump, then 1, ...). For a
    /// multistart attractor: its label among the attractors at this frequency.
    pub branch: usize,
    /// The steady state (for multistart: that of the attractor's representative).
    pub steady: SteadyState,
    /// Multistart only: the fraction of initial conditions that reached this attractor.
    pub basin_fraction: Option<f64>,
}

/// Where a sweep left a branch.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Jump {
    /// Ground amplitude, m.
    pub phi0: f64,
    /// Direction of the sweep.
    pub direction: Direction,
    /// Last frequency on the old branch, Hz.
    pub f_from: f64,
    /// First frequency on the new branch, Hz.
    pub f_to: f64,
    /// x1 amplitude before, m.
    #[serde(with = "crate::analysis::serde_nan::scalar")]
    pub amp_x1_before: f64,
    /// x1 amplitude after, m (NaN where the state after diverged: see `attractor_after`).
    #[serde(with = "crate::analysis::serde_nan::scalar")]
    pub amp_x1_after: f64,
    /// What the sweep settled on after the jump (`Diverged` for a run-away state; `None`
    /// in checkpoints written before it was kept).
    #[serde(default)]
    pub attractor_after: Option<crate::analysis::attractors::Kind>,
}

/// A frequency interval where the up and down sweeps settle on different attractors.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct HysteresisWindow {
    /// Ground amplitude, m.
    pub phi0: f64,
    /// Lowest grid frequency where they differ, Hz.
    pub f_lo: f64,
    /// Highest grid frequency where they differ, Hz.
    pub f_hi: f64,
}

/// Everything a sweep finds.
#[derive(Debug, Clone, PartialEq)]
pub struct SweepResult {
    /// Sweep points (in sweep order per amplitude and direction), then multistart points.
    pub points: Vec<SweepPoint>,
    /// Jumps, per sweep in sweep order.
    pub jumps: Vec<Jump>,
    /// Hysteresis windows (only when both directions ran).
    pub windows: Vec<HysteresisWindow>,
    /// Multistart attractors per (amplitude index, frequency index).
    pub multistart: Vec<((usize, usize), Vec<Attractor>)>,
    /// The linear closed form over the swept range, 400 log-spaced frequencies:
    /// `(f Hz, |X1|/phi0, |X2|/phi0)`, the curve the nonlinear response bends away from.
    pub linear: Vec<(f64, f64, f64)>,
}

impl SweepResult {
    /// The transmission functions as a table, the sweep CSV's: one row per sweep point and
    /// per multistart attractor. `contact_lost_fraction` is the share of the recorded
    /// window with the tyre force over the wheel load (`F_t > W`; airborne with unilateral
    /// contact), NaN for a diverged member.
    pub fn table(&self) -> Table {
        use ColumnValues::{Float, Int, OptionalFloat, OptionalInt, Text};
        let p = &self.points;
        let column = |f: &dyn Fn(&SweepPoint) -> f64| Float(p.iter().map(f).collect());
        let mut t = Table::new()
            .with("f_hz", column(&|p| p.f))
            .with("phi0_m", column(&|p| p.phi0))
            .with(
                "direction",
                Text(
                    p.iter()
                        .map(|p| p.direction.map_or("multistart", |d| d.label()).to_string())
                        .collect(),
                ),
            )
            .with("branch", Int(p.iter().map(|p| p.branch as i64).collect()))
            .with(
                "period",
                OptionalInt(
                    p.iter()
                        .map(|p| p.steady.features.kind.period().map(|q| q as i64))
                        .collect(),
                ),
            );
        for (k, name) in super::table::amplitude_columns().into_iter().enumerate() {
            t = t.with(name, column(&|p| p.steady.features.amplitudes()[k]));
        }
        t.with(
            "transmissibility_x1",
            column(&|p| p.steady.features.amplitudes()[0] / p.phi0),
        )
        .with(
            "transmissibility_x2",
            column(&|p| p.steady.features.amplitudes()[1] / p.phi0),
        )
        .with(
            "attractor",
            Text(
                p.iter()
                    .map(|p| p.steady.features.kind.label().to_string())
                    .collect(),
            ),
        )
        .with(
            "basin_fraction",
            OptionalFloat(p.iter().map(|p| p.basin_fraction).collect()),
        )
        .with(
            "contact_lost_fraction",
            column(&|p| p.steady.features.contact_lost_fraction),
        )
    }

    /// Frequency-amplitude pairs of the multistart search with coexisting attractors.
    pub fn multistable_pairs(&self) -> usize {
        self.multistart
            .iter()
            .filter(|(_, a)| a.iter().filter(|x| x.kind.is_attractor()).count() > 1)
            .count()
    }

    /// The sweep's steady state at the frequency a jump leaves from.
    pub fn state_before(&self, jump: &Jump) -> Option<&SteadyState> {
        self.state_on(jump, jump.f_from)
    }

    /// The sweep's steady state at the frequency a jump lands on.
    pub fn state_after(&self, jump: &Jump) -> Option<&SteadyState> {
        self.state_on(jump, jump.f_to)
    }

    /// The steady state of the jump's sweep (its direction and amplitude) at `f`.
    fn state_on(&self, jump: &Jump, f: f64) -> Option<&SteadyState> {
        self.points
            .iter()
            .find(|p| p.direction == Some(jump.direction) && p.phi0 == jump.phi0 && p.f == f)
            .map(|p| &p.steady)
    }

    /// Steady states that are not attractors (unconverged or diverged).
    pub fn unsettled(&self) -> usize {
        self.points
            .iter()
            .filter(|p| !p.steady.features.kind.is_attractor())
            .count()
    }
}

/// The linear closed form `(f, |X1|/phi0, |X2|/phi0)` at `n` log-spaced frequencies from
/// `lo` to `hi` (Hz).
pub fn linear_curve(vehicle: &VehicleParams, lo: f64, hi: f64, n: usize) -> Vec<(f64, f64, f64)> {
    (0..n)
        .map(|i| {
            let f = lo * (hi / lo).powf(i as f64 / (n.max(2) - 1) as f64);
            let r = linear::frequency_response(vehicle, f);
            (f, r.x1.norm(), r.x2.norm())
        })
        .collect()
}

struct Sweep {
    amplitude: usize,
    direction: Direction,
}

impl Sweep {
    fn frequency_index(&self, step: usize, n: usize) -> usize {
        match self.direction {
            Direction::Up => step,
            Direction::Down => n - 1 - step,
        }
    }
}

/// Runs the sweeps (and the multistart search).
pub fn run_sweep(
    backend: &dyn Backend,
    spec: &SweepSpec,
    progress: &dyn StudyProgress,
) -> Result<SweepResult> {
    spec.validate()?;
    let parts = run_sweep_parts(backend, spec, 0..spec.amplitudes.len(), progress)?;
    Ok(assemble_sweep(spec, parts))
}

/// What one amplitude of a sweep found: its sweeps' points, jumps and hysteresis
/// windows, and its multistart attractors. The amplitudes of a sweep are independent
/// (each member's result depends on nothing but its own forcing and start), so a sweep
/// run in parts, one or several amplitudes at a time, assembles to the same result, bit
/// for bit: what a checkpoint keeps.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SweepPart {
    /// The sweeps' points, up then down (as the directions are given).
    pub swept: Vec<SweepPoint>,
    /// The jumps along those sweeps.
    pub jumps: Vec<Jump>,
    /// Where up and down differ.
    pub windows: Vec<HysteresisWindow>,
    /// Multistart points (one per attractor and frequency).
    pub multistart_points: Vec<SweepPoint>,
    /// Multistart attractors per (amplitude index, frequency index).
    pub multistart: Vec<((usize, usize), Vec<Attractor>)>,
}

/// A sweep from its parts, in amplitude order.
pub fn assemble_sweep(spec: &SweepSpec, parts: Vec<SweepPart>) -> SweepResult {
    let mut result = SweepResult {
        points: Vec::new(),
        jumps: Vec::new(),
        windows: Vec::new(),
        multistart: Vec::new(),
        linear: Vec::new(),
    };
    let mut multistart_points = Vec::new();
    for part in parts {
        result.points.extend(part.swept);
        result.jumps.extend(part.jumps);
        result.windows.extend(part.windows);
        multistart_points.extend(part.multistart_points);
        result.multistart.extend(part.multistart);
    }
    result.points.extend(multistart_points);
    let n = spec.frequencies.len();
    if n > 0 {
        let (lo, hi) = (spec.frequencies[0], spec.frequencies[n - 1]);
        result.linear = linear_curve(&spec.vehicle, lo, hi.max(lo), 400);
    }
    result
}

/// Members a checkpointed chunk of a sweep holds at least: fewer amplitudes a chunk mean
/// fewer members in each lockstep step of the ensemble, so a chunk is a few thousand
/// members (and at most a twentieth of the run).
pub const MIN_CHUNK_MEMBERS: usize = 4096;

/// Amplitudes per checkpointed chunk of a sweep of `amplitudes` amplitudes with
/// `per_amplitude` members each.
pub fn chunk_amplitudes(amplitudes: usize, per_amplitude: usize) -> usize {
    amplitudes
        .div_ceil(super::checkpoint::MAX_CHUNKS)
        .max(MIN_CHUNK_MEMBERS.div_ceil(per_amplitude.max(1)))
        .max(1)
}

/// Members a sweep part of one amplitude settles: per direction a forward and a
/// back-check member at every frequency, and the multistart initial conditions.
pub fn members_per_amplitude(spec: &SweepSpec) -> usize {
    spec.frequencies
        .len()
        .saturating_mul(spec.multistart.saturating_add(2 * spec.directions.len()))
}

/// Runs the amplitudes `amplitudes` (indices into `spec.amplitudes`) of a sweep, all
/// their sweeps advancing together as one ensemble, and returns one part per amplitude.
pub fn run_sweep_parts(
    backend: &dyn Backend,
    spec: &SweepSpec,
    amplitudes: std::ops::Range<usize>,
    progress: &dyn StudyProgress,
) -> Result<Vec<SweepPart>> {
    spec.validate()?;
    let n = spec.frequencies.len();
    let sweeps: Vec<Sweep> = amplitudes
        .clone()
        .flat_map(|a| {
            spec.directions.iter().map(move |&d| Sweep {
                amplitude: a,
                direction: d,
            })
        })
        .collect();
    let mut forward: Vec<Vec<Option<SteadyState>>> = vec![vec![None; n]; sweeps.len()];
    // back[s][i]: the state reached at step i + 1, continued back to step i.
    let mut back: Vec<Vec<Option<SteadyState>>> = vec![vec![None; n]; sweeps.len()];
    let exc = |s: &Sweep, step: usize| Excitation {
        phi0: spec.amplitudes[s.amplitude],
        f: spec.frequencies[s.frequency_index(step, n)],
    };
    if !sweeps.is_empty() {
        for it in 0..=n {
            let mut ens = Ensemble::new(spec.vehicle);
            let mut tags = Vec::new();
            for (s, sw) in sweeps.iter().enumerate() {
                if it < n {
                    let y0 = match it {
                        0 => [0.0; 4],
                        _ => forward[s][it - 1]
                            .as_ref()
                            .map_or([0.0; 4], |p| p.final_state),
                    };
                    ens.push(exc(sw, it), y0);
                    tags.push((s, it, true));
                }
                if it >= 2 {
                    let y0 = forward[s][it - 1]
                        .as_ref()
                        .map_or([0.0; 4], |p| p.final_state);
                    ens.push(exc(sw, it - 2), y0);
                    tags.push((s, it - 2, false));
                }
            }
            if ens.is_empty() {
                continue;
            }
            let states = spec.mapper.steady_states(backend, &ens, progress)?;
            for ((s, step, is_forward), st) in tags.into_iter().zip(states) {
                // A diverged member has no state to continue from: the next step restarts
                // from rest.
                if is_forward {
                    forward[s][step] = Some(st);
                } else {
                    back[s][step] = Some(st);
                }
            }
        }
    }

    let mut parts: Vec<SweepPart> = amplitudes
        .clone()
        .map(|_| SweepPart {
            swept: Vec::new(),
            jumps: Vec::new(),
            windows: Vec::new(),
            multistart_points: Vec::new(),
            multistart: Vec::new(),
        })
        .collect();
    let first = amplitudes.start;
    for (s, sw) in sweeps.iter().enumerate() {
        let part = &mut parts[sw.amplitude - first];
        let mut branch = 0;
        for step in 0..n {
            let Some(here) = forward[s][step].clone() else {
                continue;
            };
            let e = exc(sw, step);
            part.swept.push(SweepPoint {
                f: e.f,
                phi0: e.phi0,
                direction: Some(sw.direction),
                branch,
                steady: here.clone(),
                basin_fraction: None,
            });
            if step + 1 < n
                && let (Some(b), Some(next)) = (&back[s][step], &forward[s][step + 1])
                && !same_attractor(&b.features, &here.features, &spec.mapper.matching)
            {
                part.jumps.push(Jump {
                    phi0: e.phi0,
                    direction: sw.direction,
                    f_from: e.f,
                    f_to: exc(sw, step + 1).f,
                    amp_x1_before: here.features.amplitudes()[0],
                    amp_x1_after: next.features.amplitudes()[0],
                    attractor_after: Some(next.features.kind),
                });
                branch += 1;
            }
        }
    }

    for a in amplitudes.clone() {
        let phi0 = spec.amplitudes[a];
        let find = |d: Direction| {
            sweeps
                .iter()
                .position(|s| s.amplitude == a && s.direction == d)
        };
        let (Some(up), Some(down)) = (find(Direction::Up), find(Direction::Down)) else {
            continue;
        };
        let mut open: Option<usize> = None;
        for i in 0..=n {
            let differs = i < n
                && match (&forward[up][i], &forward[down][n - 1 - i]) {
                    (Some(u), Some(d)) => {
                        !same_attractor(&u.features, &d.features, &spec.mapper.matching)
                    }
                    _ => false,
                };
            match (differs, open) {
                (true, None) => open = Some(i),
                (false, Some(start)) => {
                    parts[a - first].windows.push(HysteresisWindow {
                        phi0,
                        f_lo: spec.frequencies[start],
                        f_hi: spec.frequencies[i - 1],
                    });
                    open = None;
                }
                _ => {}
            }
        }
    }

    if spec.multistart > 0 {
        let k = spec.multistart;
        let mut ens = Ensemble::new(spec.vehicle);
        for a in amplitudes.clone() {
            let phi0 = spec.amplitudes[a];
            for (i, &f) in spec.frequencies.iter().enumerate() {
                let half = spec.ic_box.half_widths(phi0, f);
                // Keyed on the amplitude's index in the whole sweep: the same initial
                // conditions whichever part runs it.
                let cell = (a * n + i) as u64;
                for j in 0..k {
                    ens.members.push(Member {
                        excitation: Excitation { phi0, f },
                        y0: initial_condition(spec.ic_mode, &half, cell, j, k),
                        vehicle: 0,
                    });
                }
            }
        }
        let groups = spec.mapper.map_groups(backend, &ens, k, progress)?;
        let mut groups = groups.into_iter();
        for a in amplitudes.clone() {
            let phi0 = spec.amplitudes[a];
            let part = &mut parts[a - first];
            for (i, &f) in spec.frequencies.iter().enumerate() {
                let Some((mapped, cell)) = groups.next() else {
                    return Err(QcarError::Internal(
                        "the mapper returned fewer groups than frequencies".into(),
                    ));
                };
                for at in &mapped.attractors {
                    part.multistart_points.push(SweepPoint {
                        f,
                        phi0,
                        direction: None,
                        branch: at.label,
                        steady: cell[at.representative].clone(),
                        basin_fraction: Some(at.fraction),
                    });
                }
                part.multistart.push(((a, i), mapped.attractors));
            }
        }
    }
    Ok(parts)
}
