//! Attractor identification: what a converged member settled on, whether two members
//! settled on the same attractor, and stable labels for the distinct attractors of a set
//! of members (in the manner of Attractors.jl's featurizing: orbits for periodic motion,
//! amplitudes otherwise).

use serde::{Deserialize, Serialize};

use crate::model::{N_OBSERVABLES, State, state_distance, state_norm};

/// What a member's steady state is.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
pub enum Kind {
    /// Periodic with this period (in forcing periods).
    Periodic(usize),
    /// Converged amplitudes but no period up to `p_max`: quasi-periodic or chaotic.
    NonPeriodic,
    /// Did not settle within the period budget.
    Unconverged,
    /// Ran away.
    Diverged,
}

impl Kind {
    /// `periodic`, `nonperiodic`, `unconverged` or `diverged`.
    pub fn label(&self) -> &'static str {
        match self {
            Kind::Periodic(_) => "periodic",
            Kind::NonPeriodic => "nonperiodic",
            Kind::Unconverged => "unconverged",
            Kind::Diverged => "diverged",
        }
    }

    /// The period, for periodic motion.
    pub fn period(&self) -> Option<usize> {
        match self {
            Kind::Periodic(p) => Some(*p),
            _ => None,
        }
    }

    /// True for the attractors proper (periodic or non-periodic motion).
    pub fn is_attractor(&self) -> bool {
        matches!(self, Kind::Periodic(_) | Kind::NonPeriodic)
    }
}

/// The features of one member's steady state (NaN values travel as `null` in
/// checkpoint files).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Features {
    /// Kind of motion.
    pub kind: Kind,
    /// The stroboscopic orbit: the last `p` points for period `p` (empty otherwise).
    pub orbit: Vec<State>,
    /// Minima of x1, x2, travel, tyre force, body acceleration over the recorded window.
    #[serde(with = "crate::analysis::serde_nan")]
    pub min: [f64; N_OBSERVABLES],
    /// Maxima of the same.
    #[serde(with = "crate::analysis::serde_nan")]
    pub max: [f64; N_OBSERVABLES],
    /// Fraction of the recorded window with the tyre force over the wheel load
    /// (`F_t > W`; airborne with unilateral contact); NaN where not known (diverged).
    #[serde(with = "crate::analysis::serde_nan::scalar")]
    pub contact_lost_fraction: f64,
}

impl Features {
    /// `(max - min)/2` of each observable.
    pub fn amplitudes(&self) -> [f64; N_OBSERVABLES] {
        std::array::from_fn(|c| 0.5 * (self.max[c] - self.min[c]))
    }
}

/// Tolerances for telling attractors apart.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct MatchOptions {
    /// Periodic orbits coincide when every point of one lies within `orbit_tol` (relative
    /// to the larger orbit's largest point norm) of a point of the other.
    pub orbit_tol: f64,
    /// Non-periodic attractors coincide when the displacement amplitudes (x1, x2,
    /// travel) agree within `amplitude_tol` (relative): the extremes of chaotic motion over
    /// a finite window scatter by a few per cent.
    pub amplitude_tol: f64,
}

impl Default for MatchOptions {
    fn default() -> Self {
        MatchOptions {
            orbit_tol: 1e-3,
            amplitude_tol: 5e-2,
        }
    }
}

/// Whether two members are on the same attractor. Periodic orbits are compared as sets,
/// so the point of the orbit each member ended on does not matter.
pub fn same_attractor(a: &Features, b: &Features, opts: &MatchOptions) -> bool {
    match (a.kind, b.kind) {
        (Kind::Periodic(p), Kind::Periodic(q)) if p == q => {
            let scale = a
                .orbit
                .iter()
                .chain(&b.orbit)
                .map(state_norm)
                .fold(0.0, f64::max);
            let tol = opts.orbit_tol * scale;
            let covered = |x: &[State], y: &[State]| {
                x.iter()
                    .all(|p| y.iter().any(|q| state_distance(p, q) <= tol))
            };
            covered(&a.orbit, &b.orbit) && covered(&b.orbit, &a.orbit)
        }
        (Kind::NonPeriodic, Kind::NonPeriodic) => {
            let (x, y) = (a.amplitudes(), b.amplitudes());
            x[..3]
                .iter()
                .zip(&y[..3])
                .all(|(u, v)| (u - v).abs() <= opts.amplitude_tol * u.abs().max(v.abs()))
        }
        (Kind::Unconverged, Kind::Unconverged) | (Kind::Diverged, Kind::Diverged) => true,
        _ => false,
    }
}

/// One distinct attractor of a set of members.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Attractor {
    /// Stable label: attractors sorted by kind, then period, then amplitude of x1.
    pub label: usize,
    /// Kind (period).
    pub kind: Kind,
    /// Index of the first member found on it.
    pub representative: usize,
    /// Members on it.
    pub count: usize,
    /// `count` over the number of members.
    pub fraction: f64,
    /// Amplitudes of its representative (x1, x2, travel m; tyre force N; body acc. m/s^2).
    #[serde(with = "crate::analysis::serde_nan")]
    pub amplitudes: [f64; N_OBSERVABLES],
    /// Its representative's contact-lost fraction (NaN where not known).
    #[serde(with = "crate::analysis::serde_nan::scalar")]
    pub contact_lost_fraction: f64,
}

/// Groups members by attractor. Members are visited in order and join the first group
/// whose representative (first member) matches, so the result depends only on the
/// members' features and order. Labels are then sorted so that they are stable:
/// periodic before non-periodic before unconverged before diverged, by period, then by
/// increasing x1 amplitude (label 0 is the lowest periodic branch).
pub fn cluster(members: &[Features], opts: &MatchOptions) -> (Vec<usize>, Vec<Attractor>) {
    let mut reps: Vec<usize> = Vec::new();
    let mut group_of = Vec::with_capacity(members.len());
    for (i, m) in members.iter().enumerate() {
        match reps
            .iter()
            .position(|&r| same_attractor(&members[r], m, opts))
        {
            Some(g) => group_of.push(g),
            None => {
                reps.push(i);
                group_of.push(reps.len() - 1);
            }
        }
    }
    let mut order: Vec<usize> = (0..reps.len()).collect();
    order.sort_by(|&a, &b| {
        let (fa, fb) = (&members[reps[a]], &members[reps[b]]);
        fa.kind
            .cmp(&fb.kind)
            .then(fa.amplitudes()[0].total_cmp(&fb.amplitudes()[0]))
            .then(reps[a].cmp(&reps[b]))
    });
    let mut label_of_group = vec![0; reps.len()];
    for (label, &g) in order.iter().enumerate() {
        label_of_group[g] = label;
    }
    let labels: Vec<usize> = group_of.iter().map(|&g| label_of_group[g]).collect();
    let total = members.len().max(1);
    let attractors = order
        .iter()
        .enumerate()
        .map(|(label, &g)| {
            let count = labels.iter().filter(|&&l| l == label).count();
            let rep = &members[reps[g]];
            Attractor {
                label,
                kind: rep.kind,
                representative: reps[g],
                count,
                fraction: count as f64 / total as f64,
                amplitudes: rep.amplitudes(),
                contact_lost_fraction: rep.contact_lost_fraction,
            }
        })
        .collect();
    (labels, attractors)
}
