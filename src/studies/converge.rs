//! Steady states: every member is integrated in chunks of periods until its amplitudes
//! stop changing, then identified (period, orbit, amplitudes). Members that converge
//! leave the ensemble; the others go on from where they stopped (runs restart at forcing
//! phase 0, which is where every chunk ends, so chaining chunks is exact). Members that
//! exhaust the period budget are reported as unconverged, never silently counted.
//!
//! A member that has not converged after a chunk (its first included) but whose
//! stroboscopic points already nearly repeat (within the first of [`NEWTON_START_TOLS`])
//! jumps to the stable periodic orbit that Newton's method finds next to it
//! ([`ConvergeOptions::newton`]): a lightly damped transient (the body mode at high forcing
//! frequencies) otherwise takes dozens of chunks to fall below the amplitude tolerance. The
//! jump only shortens the transient: the member is then integrated on, and its next
//! chunk's extremes must agree with those of the orbit it jumped to (sampled as the
//! engines sample them) within the same tolerance as two chunks of any other member, or it
//! goes on from there like any other. Where Newton finds no such orbit, the member tries
//! once more when its points repeat within the next, tighter tolerance; a member jumps at
//! most once. The jumps of a chunk are solved together through the engine where it runs
//! f64 tangents (see `jumps`), so that a jump costs a few member-periods: it pays already
//! after the first chunk, whose comparison it replaces.

use rayon::prelude::*;

use super::jumps::{Candidate, batched_on, newton_jump, newton_jumps};
use crate::analysis::attractors::{Features, Kind};
use crate::analysis::{PeriodOptions, detect_period};
use crate::backend::{Backend, NoProgress};
use crate::ensemble::{Ensemble, MAX_STROBE_KEEP, Plan, Precision, RunConfig, Spare, StepRule};
use crate::error::{QcarError, Result};
use crate::integrate::MemberStatus;
use crate::model::{Excitation, N_OBSERVABLES, State, VehicleParams, state_distance};

/// How steady states are found.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct ConvergeOptions {
    /// Steps per forcing period.
    pub steps: StepRule,
    /// Precision of the runs.
    pub precision: Precision,
    /// Periods integrated before the first chunk.
    pub transient_periods: u64,
    /// Periods per chunk; amplitudes are compared between consecutive chunks.
    pub chunk_periods: u64,
    /// Periods at the end of each chunk over which minima and maxima are taken.
    pub record_periods: u64,
    /// Period budget per member; beyond it the member is unconverged.
    pub max_periods: u64,
    /// Relative change of every minimum and maximum between chunks below which a member
    /// has converged; `None`: 1e-7 in f64, 1e-4 in f32.
    pub amplitude_tol: Option<f64>,
    /// Largest period looked for.
    pub p_max: usize,
    /// Period-detection tolerance; `None`: the precision's default (1e-6, 1e-4).
    pub period_tol: Option<f64>,
    /// Relative amplitude change between chunks below which a member without a period
    /// counts as converged (quasi-periodic or chaotic motion never repeats exactly).
    pub nonperiodic_tol: f64,
    /// Members near a periodic orbit jump to it by Newton's method (see the module's
    /// documentation); `false`: every transient is integrated to its end.
    #[serde(default = "newton_default")]
    pub newton: bool,
}

fn newton_default() -> bool {
    true
}

/// Stroboscopic points that repeat within these relative tolerances (over the window of
/// period detection) mark a member near enough to a periodic orbit to try Newton's method:
/// its first try within the first, and after a try that found no orbit to jump to, one
/// more within the second. (Trying early is cheap, but a try that fails for being too far
/// must not cost the member the jump it would get nearer the orbit: from 1e-2 alone a
/// 100 x 50 map took 24 s instead of 18 s.)
pub const NEWTON_START_TOLS: [f64; 2] = [1e-2, 1e-3];

/// Largest distance, relative to the member's state, of the orbit it may jump to: the
/// orbit must be the one the member is already closing in on.
pub const NEWTON_JUMP_TOL: f64 = 1e-2;

impl Default for ConvergeOptions {
    fn default() -> Self {
        ConvergeOptions {
            steps: StepRule::default(),
            precision: Precision::F64,
            transient_periods: 64,
            chunk_periods: 64,
            record_periods: 16,
            max_periods: 8192,
            amplitude_tol: None,
            p_max: 16,
            period_tol: None,
            nonperiodic_tol: 5e-2,
            newton: true,
        }
    }
}

