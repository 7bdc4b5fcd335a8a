//! The attractor mapper shared by maps, basins and multistart sweeps: it integrates
//! members to their steady states, identifies each (period, orbit, amplitudes) and groups
//! those on the same attractor, returning labels plus an attractor table, as the mappers
//! of Attractors.jl do.

use serde::{Deserialize, Serialize};

use super::{ConvergeOptions, StudyProgress, converge};
use crate::analysis::attractors::{Attractor, Features, MatchOptions, cluster};
use crate::backend::Backend;
use crate::ensemble::Ensemble;
use crate::error::Result;

use super::SteadyState;

/// How steady states are found and told apart.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct AttractorMapper {
    /// The steady-state search (chunks, tolerances, period detection).
    pub converge: ConvergeOptions,
    /// When two steady states are the same attractor.
    pub matching: MatchOptions,
}

/// The attractors of one group of members.
#[derive(Debug, Clone, PartialEq)]
pub struct Mapped {
    /// Each member's attractor label, in the group's order.
    pub labels: Vec<usize>,
    /// The attractors by label (unconverged and diverged groups included), with their
    /// basin fractions within the group.
    pub attractors: Vec<Attractor>,
}

impl AttractorMapper {
    /// A mapper with these options.
    pub fn new(converge: ConvergeOptions, matching: MatchOptions) -> Self {
        AttractorMapper { converge, matching }
    }

    /// Checks the options.
    pub fn validate(&self) -> Result<()> {
        self.converge.validate()
    }

    /// Integrates every member of `ensemble` to its steady state.
    pub fn steady_states(
        &self,
        backend: &dyn Backend,
        ensemble: &Ensemble,
        progress: &dyn StudyProgress,
    ) -> Result<Vec<SteadyState>> {
        converge(backend, ensemble, &self.converge, progress)
    }

    /// Labels `features` (one group: a cell, a frequency, a basin) with their attractors.
    pub fn label(&self, features: &[Features]) -> Mapped {
        let (labels, attractors) = cluster(features, &self.matching);
        Mapped { labels, attractors }
    }

    /// Integrates `ensemble`, whose members form consecutive groups of `group_size`, and
    /// labels each group on its own; returns per group its attractors and the members'
    /// steady states.
    pub fn map_groups(
        &self,
        backend: &dyn Backend,
        ensemble: &Ensemble,
        group_size: usize,
        progress: &dyn StudyProgress,
    ) -> Result<Vec<(Mapped, Vec<SteadyState>)>> {
        let groups = ensemble.len().div_ceil(group_size.max(1));
        let mut sizes = vec![group_size.max(1); groups];
        if let Some(last) = sizes.last_mut() {
            *last = ensemble.len() - (groups - 1) * group_size.max(1);
        }
        self.map_sized_groups(backend, ensemble, &sizes, progress)
    }

    /// As [`AttractorMapper::map_groups`], with consecutive groups of the given sizes
    /// (summing to the ensemble's length).
    pub fn map_sized_groups(
        &self,
        backend: &dyn Backend,
        ensemble: &Ensemble,
        sizes: &[usize],
        progress: &dyn StudyProgress,
    ) -> Result<Vec<(Mapped, Vec<SteadyState>)>> {
        let states = self.steady_states(backend, ensemble, progress)?;
        let mut rest = &states[..];
        let mut out = Vec::with_capacity(sizes.len());
        for &n in sizes {
            let (group, tail) = rest.split_at(n.min(rest.len()));
            rest = tail;
            let features: Vec<Features> = group.iter().map(|s| s.features.clone()).collect();
            out.push((self.label(&features), group.to_vec()));
        }
        Ok(out)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::analysis::attractors::Kind;
    use crate::backend::{CpuBackend, NoProgress};
    use crate::model::{Excitation, VehicleParams};

    /// Inside the body resonance's hysteresis window at 1 m (0.8 Hz), a rest start and a
    /// start in the upper branch's basin (a pixel of `qcar basin`) reach two different
    /// period-1 attractors; the same starts repeated land on the same two.
    #[test]
    fn groups_are_labelled_on_their_own() {
        let mut ens = Ensemble::new(VehicleParams::default());
        let exc = Excitation { phi0: 1.0, f: 0.8 };
        let upper = [-20.0, -128.57142857142858, 0.0, 0.0];
        for y0 in [[0.0; 4], upper, [0.0; 4], upper] {
            ens.push(exc, y0);
        }
        let mapper = AttractorMapper::default();
        let groups = mapper
            .map_groups(&CpuBackend::new(None), &ens, 2, &NoProgress)
            .unwrap();
        assert_eq!(groups.len(), 2);
        for (mapped, states) in &groups {
            assert_eq!(states.len(), 2);
            assert_eq!(mapped.labels, [0, 1], "{:?}", mapped.attractors);
            assert!(
                mapped
                    .attractors
                    .iter()
                    .all(|a| a.kind == Kind::Periodic(1))
            );
            assert!(mapped.attractors[1].amplitudes[0] > 3.0 * mapped.attractors[0].amplitudes[0]);
            assert_eq!(mapped.attractors[0].fraction, 0.5);
        }
    }
}
