//! The steady-state search itself: chunks of periods until the extremes settle, with the
//! Newton jumps of `jumps` to shorten slow transients.

use rayon::prelude::*;

use super::jumps::{Candidate, batched_on, newton_jump, newton_jumps};
use super::options::{ConvergeOptions, NEWTON_START_TOLS, Previous, SteadyState};
use super::progress::{AsSteps, Quiet, StudyProgress};
use crate::analysis::attractors::{Features, Kind};
use crate::analysis::{PeriodOptions, detect_period};
use crate::backend::Backend;
use crate::ensemble::{Ensemble, RunConfig, Spare};
use crate::error::{QcarError, Result};
use crate::integrate::MemberStatus;
use crate::model::{N_OBSERVABLES, State, state_distance};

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
    use crate::backend::NoProgress;
    use crate::backend::cpu::CpuBackend;
    use crate::ensemble::Precision;
    use crate::model::{Excitation, VehicleParams};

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