impl ConvergeOptions {
    /// Host bytes one member of [`converge`] holds at its peak: a chunk's run (its kept
    /// points, `4 p_max`), its state, count, last amplitudes and jumps tried, its steady state with
    /// an orbit of up to `p_max` points (twice: the chunk's and the result's), and, beside the
    /// chunk's run, a Newton jump's run and search (`jumps`).
    pub fn host_bytes_per_member(&self) -> u64 {
        use std::mem::size_of;
        let run = RunConfig {
            steps: self.steps,
            transient_periods: self.chunk_periods,
            record_periods: self.record_periods,
            strobe_keep: (4 * self.p_max).max(1),
            precision: self.precision,
            tangents: Default::default(),
        };
        let orbit = (self.p_max as u64).saturating_mul(size_of::<State>() as u64);
        run.host_bytes_per_member()
            .saturating_add(
                // State, period count, last amplitudes, its jumps tried.
                (size_of::<State>() + 8 + size_of::<Option<Previous>>() + size_of::<usize>())
                    as u64
                    + size_of::<Option<SteadyState>>() as u64,
            )
            .saturating_add(orbit.saturating_mul(2))
            .saturating_add(super::jumps::host_bytes_per_candidate())
    }

    /// The amplitude tolerance in effect.
    pub fn amplitude_tolerance(&self) -> f64 {
        self.amplitude_tol.unwrap_or(match self.precision {
            Precision::F64 => 1e-7,
            Precision::F32 => 1e-4,
        })
    }

    /// Period detection settings in effect.
    pub fn period_options(&self) -> PeriodOptions {
        PeriodOptions {
            p_max: self.p_max,
            tol: self
                .period_tol
                .unwrap_or_else(|| self.precision.period_tolerance()),
            window: 4 * self.p_max,
        }
    }

    /// Checks the settings.
    pub fn validate(&self) -> Result<()> {
        if self.chunk_periods < 1 {
            return Err(QcarError::invalid(
                "chunk_periods",
                self.chunk_periods,
                ">= 1",
            ));
        }
        if self.record_periods < 1 || self.record_periods > self.chunk_periods {
            return Err(QcarError::invalid(
                "record_periods",
                self.record_periods,
                format!(">= 1 and <= chunk_periods = {}", self.chunk_periods),
            ));
        }
        // The last 4 p_max stroboscopic points are kept for period detection.
        let most_p = MAX_STROBE_KEEP / 4;
        if !(1..=most_p).contains(&self.p_max) {
            return Err(QcarError::invalid(
                "p_max",
                self.p_max,
                format!(">= 1 and <= {most_p}"),
            ));
        }
        if (self.record_periods as usize) < self.p_max {
            return Err(QcarError::invalid(
                "record_periods",
                self.record_periods,
                format!(
                    ">= p_max = {} (the window must hold a whole orbit)",
                    self.p_max
                ),
            ));
        }
        // The first run is the transient and a chunk; period indices travel as u32.
        let first = self
            .transient_periods
            .checked_add(self.chunk_periods)
            .filter(|&p| p < u32::MAX as u64)
            .ok_or_else(|| {
                QcarError::invalid(
                    "transient_periods",
                    self.transient_periods,
                    format!("< {} - chunk_periods = {}", u32::MAX, self.chunk_periods),
                )
            })?;
        if self.max_periods < first {
            return Err(QcarError::invalid(
                "max_periods",
                self.max_periods,
                format!(">= transient_periods + chunk_periods = {first}"),
            ));
        }
        for (name, tol) in [
            ("amplitude_tol", self.amplitude_tolerance()),
            ("period_tol", self.period_options().tol),
            ("nonperiodic_tol", self.nonperiodic_tol),
        ] {
            if !(tol.is_finite() && tol > 0.0 && tol < 1.0) {
                return Err(QcarError::invalid(name, tol, "> 0 and < 1"));
            }
        }
        Ok(())
    }
}

/// Checks before any work that the steady-state search can run members of `vehicles`
/// down to `f_min` (Hz): the step rule must not ask for more steps per period than the
/// engines take.
pub fn check_lowest_frequency(
    vehicles: &[VehicleParams],
    f_min: f64,
    opts: &ConvergeOptions,
) -> Result<()> {
    let config = RunConfig {
        steps: opts.steps,
        transient_periods: 0,
        record_periods: 1,
        strobe_keep: 1,
        precision: opts.precision,
        tangents: Default::default(),
    };
    for v in vehicles {
        let mut probe = Ensemble::new(*v);
        probe.push(
            Excitation {
                phi0: 0.0,
                f: f_min,
            },
            [0.0; 4],
        );
        Plan::new(&probe, &config)?;
    }
    Ok(())
}

