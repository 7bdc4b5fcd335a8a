//! Results as tables: named columns, each with its unit and its values. One schema per
//! result, which the CSV writers write as it is, the library hands to callers and the
//! Python package turns into arrays, so a header, a unit and a column cannot drift apart
//! between them.

/// The values of one column, all rows.
#[derive(Debug, Clone, PartialEq)]
pub enum ColumnValues {
    /// Numbers; NaN where the value is undefined (a diverged member's).
    Float(Vec<f64>),
    /// Numbers that may be absent (the CSV leaves the cell empty): an interval with one
    /// realisation, a fold a jump did not end at.
    OptionalFloat(Vec<Option<f64>>),
    /// Counts and indices.
    Int(Vec<i64>),
    /// Counts that may be absent: the period of a motion that has none.
    OptionalInt(Vec<Option<i64>>),
    /// Labels (`up`, `periodic`, `fold`).
    Text(Vec<String>),
    /// Yes or no.
    Bool(Vec<bool>),
}

impl ColumnValues {
    /// Rows.
    pub fn len(&self) -> usize {
        match self {
            ColumnValues::Float(v) => v.len(),
            ColumnValues::OptionalFloat(v) => v.len(),
            ColumnValues::Int(v) => v.len(),
            ColumnValues::OptionalInt(v) => v.len(),
            ColumnValues::Text(v) => v.len(),
            ColumnValues::Bool(v) => v.len(),
        }
    }

    /// Whether it has no rows.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
}

/// One column: its name (as the CSV header has it), its unit and its values.
#[derive(Debug, Clone, PartialEq)]
pub struct Column {
    /// Name, with its unit as a suffix where it has one (`f_hz`, `amp_x1_m`).
    pub name: String,
    /// Unit (`Hz`, `m`, `m/s^2`, `1` for a share); empty for counts and labels.
    pub unit: &'static str,
    /// Values, one per row.
    pub values: ColumnValues,
}

/// A table of equally long columns.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Table {
    columns: Vec<Column>,
}

impl Table {
    /// An empty table.
    pub fn new() -> Self {
        Table::default()
    }

    /// Adds a column, its unit read off its name ([`column_unit`]).
    pub fn with(mut self, name: impl Into<String>, values: ColumnValues) -> Self {
        let name = name.into();
        self.columns.push(Column {
            unit: column_unit(&name),
            name,
            values,
        });
        self
    }

    /// The columns, in order.
    pub fn columns(&self) -> &[Column] {
        &self.columns
    }

    /// The columns, taken: for a caller that moves the values on (into numpy arrays)
    /// without copying them.
    pub fn into_columns(self) -> Vec<Column> {
        self.columns
    }

    /// The column called `name`.
    pub fn column(&self, name: &str) -> Option<&Column> {
        self.columns.iter().find(|c| c.name == name)
    }

    /// The column names, in order: the CSV header.
    pub fn names(&self) -> Vec<&str> {
        self.columns.iter().map(|c| c.name.as_str()).collect()
    }

    /// Rows (0 without columns).
    pub fn rows(&self) -> usize {
        self.columns.first().map_or(0, |c| c.values.len())
    }

    /// Whether every column has as many rows as the first and no name appears twice: what
    /// every table a study builds must be (a check for tests and writers).
    pub fn is_consistent(&self) -> bool {
        let rows = self.rows();
        self.columns.iter().all(|c| c.values.len() == rows)
            && self
                .columns
                .iter()
                .enumerate()
                .all(|(i, c)| self.columns[..i].iter().all(|d| d.name != c.name))
    }
}

/// The columns of a state `(x1, v1, x2, v2)`, as every table names them.
pub const STATE_COLUMNS: [&str; 4] = ["x1_m", "v1_m_s", "x2_m", "v2_m_s"];

