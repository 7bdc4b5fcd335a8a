//! Every attractor on a branch: a multistart ensemble at a few parameter values finds the
//! periodic attractors there; Newton's method turns each into its own orbit, and the
//! branch through it is continued both ways ([`continue_through`]), unless the orbit lies
//! on a branch continued already. Detached branches (isolas) and branches of other periods
//! (a period-K attractor is continued as a period-K orbit) are then drawn as well.

use super::{Branch, ContinuationSpec, continue_branch_watched, continue_through_watched};
use crate::analysis::attractors::Kind;
use crate::backend::Backend;
use crate::ensemble::{Ensemble, Member};
use crate::error::{QcarError, Result};
use crate::model::N_OBSERVABLES;
use crate::studies::orbit::{Orbit, OrbitSpec, find_orbit};
use crate::studies::{AttractorMapper, IcBox, IcMode, StudyProgress, initial_condition};

/// Where to look for attractors, and how.
#[derive(Debug, Clone, PartialEq)]
pub struct AttractorSearch {
    /// The parameter values (Hz or m, as the continuation's parameter) where the ensemble
    /// runs, each inside the continuation's range.
    pub at: Vec<f64>,
    /// Initial conditions per value.
    pub ics: usize,
    /// Their placement.
    pub ic_mode: IcMode,
    /// Their box.
    pub ic_box: IcBox,
    /// Steady-state search and attractor matching.
    pub mapper: AttractorMapper,
}

/// The relative tolerance within which an orbit lies on a branch: its extremes (x1 and
/// x2, min and max) within this fraction of the orbit's size of those interpolated
/// between the two branch points around its parameter value. Loose enough for the
/// branch's linear interpolation between points (the steps turn the tangent by about
/// 0.05 rad), tight enough to tell coexisting orbits apart; too tight only costs a branch
/// continued twice.
pub const ON_BRANCH_TOLERANCE: f64 = 2e-2;

/// One attractor the ensemble found, and the branch it lies on.
#[derive(Debug, Clone, PartialEq)]
pub struct FoundAttractor {
    /// The parameter value where it was found (Hz or m).
    pub at: f64,
    /// Its label among that value's attractors.
    pub label: usize,
    /// What it is.
    pub kind: Kind,
    /// Initial conditions that reached it.
    pub count: usize,
    /// Its representative's amplitudes (x1, x2, travel m; tyre force N; body acc. m/s^2).
    pub amplitudes: [f64; N_OBSERVABLES],
    /// The index of the branch it lies on; `None` where it has none (not periodic, or no
    /// orbit or branch was found: see `note`).
    pub branch: Option<usize>,
    /// Why it has no branch.
    pub note: Option<String>,
}