/// A member's steady state.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct SteadyState {
    /// Kind, orbit and extremes.
    pub features: Features,
    /// State at the end (phase 0), for continuation.
    pub final_state: State,
    /// Periods integrated.
    pub periods: u64,
    /// Steps per period used.
    pub steps_per_period: u32,
    /// For a diverged member, the 0-based period (counted over all its chunks).
    pub diverged_in_period: Option<u64>,
}

/// Receives a study's progress: the phase it is in and how far that phase has got (rows
/// seeded, members settled: converged, diverged or out of budget).
pub trait StudyProgress: Sync {
    /// `members` more members have settled (or, in another phase, steps of it are done).
    fn settled(&self, members: u64);

    /// The study now knows it settles `members` in all (the current phase's total).
    fn total(&self, _members: u64) {}

    /// A phase begins: `total` steps of `what` (`"rows seeded"`, `"members settled"`),
    /// counted by what follows ([`StudyProgress::advance`], [`StudyProgress::settled`])
    /// until the next phase. Its total is fixed when it begins.
    fn phase(&self, _what: &str, total: u64) {
        self.total(total);
    }

    /// `steps` more steps of the current phase are done (a row seeded).
    fn advance(&self, steps: u64) {
        self.settled(steps);
    }

    /// Whether one run of the mapper shows its own phases here (a map's chunk, a basin's:
    /// the transient in member-steps, then the members settling). `false`: it only counts
    /// members settled, as a sweep's many small runs do on one bar.
    fn phased(&self) -> bool {
        false
    }

    /// The study's cancellation token, where it has one of its own (the process-wide
    /// interrupt stops it either way).
    fn cancel(&self) -> Option<&crate::error::Cancel> {
        None
    }

    /// `Err(Interrupted)` once the study was asked to stop (by its token or the process):
    /// called between chunks of work.
    fn check_stop(&self) -> Result<()> {
        match self.cancel() {
            Some(c) => c.check(),
            None => crate::error::check_interrupt(),
        }
    }
}

impl StudyProgress for NoProgress {
    fn settled(&self, _members: u64) {}
}

/// A study's cancellation token without its progress: for the runs inside a study that
/// report nothing of their own (a sweep's later chunks, a map's stability runs, its row
/// seeds), so that cancelling the study stops them too.
pub(crate) struct Quiet<'a>(pub &'a dyn StudyProgress);

impl crate::backend::Progress for Quiet<'_> {
    fn add(&self, _member_steps: u64) {}

    fn cancel(&self) -> Option<&crate::error::Cancel> {
        self.0.cancel()
    }
}

impl StudyProgress for Quiet<'_> {
    fn settled(&self, _members: u64) {}

    fn phase(&self, _what: &str, _total: u64) {}

    fn cancel(&self) -> Option<&crate::error::Cancel> {
        self.0.cancel()
    }
}

/// A study's progress taking an engine's member-steps as steps of its current phase.
struct AsSteps<'a>(&'a dyn StudyProgress);

impl crate::backend::Progress for AsSteps<'_> {
    fn add(&self, member_steps: u64) {
        self.0.advance(member_steps);
    }

    fn cancel(&self) -> Option<&crate::error::Cancel> {
        self.0.cancel()
    }
}

/// Extremes and kind of a member's previous chunk.
pub(super) type Previous = ([f64; N_OBSERVABLES], [f64; N_OBSERVABLES], Kind);

/// Largest change of a minimum or maximum relative to the observable's amplitude.
fn change(old: &Previous, min: &[f64; N_OBSERVABLES], max: &[f64; N_OBSERVABLES]) -> f64 {
    (0..N_OBSERVABLES)
        .map(|c| {
            let amp = 0.5 * (max[c] - min[c]);
            let d = (old.0[c] - min[c]).abs().max((old.1[c] - max[c]).abs());
            if d == 0.0 { 0.0 } else { d / amp.max(1e-300) }
        })
        .fold(0.0, f64::max)
}

