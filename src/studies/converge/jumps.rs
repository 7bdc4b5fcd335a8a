//! The Newton jumps of the steady-state search ([`super::settle`]): the stable periodic orbit next to a member
//! that is closing in on it, with the extremes a record window on it holds.
//!
//! Where the engine runs f64 tangents, every candidate of a round is solved together: each
//! Newton evaluation (the map `P^K` and its monodromy) is one engine run over all the
//! candidates of a period `K`, and the orbits' extremes are one more plain run. A jump then
//! costs a few member-periods on the engine's vectors or GPU instead of a scalar chunk. The
//! iteration is [`newton`]'s, member by member: the same steps, halving and stops.

use std::collections::BTreeMap;

use super::options::{ConvergeOptions, NEWTON_JUMP_TOL, Previous};
use crate::analysis::attractors::Kind;
use crate::analysis::floquet::multipliers;
use crate::backend::{Backend, NoProgress};
use crate::ensemble::{Ensemble, Precision, RunConfig, Tangents};
use crate::error::Result;
use crate::integrate::{ForcingTable, MemberStatus, Rk4Member};
use crate::model::{Coefficients, Excitation, Matrix, State, VehicleParams, state_norm};
use crate::studies::orbit::{NEWTON_TOLERANCE, newton, newton_step, orbit_extremes};

/// Newton iterations tried before a member goes on without a jump.
pub(super) const NEWTON_ITERATIONS: usize = 8;

/// A member that tries a jump: its index in the ensemble, the period it nearly repeats
/// with (within [`super::options::NEWTON_START_TOLS`]) and its steps per period.
#[derive(Debug, Clone, Copy)]
pub(super) struct Candidate {
    pub member: usize,
    pub period: usize,
    pub steps: u32,
}

/// Whether `backend` can solve the jumps itself: f64 and tangent dynamics.
pub(super) fn batched_on(backend: &dyn Backend) -> bool {
    let caps = backend.capabilities();
    caps.tangents && caps.precisions.contains(&Precision::F64)
}

/// Host bytes a candidate holds at the peak of [`newton_jumps`]: its search, its run's
/// member and outcome with the monodromy, and its result.
pub(super) fn host_bytes_per_candidate() -> u64 {
    use std::mem::size_of;
    let run = RunConfig {
        steps: Default::default(),
        transient_periods: 0,
        record_periods: 1,
        strobe_keep: 1,
        precision: Precision::F64,
        tangents: Tangents {
            monodromy: true,
            monodromy_periods: 1,
            lyapunov: false,
        },
    };
    run.host_bytes_per_member().saturating_add(
        (size_of::<Candidate>() + size_of::<Search>() + size_of::<Option<(State, Previous)>>())
            as u64,
    )
}

/// The orbit a jump lands on and the extremes it is compared with, when the orbit is
/// stable and lies within [`NEWTON_JUMP_TOL`] of where the member stood.
fn accept(start: &State, orbit: State, monodromy: &Matrix) -> Option<State> {
    let moved: State = std::array::from_fn(|c| orbit[c] - start[c]);
    let stable = multipliers(monodromy).iter().all(|mu| mu.norm() < 1.0);
    (stable && state_norm(&moved) <= NEWTON_JUMP_TOL * state_norm(start)).then_some(orbit)
}

/// Periods over which a jump's extremes are sampled: a window's first two and last samples
/// have no parabola through them (see `Extrema`); over two orbits each phase also lies
/// inside, as in a window of two orbits or more. A shorter window (at least one orbit) is
/// sampled as it is.
fn extremes_periods(period: usize, record_periods: u64) -> u64 {
    (2 * period as u64).min(record_periods)
}

/// The stable period-`period` orbit next to `y` (forcing phase 0) of the RK4 map with
/// `steps` steps per period, found by Newton's method one member at a time, with the
/// extremes a record window of `record_periods` on it holds, or `None` where Newton fails,
/// the orbit is not stable or lies farther than [`NEWTON_JUMP_TOL`] from `y`.
pub(super) fn newton_jump(
    vehicle: &VehicleParams,
    excitation: &Excitation,
    steps: u32,
    y: &State,
    (period, record_periods): (usize, u64),
) -> Option<(State, Previous)> {
    let table = ForcingTable::new(steps);
    let member = Rk4Member::new(vehicle, excitation, &table);
    let (orbit, monodromy, _, _) = newton(
        &member,
        y,
        period as u64,
        NEWTON_TOLERANCE,
        NEWTON_ITERATIONS,
    )
    .ok()?;
    let orbit = accept(y, orbit, &monodromy)?;
    let coeffs = Coefficients::from(vehicle);
    let periods = extremes_periods(period, record_periods);
    let extremes = orbit_extremes(&member, &coeffs, &orbit, periods).extrema;
    Some((orbit, (extremes.min, extremes.max, Kind::Periodic(period))))
}