/// The branch from the range's first end (branch 0, as [`continue_branch`]), then the
/// branch of every periodic attractor the ensemble finds at `search.at` that lies on no
/// branch before it; and every attractor found, with its branch.
pub fn continue_attractors(
    backend: &dyn Backend,
    spec: &ContinuationSpec,
    search: &AttractorSearch,
    progress: &dyn StudyProgress,
) -> Result<(Vec<Branch>, Vec<FoundAttractor>)> {
    spec.validate()?;
    search.mapper.validate()?;
    search.ic_box.validate()?;
    if search.ics == 0 {
        return Err(QcarError::invalid("ics", 0, ">= 1"));
    }
    if search.at.is_empty() {
        return Err(QcarError::invalid(
            "from_attractors",
            "(none)",
            "at least one value of the continued parameter",
        ));
    }
    for &p in &search.at {
        if !spec.in_range(p) {
            return Err(QcarError::invalid(
                "from_attractors",
                p,
                format!(
                    "within the continuation's range {} .. {}",
                    crate::error::number(spec.range.0),
                    crate::error::number(spec.range.1)
                ),
            ));
        }
    }
    let mut ens = Ensemble::new(spec.vehicle);
    for (i, &p) in search.at.iter().enumerate() {
        let excitation = spec.parameter.excitation(p);
        let half = search.ic_box.half_widths(excitation.phi0, excitation.f);
        for j in 0..search.ics {
            ens.members.push(Member {
                excitation,
                y0: initial_condition(search.ic_mode, &half, i as u64, j, search.ics),
                vehicle: 0,
            });
        }
    }
    progress.total(ens.len() as u64);
    let groups = search
        .mapper
        .map_groups(backend, &ens, search.ics, progress)?;
    // Then the branches, an open-ended count of points.
    progress.phase("continuation points", 0);
    let mut branches = vec![continue_branch_watched(spec, progress)?];
    let mut found = Vec::new();
    for (&p, (mapped, states)) in search.at.iter().zip(&groups) {
        let excitation = spec.parameter.excitation(p);
        for a in &mapped.attractors {
            let mut entry = FoundAttractor {
                at: p,
                label: a.label,
                kind: a.kind,
                count: a.count,
                amplitudes: a.amplitudes,
                branch: None,
                note: None,
            };
            let period = match a.kind {
                Kind::Periodic(k) => k,
                Kind::NonPeriodic => {
                    entry.note = Some("not periodic (quasi-periodic or chaotic)".into());
                    found.push(entry);
                    continue;
                }
                Kind::Unconverged => {
                    entry.note = Some("its members had not settled".into());
                    found.push(entry);
                    continue;
                }
                Kind::Diverged => {
                    entry.note = Some("its members diverged".into());
                    found.push(entry);
                    continue;
                }
            };
            let Some(state) = states.get(a.representative) else {
                continue;
            };
            let orbit = match find_orbit(&OrbitSpec {
                vehicle: spec.vehicle,
                excitation,
                period,
                y0: Some(state.final_state),
                steps_per_period: spec.steps_per_period,
            }) {
                Ok(o) => o,
                Err(e @ QcarError::Interrupted { .. }) => return Err(e),
                Err(e) => {
                    entry.note = Some(format!("Newton found no orbit next to it: {e}"));
                    found.push(entry);
                    continue;
                }
            };
            match branch_through_watched(
                &mut branches,
                &ContinuationSpec { period, ..*spec },
                &orbit,
                progress,
            ) {
                Ok(b) => entry.branch = Some(b),
                Err(e @ QcarError::Interrupted { .. }) => return Err(e),
                Err(e) => entry.note = Some(format!("its continuation failed: {e}")),
            }
            found.push(entry);
        }
    }
    Ok((branches, found))
}

/// The index in `branches` of the branch `orbit` lies on (one of `spec`'s parameter and
/// period, [`lies_on`]); where none, the branch through it is continued
/// ([`continue_through`] over `spec`) and added.
pub fn branch_through(
    branches: &mut Vec<Branch>,
    spec: &ContinuationSpec,
    orbit: &Orbit,
) -> Result<usize> {
    branch_through_watched(branches, spec, orbit, &crate::backend::NoProgress)
}

/// [`branch_through`], counting each point of a new branch as a step of `progress`'s
/// current phase.
pub fn branch_through_watched(
    branches: &mut Vec<Branch>,
    spec: &ContinuationSpec,
    orbit: &Orbit,
    progress: &dyn StudyProgress,
) -> Result<usize> {
    if let Some(i) = branches
        .iter()
        .position(|b| b.spec.parameter == spec.parameter && lies_on(orbit, b, spec))
    {
        return Ok(i);
    }
    branches.push(continue_through_watched(spec, orbit, progress)?);
    Ok(branches.len() - 1)
}

/// Whether `orbit` lies on `branch` (same period, extremes within
/// [`ON_BRANCH_TOLERANCE`] of the branch's, interpolated between the points around its
/// parameter value, on any stretch of the branch that passes it).
pub fn lies_on(orbit: &Orbit, branch: &Branch, spec: &ContinuationSpec) -> bool {
    let p = spec.parameter.value(&orbit.excitation);
    let size = (0..2)
        .map(|c| orbit.max[c].abs().max(orbit.min[c].abs()))
        .fold(0.0, f64::max)
        .max(f64::MIN_POSITIVE);
    branch.points.windows(2).any(|w| {
        let (a, b) = (&w[0], &w[1]);
        if a.period != orbit.period {
            return false;
        }
        let (pa, pb) = (
            spec.parameter.value(&a.excitation),
            spec.parameter.value(&b.excitation),
        );
        if (p - pa) * (p - pb) > 0.0 || pa == pb {
            return false;
        }
        let s = (p - pa) / (pb - pa);
        (0..2).all(|c| {
            let max = a.max[c] + s * (b.max[c] - a.max[c]);
            let min = a.min[c] + s * (b.min[c] - a.min[c]);
            (max - orbit.max[c]).abs() <= ON_BRANCH_TOLERANCE * size
                && (min - orbit.min[c]).abs() <= ON_BRANCH_TOLERANCE * size
        })
    })
}