/// True when the stroboscopic points come back closer in the second half of `points`
/// than in the first: an orbit still converging, not a quasi-periodic or chaotic attractor
/// (whose returns keep their size). The returns are taken at the lag `k <= p_max` where
/// they are closest: a period-3 orbit still converging returns every third point, while
/// its successive points stay far apart (lag 1 alone passed such a transient for
/// quasi-periodic motion).
fn contracting(points: &[State], p_max: usize) -> bool {
    let lags = p_max.max(1).min(points.len() / 5);
    if lags == 0 {
        return true;
    }
    let returns = |k: usize| -> Vec<f64> {
        points
            .iter()
            .zip(&points[k..])
            .map(|(a, b)| state_distance(a, b))
            .collect()
    };
    let mean = |s: &[f64]| s.iter().sum::<f64>() / s.len().max(1) as f64;
    let Some(closest) = (1..=lags)
        .map(returns)
        .min_by(|a, b| mean(a).total_cmp(&mean(b)))
    else {
        return true;
    };
    let half = closest.len() / 2;
    mean(&closest[half..]) < 0.9 * mean(&closest[..half])
}

/// Integrates every member of `ensemble` to its steady state.
pub fn converge(
    backend: &dyn Backend,
    ensemble: &Ensemble,
    opts: &ConvergeOptions,
    progress: &dyn StudyProgress,
) -> Result<Vec<SteadyState>> {
    ensemble.validate()?;
    opts.validate()?;
    let n = ensemble.len();
    let tol = opts.amplitude_tolerance();
    let popts = opts.period_options();
    let keep = (4 * opts.p_max).max(1);
    let mut state: Vec<State> = ensemble.members.iter().map(|m| m.y0).collect();
    let mut done = vec![0u64; n];
    let mut previous: Vec<Option<Previous>> = vec![None; n];
    let mut results: Vec<Option<SteadyState>> = vec![None; n];
    let mut active: Vec<usize> = (0..n).collect();
    let mut tries = vec![0usize; n];
    let near: Vec<PeriodOptions> = NEWTON_START_TOLS
        .iter()
        .map(|&t| PeriodOptions {
            tol: t.max(popts.tol),
            ..popts
        })
        .collect();
    // Jumps through the engine where it runs f64 tangents, else one member at a time.
    let batched = opts.newton && batched_on(backend);
    let mut first = true;
    // Each chunk's result storage serves the next chunk (no fresh pages per chunk).
    let mut spare = Spare::default();
    while !active.is_empty() {
        progress.check_stop()?;
        let lead = if first { opts.transient_periods } else { 0 };
        let config = RunConfig {
            steps: opts.steps,
            transient_periods: lead + opts.chunk_periods - opts.record_periods,
            record_periods: opts.record_periods,
            strobe_keep: keep,
            precision: opts.precision,
            tangents: Default::default(),
        };
        let sub = ensemble.restarted(active.iter().map(|&i| (i, state[i])));
        // The first chunk carries the transient, most of the work, and nothing settles
        // before it ends: it is a phase of its own, counted in member-steps.
        let r = if first && progress.phased() {
            let steps = crate::ensemble::Plan::new(&sub, &config)?.member_steps();
            progress.phase("transient member-steps", steps);
            let r = backend.run_reusing(&sub, &config, &AsSteps(progress), &mut spare)?;
            progress.phase("members settled", n as u64);
            r
        } else {
            backend.run_reusing(&sub, &config, &Quiet(progress), &mut spare)?
        };
        let mut still = Vec::new();
        let mut candidates: Vec<Candidate> = Vec::new();
        let mut settled = 0u64;
        for (j, &i) in active.iter().enumerate() {
            let m = &r.members[j];
            let before = done[i];
            done[i] += r.total_periods;
            if let MemberStatus::Diverged { period } = m.status {
                results[i] = Some(SteadyState {
                    features: Features {
                        kind: Kind::Diverged,
                        orbit: Vec::new(),
                        min: [f64::NAN; N_OBSERVABLES],
                        max: [f64::NAN; N_OBSERVABLES],
                        contact_lost_fraction: f64::NAN,
                    },
                    final_state: m.final_state,
                    periods: before + period,
                    steps_per_period: m.steps_per_period,
                    diverged_in_period: Some(before + period),
                });
                settled += 1;
                continue;
            }
            let points = r.strobe(j);
            let kind = match detect_period(points, &popts) {
                Some(p) => Kind::Periodic(p),
                None => Kind::NonPeriodic,
            };
            let converged = match (&previous[i], kind) {
                (Some(old), Kind::Periodic(_)) => {
                    old.2 == kind && change(old, &m.min, &m.max) <= tol
                }
                // Without a period, a transient still dying out (its stroboscopic steps
                // shrink) must not pass for quasi-periodic motion.
                (Some(old), Kind::NonPeriodic) => {
                    old.2 == kind
                        && !contracting(points, opts.p_max)
                        && change(old, &m.min, &m.max) <= opts.nonperiodic_tol
                }
                _ => false,
            };
            let out_of_budget = done[i].saturating_add(opts.chunk_periods) > opts.max_periods;
            if converged || out_of_budget {
                let orbit = match kind {
                    Kind::Periodic(p) => points[points.len() - p..].to_vec(),
                    _ => Vec::new(),
                };
                results[i] = Some(SteadyState {
                    features: Features {
                        kind: if converged { kind } else { Kind::Unconverged },
                        orbit,
                        min: m.min,
                        max: m.max,
                        contact_lost_fraction: r.contact_lost_fraction(j),
                    },
                    final_state: m.final_state,
                    periods: done[i],
                    steps_per_period: m.steps_per_period,
                    diverged_in_period: None,
                });
                settled += 1;
            } else {
                // A member not yet converged tries (after its first chunk too: a jump is
                // cheaper than the chunk its first comparison would take).
                if opts.newton
                    && let Some(near) = near.get(tries[i])
                    && let Some(p) = detect_period(points, near)
                {
                    candidates.push(Candidate {
                        member: i,
                        period: p,
                        steps: m.steps_per_period,
                    });
                }
                previous[i] = Some((m.min, m.max, kind));
                state[i] = m.final_state;
                still.push(i);
            }
        }
        spare.keep(r);
        let jumps: Vec<Option<(State, Previous)>> = if batched && !candidates.is_empty() {
            newton_jumps(backend, ensemble, opts, &candidates, &state)?
        } else {
            candidates
                .par_iter()
                .map(|c| {
                    let member = &ensemble.members[c.member];
                    let vehicle = &ensemble.vehicles[member.vehicle];
                    newton_jump(
                        vehicle,
                        &member.excitation,
                        c.steps,
                        &state[c.member],
                        (c.period, opts.record_periods),
                    )
                })
                .collect()
        };
        for (c, jump) in candidates.iter().zip(jumps) {
            let i = c.member;
            tries[i] = if jump.is_some() {
                near.len()
            } else {
                tries[i] + 1
            };
            if let Some((y, orbit)) = jump {
                // The next chunk is compared with the orbit itself.
                state[i] = y;
                previous[i] = Some(orbit);
            }
        }
        progress.settled(settled);
        active = still;
        first = false;
    }
    results
        .into_iter()
        .collect::<Option<Vec<_>>>()
        .ok_or_else(|| QcarError::Internal("a member was left without a steady state".into()))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::backend::cpu::CpuBackend;

    /// What lets one chunk decide after a jump: the extremes `newton_jump` gives its
    /// orbit are those the engine's record window finds when it runs on that orbit. At
    /// 0.5412 and 3.7687 Hz an extreme falls on the window's first samples, where a
    /// single orbit's samples would miss its refinement (changes of 1e-6 and 1e-5).
    #[test]
    fn a_jumps_extremes_are_those_of_a_chunk_on_its_orbit() {
        let vehicle = VehicleParams::default();
        let opts = ConvergeOptions::default();
        let cpu = CpuBackend::new(Some(1));
        let cases = [
            (0.54121608, 1, 16),
            (3.7686649, 1, 16),
            (3.7686649, 1, 1),
            (3.7686649, 2, 16),
            (12.0, 1, 16),
        ];
        for (f, period, record) in cases {
            let excitation = Excitation { phi0: 0.05, f };
            let mut ens = Ensemble::new(vehicle);
            ens.push(excitation, [0.0; 4]);
            let config = RunConfig {
                steps: opts.steps,
                transient_periods: 256,
                record_periods: record,
                strobe_keep: 1,
                precision: Precision::F64,
                tangents: Default::default(),
            };
            let settled = &cpu.run(&ens, &config, &NoProgress).unwrap().members[0];
            let (orbit, previous) = newton_jump(
                &vehicle,
                &excitation,
                settled.steps_per_period,
                &settled.final_state,
                (period, record),
            )
            .unwrap();
            assert_eq!(previous.2, Kind::Periodic(period));
            let on_orbit = ens.restarted([(0, orbit)]);
            let config = RunConfig {
                transient_periods: opts.chunk_periods - record,
                ..config
            };
            let chunk = &cpu.run(&on_orbit, &config, &NoProgress).unwrap().members[0];
            let d = change(&previous, &chunk.min, &chunk.max);
            assert!(
                d <= 1e-9,
                "f = {f}, K = {period}, window {record}: change {d}"
            );
        }
    }
}
