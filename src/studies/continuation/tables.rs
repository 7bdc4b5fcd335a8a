//! A continuation's results as tables: the branch CSV's, the events CSV's and the
//! attractors CSV's of `--from-attractors`.

use super::{Branch, FoundAttractor, Parameter};
use crate::studies::table::{ColumnValues, Table};

/// The points of `branches` (numbered in their order) as a table, the branch CSV's:
/// `branch` numbers the branches of a run (0 first; a period-doubled branch switched onto,
/// or a branch of another attractor, after it), `point` a point's index on its branch in
/// the order of the continuation; then its excitation, fixed point, amplitudes, the
/// multipliers' largest modulus, stability, period, steps per period, contact-loss share
/// and lift-off margin; `in_range` is false on a stretch beyond the range that the branch
/// came back from.
pub fn branch_table(branches: &[&Branch]) -> Table {
    use ColumnValues::{Bool, Float, Int};
    let rows: Vec<(usize, usize, &Branch, &super::BranchPoint)> = branches
        .iter()
        .enumerate()
        .flat_map(|(id, b)| {
            b.points
                .iter()
                .enumerate()
                .map(move |(k, p)| (id, k, *b, p))
        })
        .collect();
    let float = |f: &dyn Fn(&super::BranchPoint) -> f64| {
        Float(rows.iter().map(|(_, _, _, p)| f(p)).collect())
    };
    let mut t = Table::new()
        .with("branch", Int(rows.iter().map(|r| r.0 as i64).collect()))
        .with("point", Int(rows.iter().map(|r| r.1 as i64).collect()))
        .with("f_hz", float(&|p| p.excitation.f))
        .with("phi0_m", float(&|p| p.excitation.phi0));
    for (c, name) in crate::studies::table::STATE_COLUMNS.iter().enumerate() {
        t = t.with(*name, float(&|p| p.fixed_point[c]));
    }
    for (k, name) in crate::studies::table::amplitude_columns()
        .into_iter()
        .enumerate()
    {
        t = t.with(name, float(&|p| p.amplitudes()[k]));
    }
    t.with("max_abs_mu", float(&|p| p.max_abs_multiplier()))
        .with(
            "stable",
            Bool(rows.iter().map(|(_, _, _, p)| p.is_stable()).collect()),
        )
        .with(
            "period",
            Int(rows.iter().map(|(_, _, _, p)| p.period as i64).collect()),
        )
        .with(
            "steps_per_period",
            Int(rows
                .iter()
                .map(|(_, _, _, p)| p.steps_per_period as i64)
                .collect()),
        )
        .with("contact_lost_fraction", float(&|p| p.contact_lost_fraction))
        .with("lift_off_margin", float(&|p| p.lift_off_margin))
        .with(
            "in_range",
            Bool(
                rows.iter()
                    .map(|(_, _, b, p)| b.spec.in_range(b.spec.parameter.value(&p.excitation)))
                    .collect(),
            ),
        )
}

/// The events of `branches` as a table, the events CSV's: each branch's events, then
/// those beyond its range. An event lies between points `point` and `point + 1` of its
/// branch (absent: on a stretch beyond the range that did not come back, which the branch
/// table leaves out). `steps_per_period` is the finest count of its refinement;
/// `relative_change_at_2n` its relative move in the last doubling of the steps;
/// `error_f_hz` (a branch in f) or `error_phi0_m` (a branch in phi0) its estimated error,
/// the larger of that move and the 1e-10 rounding floor.
pub fn events_table(branches: &[&Branch]) -> Table {
    use ColumnValues::{Bool, Float, Int, OptionalFloat, OptionalInt, Text};
    let rows: Vec<(usize, Option<usize>, &Branch, &super::Event)> = branches
        .iter()
        .enumerate()
        .flat_map(|(id, b)| {
            let on = b
                .events
                .iter()
                .map(move |e| (id, Some(e.after_point), *b, e));
            let off = b.beyond.iter().map(move |e| (id, None, *b, e));
            on.chain(off)
        })
        .collect();
    let float =
        |f: &dyn Fn(&super::Event) -> f64| Float(rows.iter().map(|(_, _, _, e)| f(e)).collect());
    let int = |f: &dyn Fn(&super::Event) -> usize| {
        Int(rows.iter().map(|(_, _, _, e)| f(e) as i64).collect())
    };
    let error = |frequency: bool| {
        OptionalFloat(
            rows.iter()
                .map(|(_, _, b, e)| {
                    let in_f = matches!(b.spec.parameter, Parameter::Frequency { .. });
                    e.error_estimate().filter(|_| in_f == frequency)
                })
                .collect(),
        )
    };
    Table::new()
        .with("branch", Int(rows.iter().map(|r| r.0 as i64).collect()))
        .with(
            "point",
            OptionalInt(rows.iter().map(|r| r.1.map(|p| p as i64)).collect()),
        )
        .with(
            "kind",
            Text(
                rows.iter()
                    .map(|(_, _, _, e)| e.kind.label().to_string())
                    .collect(),
            ),
        )
        .with("f_hz", float(&|e| e.point.excitation.f))
        .with("phi0_m", float(&|e| e.point.excitation.phi0))
        .with("amp_x1_m", float(&|e| e.point.amplitudes()[0]))
        .with("amp_x2_m", float(&|e| e.point.amplitudes()[1]))
        .with("period", int(&|e| e.point.period))
        .with(
            "steps_per_period",
            int(&|e| e.point.steps_per_period as usize),
        )
        .with(
            "relative_change_at_2n",
            OptionalFloat(
                rows.iter()
                    .map(|(_, _, _, e)| e.relative_change_at_double_steps())
                    .collect(),
            ),
        )
        .with("error_f_hz", error(true))
        .with("error_phi0_m", error(false))
        .with(
            "in_range",
            Bool(
                rows.iter()
                    .map(|(_, _, b, e)| b.spec.in_range(e.value()))
                    .collect(),
            ),
        )
}

/// The attractors `continue --from-attractors` found as a table, the attractors CSV's:
/// one row per attractor of the multistart ensemble (placed by `parameter`, the
/// continuation's), with the branch (of the branch table) it lies on; `branch` is absent,
/// and `note` says why, where it has none.
pub fn attractors_table(found: &[FoundAttractor], parameter: &Parameter) -> Table {
    use ColumnValues::{Float, Int, OptionalInt, Text};
    let float = |f: &dyn Fn(&FoundAttractor) -> f64| Float(found.iter().map(f).collect());
    Table::new()
        .with("f_hz", float(&|a| parameter.excitation(a.at).f))
        .with("phi0_m", float(&|a| parameter.excitation(a.at).phi0))
        .with("label", Int(found.iter().map(|a| a.label as i64).collect()))
        .with(
            "kind",
            Text(found.iter().map(|a| a.kind.label().to_string()).collect()),
        )
        .with(
            "period",
            OptionalInt(
                found
                    .iter()
                    .map(|a| a.kind.period().map(|p| p as i64))
                    .collect(),
            ),
        )
        .with("count", Int(found.iter().map(|a| a.count as i64).collect()))
        .with("amp_x1_m", float(&|a| a.amplitudes[0]))
        .with("amp_x2_m", float(&|a| a.amplitudes[1]))
        .with(
            "branch",
            OptionalInt(found.iter().map(|a| a.branch.map(|b| b as i64)).collect()),
        )
        .with(
            "note",
            Text(
                found
                    .iter()
                    .map(|a| a.note.clone().unwrap_or_default())
                    .collect(),
            ),
        )
}