/// Where one candidate's search stands.
enum Search {
    /// Its start state is evaluated next.
    Start,
    /// At `y` (relative residual `r`), trying `y + step * delta` after `iterations`
    /// accepted steps.
    Trying {
        y: State,
        r: f64,
        delta: State,
        step: f64,
        iterations: usize,
    },
    /// Converged on an orbit, with the monodromy there.
    Found(State, Matrix),
    /// Newton failed (ran away, singular, out of iterations).
    Failed,
}

/// The point a search evaluates next.
fn trial_of(search: &Search, start: &State) -> Option<State> {
    match search {
        Search::Start => Some(*start),
        Search::Trying { y, delta, step, .. } => {
            Some(std::array::from_fn(|c| y[c] + step * delta[c]))
        }
        _ => None,
    }
}

/// After an evaluation at `y` that the search accepted (residual `g`, monodromy `m`), the
/// search's next state: converged, failed, or trying a full Newton step.
fn advance(y: State, g: State, m: Matrix, iterations: usize) -> Search {
    let r = state_norm(&g) / state_norm(&y).max(1e-300);
    if r <= NEWTON_TOLERANCE {
        return Search::Found(y, m);
    }
    if iterations >= NEWTON_ITERATIONS {
        return Search::Failed;
    }
    match newton_step(&m, &g) {
        Some(delta) => Search::Trying {
            y,
            r,
            delta,
            step: 1.0,
            iterations,
        },
        None => Search::Failed,
    }
}

/// The engine's run of `states` (one per listed member of `ensemble`) over `periods`
/// periods in f64, with the monodromy over all of them when `monodromy`: per member the
/// end state, the monodromy (`None` where the member ran away or none was carried) and
/// the extremes.
fn run_from(
    backend: &dyn Backend,
    ensemble: &Ensemble,
    opts: &ConvergeOptions,
    members: &[(usize, State)],
    periods: u64,
    monodromy: bool,
) -> Result<Vec<Evaluation>> {
    let sub = ensemble.restarted(members.iter().copied());
    let config = RunConfig {
        steps: opts.steps,
        transient_periods: 0,
        record_periods: periods,
        strobe_keep: 1,
        precision: Precision::F64,
        tangents: Tangents {
            monodromy,
            monodromy_periods: periods as u32,
            lyapunov: false,
        },
    };
    let r = backend.run(&sub, &config, &NoProgress)?;
    Ok((0..members.len())
        .map(|j| {
            let m = &r.members[j];
            Evaluation {
                ok: m.status == MemberStatus::Ok,
                end: m.final_state,
                monodromy: r.monodromy(j).copied(),
                min: m.min,
                max: m.max,
            }
        })
        .collect())
}

/// One member's run in [`run_from`].
struct Evaluation {
    ok: bool,
    end: State,
    monodromy: Option<Matrix>,
    min: [f64; crate::model::N_OBSERVABLES],
    max: [f64; crate::model::N_OBSERVABLES],
}

/// Groups candidate positions `0..n` with what `key` gives them (`None`: left out).
fn grouped<K: Ord>(n: usize, key: impl Fn(usize) -> Option<K>) -> BTreeMap<K, Vec<usize>> {
    let mut groups: BTreeMap<K, Vec<usize>> = BTreeMap::new();
    for k in 0..n {
        if let Some(g) = key(k) {
            groups.entry(g).or_default().push(k);
        }
    }
    groups
}

