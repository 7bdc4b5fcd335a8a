//! A plain ensemble run as tables (`qcar ensemble`'s CSVs): one row per member with its
//! extremes, final state and, where carried, Floquet multipliers and Lyapunov exponent;
//! and the stroboscopic points each member kept.

use super::table::{ColumnValues, STATE_COLUMNS, Table};
use crate::analysis::floquet::multipliers;
use crate::ensemble::{Ensemble, EnsembleResult, Tangents};
use crate::integrate::MemberStatus;
use crate::model::OBSERVABLE_COLUMNS;

/// One row per member: `member, f_hz, phi0_m, status`, the minimum and maximum of each
/// observable (`x1_min_m, x1_max_m, ...`), the final state, the member's steps per
/// period, the period it diverged in (empty where it did not) and `contact_lost_fraction`
/// (the share of the recorded window with the tyre force over the wheel load; NaN for a
/// diverged member); with the monodromy carried, the eigenvalues of the monodromy of the
/// last K periods by falling modulus (`mu1_re, mu1_im, ..., mu4_im`) and the largest
/// modulus `max_abs_mu`; with the Lyapunov vector, `lyapunov_1_s` (1/s). A diverged
/// member's tangent cells are empty.
pub fn members_table(ens: &Ensemble, result: &EnsembleResult, tangents: Tangents) -> Table {
    use ColumnValues::{Float, Int, OptionalFloat, OptionalInt, Text};
    let n = ens.members.len().min(result.members.len());
    let of = |f: &dyn Fn(usize) -> f64| Float((0..n).map(f).collect());
    let mut t = Table::new()
        .with("member", Int((0..n as i64).collect()))
        .with("f_hz", of(&|i| ens.members[i].excitation.f))
        .with("phi0_m", of(&|i| ens.members[i].excitation.phi0))
        .with(
            "status",
            Text(
                (0..n)
                    .map(|i| result.members[i].status.label().to_string())
                    .collect(),
            ),
        );
    for (c, (name, unit)) in OBSERVABLE_COLUMNS.iter().enumerate() {
        t = t
            .with(
                format!("{name}_min_{unit}"),
                of(&|i| result.members[i].min[c]),
            )
            .with(
                format!("{name}_max_{unit}"),
                of(&|i| result.members[i].max[c]),
            );
    }
    for (c, name) in STATE_COLUMNS.iter().enumerate() {
        t = t.with(*name, of(&|i| result.members[i].final_state[c]));
    }
    t = t
        .with(
            "steps_per_period",
            Int((0..n)
                .map(|i| i64::from(result.members[i].steps_per_period))
                .collect()),
        )
        .with(
            "diverged_in_period",
            OptionalInt(
                (0..n)
                    .map(|i| match result.members[i].status {
                        MemberStatus::Ok => None,
                        MemberStatus::Diverged { period } => Some(period as i64),
                    })
                    .collect(),
            ),
        )
        .with(
            "contact_lost_fraction",
            of(&|i| result.contact_lost_fraction(i)),
        );
    if tangents.monodromy {
        // Eigenvalues by falling modulus, then the largest modulus.
        let mus: Vec<Option<Vec<f64>>> = (0..n)
            .map(|i| {
                result.monodromy(i).map(|m| {
                    let mu = multipliers(m);
                    let mut v: Vec<f64> = mu.iter().flat_map(|z| [z.re, z.im]).collect();
                    v.push(mu[0].norm());
                    v
                })
            })
            .collect();
        let column =
            |k: usize| OptionalFloat(mus.iter().map(|m| m.as_ref().map(|v| v[k])).collect());
        for k in 1..=4 {
            t = t
                .with(format!("mu{k}_re"), column(2 * (k - 1)))
                .with(format!("mu{k}_im"), column(2 * (k - 1) + 1));
        }
        t = t.with("max_abs_mu", column(8));
    }
    if tangents.lyapunov {
        t = t.with(
            "lyapunov_1_s",
            OptionalFloat((0..n).map(|i| result.lyapunov(i)).collect()),
        );
    }
    t
}

/// The stroboscopic points each member kept: `member, k` and its state `y(kT)`.
pub fn strobe_points_table(result: &EnsembleResult) -> Table {
    use ColumnValues::{Float, Int};
    let rows: Vec<(usize, u64, &crate::model::State)> = result
        .members
        .iter()
        .enumerate()
        .flat_map(|(i, o)| {
            result
                .strobe(i)
                .iter()
                .enumerate()
                .map(move |(j, p)| (i, o.strobe_first + j as u64, p))
        })
        .collect();
    let mut t = Table::new()
        .with("member", Int(rows.iter().map(|r| r.0 as i64).collect()))
        .with("k", Int(rows.iter().map(|r| r.1 as i64).collect()));
    for (c, name) in STATE_COLUMNS.iter().enumerate() {
        t = t.with(*name, Float(rows.iter().map(|r| r.2[c]).collect()));
    }
    t
}