/// The amplitude columns of every study's table, `amp_x1_m, amp_x2_m, amp_travel_m,
/// amp_tyre_force_n, amp_body_acc_m_s2`, from the model's list of observables (column `k`
/// is observable `k`).
pub fn amplitude_columns() -> [String; crate::model::N_OBSERVABLES] {
    crate::model::OBSERVABLE_COLUMNS.map(|(name, unit)| format!("amp_{name}_{unit}"))
}

/// The linear modes as a table, `qcar modes --csv`'s: one row per mode, slowest first.
pub fn modes_table(modes: &[crate::model::linear::Mode]) -> Table {
    let of = |f: fn(&crate::model::linear::Mode) -> f64| {
        ColumnValues::Float(modes.iter().map(f).collect())
    };
    Table::new()
        .with(
            "mode",
            ColumnValues::Text(modes.iter().map(|m| m.name.to_string()).collect()),
        )
        .with("f_undamped_hz", of(|m| m.f_undamped_hz))
        .with("f_damped_hz", of(|m| m.f_damped_hz))
        .with("zeta", of(|m| m.zeta))
}

/// Column-name suffixes and the units they stand for, longest first where one ends
/// another (`_n_m` before `_m`).
const UNIT_SUFFIXES: [(&str, &str); 15] = [
    ("_n_s_m", "N s/m"),
    ("_n_m3", "N/m^3"),
    ("_n_m", "N/m"),
    ("_m_s2", "m/s^2"),
    ("_m_s", "m/s"),
    ("_1_s", "1/s"),
    ("_per_s", "1/s"),
    ("_fraction", "1"),
    ("_kg", "kg"),
    ("_hz", "Hz"),
    ("_mm", "mm"),
    ("_n", "N"),
    ("_m", "m"),
    ("_s", "s"),
    ("_w", "W"),
];

/// The unit of a column, read off its name: a vehicle parameter's own (`k_s`: N/m), else
/// its suffix (`amp_x1_m`: m, `body_acc_rms_m_s2`: m/s^2, `f_hz`: Hz,
/// `contact_lost_fraction`: 1, `a_w_m_s2_ci95_low`: m/s^2); empty where the name carries
/// none (counts, multipliers, labels).
pub fn column_unit(name: &str) -> &'static str {
    if let Some(unit) = crate::model::param_unit(name) {
        return unit;
    }
    // A statistic of a metric has the metric's unit.
    let base = ["_mean", "_ci95_low", "_ci95_high"]
        .iter()
        .find_map(|s| name.strip_suffix(s))
        .unwrap_or(name);
    UNIT_SUFFIXES
        .iter()
        .find(|(suffix, _)| base.ends_with(suffix))
        .map_or("", |&(_, unit)| unit)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn units_come_from_the_names() {
        assert_eq!(column_unit("f_hz"), "Hz");
        assert_eq!(column_unit("amp_tyre_force_n"), "N");
        assert_eq!(column_unit("a_w_m_s2"), "m/s^2");
        assert_eq!(column_unit("a_w_m_s2_ci95_low"), "m/s^2");
        assert_eq!(column_unit("contact_lost_fraction_mean"), "1");
        assert_eq!(column_unit("k_s"), "N/m");
        assert_eq!(column_unit("period"), "");
        assert_eq!(column_unit("dlc"), "");
    }

    #[test]
    fn tables_know_their_shape() {
        let t = Table::new()
            .with("f_hz", ColumnValues::Float(vec![1.0, 2.0]))
            .with(
                "direction",
                ColumnValues::Text(vec!["up".into(), "down".into()]),
            );
        assert_eq!(t.names(), ["f_hz", "direction"]);
        assert_eq!(t.rows(), 2);
        assert!(t.is_consistent());
        assert_eq!(t.column("f_hz").map(|c| c.unit), Some("Hz"));
        let bad = t.clone().with("period", ColumnValues::Int(vec![1]));
        assert!(!bad.is_consistent());
        let twice = t.with("f_hz", ColumnValues::Float(vec![1.0, 2.0]));
        assert!(!twice.is_consistent());
    }
}