/// [`newton_jump`] for every candidate at once, through `backend` (which must be
/// [`batched_on`]): each round of Newton evaluations is one f64 tangent run per period,
/// the extremes one plain run per window. `state` holds every member's current state.
pub(super) fn newton_jumps(
    backend: &dyn Backend,
    ensemble: &Ensemble,
    opts: &ConvergeOptions,
    candidates: &[Candidate],
    state: &[State],
) -> Result<Vec<Option<(State, Previous)>>> {
    let start = |k: usize| state[candidates[k].member];
    let mut searches: Vec<Search> = candidates.iter().map(|_| Search::Start).collect();
    loop {
        let rounds = grouped(candidates.len(), |k| {
            trial_of(&searches[k], &start(k)).map(|_| candidates[k].period)
        });
        if rounds.is_empty() {
            break;
        }
        for (period, ks) in rounds {
            let trials: Vec<(usize, State)> = ks
                .iter()
                .filter_map(|&k| Some((candidates[k].member, trial_of(&searches[k], &start(k))?)))
                .collect();
            let evaluations = run_from(backend, ensemble, opts, &trials, period as u64, true)?;
            for ((&k, &(_, y)), e) in ks.iter().zip(&trials).zip(evaluations) {
                let evaluated = e.monodromy.filter(|_| e.ok).map(|m| {
                    let g: State = std::array::from_fn(|c| e.end[c] - y[c]);
                    (g, m)
                });
                searches[k] = match (&searches[k], evaluated) {
                    (Search::Start, Some((g, m))) => advance(y, g, m, 0),
                    (Search::Start, None) => Search::Failed,
                    (
                        &Search::Trying {
                            y: at,
                            r,
                            delta,
                            step,
                            iterations,
                        },
                        evaluated,
                    ) => {
                        let last_try = step <= 1.0 / 64.0;
                        let better = evaluated.filter(|(g, _)| {
                            last_try || state_norm(g) / state_norm(&y).max(1e-300) < r
                        });
                        match (better, last_try) {
                            (Some((g, m)), _) => advance(y, g, m, iterations + 1),
                            (None, true) => Search::Failed,
                            (None, false) => Search::Trying {
                                y: at,
                                r,
                                delta,
                                step: 0.5 * step,
                                iterations,
                            },
                        }
                    }
                    _ => Search::Failed,
                };
            }
        }
    }
    let orbits: Vec<Option<State>> = searches
        .iter()
        .enumerate()
        .map(|(k, s)| match s {
            Search::Found(y, m) => accept(&start(k), *y, m),
            _ => None,
        })
        .collect();
    let mut out: Vec<Option<(State, Previous)>> = candidates.iter().map(|_| None).collect();
    let windows = grouped(candidates.len(), |k| {
        orbits[k].map(|_| extremes_periods(candidates[k].period, opts.record_periods))
    });
    for (periods, ks) in windows {
        let on: Vec<(usize, State)> = ks
            .iter()
            .filter_map(|&k| Some((candidates[k].member, orbits[k]?)))
            .collect();
        let runs = run_from(backend, ensemble, opts, &on, periods, false)?;
        for ((&k, &(_, orbit)), e) in ks.iter().zip(&on).zip(runs) {
            if e.ok {
                let kind = Kind::Periodic(candidates[k].period);
                out[k] = Some((orbit, (e.min, e.max, kind)));
            }
        }
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::backend::CpuBackend;
    use crate::backend::reference::ReferenceBackend;
    use crate::model::state_distance;

    /// The batched jumps land where the scalar ones do, on the CPU engine and the
    /// reference, for members of several periods and one that fails (no orbit nearby).
    #[test]
    fn batched_jumps_agree_with_one_at_a_time() {
        let vehicle = VehicleParams::default();
        let opts = ConvergeOptions::default();
        let cpu = CpuBackend::new(Some(2));
        let mut ens = Ensemble::new(vehicle);
        // (f Hz, phi0 m, period): period-1 orbits at both resonances and off them.
        let cases = [
            (0.8, 1.0, 1),
            (1.2, 0.05, 1),
            (3.7686649, 0.05, 1),
            (12.0, 0.5, 1),
        ];
        for (f, phi0, _) in cases {
            ens.push(Excitation { phi0, f }, [0.0; 4]);
        }
        let config = RunConfig {
            steps: opts.steps,
            transient_periods: 120,
            record_periods: 8,
            strobe_keep: 1,
            precision: Precision::F64,
            tangents: Default::default(),
        };
        let settled = cpu.run(&ens, &config, &NoProgress).unwrap();
        let mut state: Vec<State> = settled.members.iter().map(|m| m.final_state).collect();
        // A start far from any orbit, where Newton must not jump.
        ens.push(Excitation { phi0: 1.0, f: 0.8 }, [0.0; 4]);
        state.push([0.3, -2.0, 0.1, 5.0]);
        let mut candidates: Vec<Candidate> = (0..cases.len())
            .map(|i| Candidate {
                member: i,
                period: cases[i].2,
                steps: settled.members[i].steps_per_period,
            })
            .collect();
        // The same member treated as period 2 (a period-1 orbit is also one of period 2).
        candidates.push(Candidate {
            period: 2,
            ..candidates[2]
        });
        candidates.push(Candidate {
            member: cases.len(),
            period: 1,
            steps: candidates[0].steps,
        });
        let scalar: Vec<Option<(State, Previous)>> = candidates
            .iter()
            .map(|c| {
                let m = &ens.members[c.member];
                newton_jump(
                    &vehicle,
                    &m.excitation,
                    c.steps,
                    &state[c.member],
                    (c.period, opts.record_periods),
                )
            })
            .collect();
        assert!(scalar[..candidates.len() - 1].iter().all(Option::is_some));
        assert!(scalar[candidates.len() - 1].is_none());
        let reference = ReferenceBackend::default();
        for backend in [&cpu as &dyn Backend, &reference] {
            assert!(batched_on(backend));
            let batched = newton_jumps(backend, &ens, &opts, &candidates, &state).unwrap();
            for (k, (a, b)) in scalar.iter().zip(&batched).enumerate() {
                match (a, b) {
                    (Some((ya, pa)), Some((yb, pb))) => {
                        let d = state_distance(ya, yb) / state_norm(ya);
                        assert!(d < 1e-10, "candidate {k}: orbits {d:.1e} apart");
                        assert_eq!(pa.2, pb.2);
                        for c in 0..pa.0.len() {
                            let scale = pa.1[c] - pa.0[c];
                            let dm = (pa.0[c] - pb.0[c]).abs().max((pa.1[c] - pb.1[c]).abs());
                            assert!(
                                dm <= 1e-9 * scale,
                                "candidate {k}, observable {c}: {dm:.1e}"
                            );
                        }
                    }
                    (None, None) => {}
                    _ => panic!("candidate {k}: scalar {a:?}, batched {b:?}"),
                }
            }
        }
    }
}
