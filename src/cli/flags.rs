//! The library names the fields of its specifications in errors (`f_min`,
//! `record_periods`); the user typed flags (`--f-min`, `--record`). Each command renames
//! the fields it knows into its own flags before the error is printed.

use crate::error::QcarError;

/// Names every command shares: the engine, the steady-state search, initial conditions.
const COMMON: [(&str, &str); 13] = [
    ("steps_per_period", "--steps-per-period"),
    ("record_periods", "--record"),
    ("chunk_periods", "--chunk"),
    ("transient_periods", "--transient"),
    ("max_periods", "--max-periods"),
    ("amplitude_tol", "--tol"),
    ("p_max", "--p-max"),
    ("period_tol", "--period-tol"),
    ("ic_gain", "--ic-gain"),
    ("threads", "--threads"),
    ("workgroup_size", "--workgroup-size"),
    ("adapter", "--adapter"),
    ("plot", "--plot"),
];

/// `field` without an index of the list it belongs to: `member[3].f` -> `member.f`.
fn normalise(field: &str) -> String {
    let mut out = String::with_capacity(field.len());
    let mut in_index = false;
    for c in field.chars() {
        match c {
            '[' => in_index = true,
            ']' => in_index = false,
            _ if in_index => {}
            _ => out.push(c),
        }
    }
    out
}

/// Replaces `name = ` by `flag = ` wherever `name` stands as a whole word; a name with
/// an underscore (`transient_periods`, no English word) is replaced wherever it stands.
fn replace_word(text: &str, name: &str, flag: &str) -> String {
    let (pattern, tail) = if name.contains('_') {
        (name.to_string(), "")
    } else {
        (format!("{name} = "), " = ")
    };
    let mut out = String::with_capacity(text.len());
    let mut rest = text;
    while let Some(at) = rest.find(&pattern) {
        let is_word = |c: char| c.is_alphanumeric() || c == '_' || c == '-';
        let word_start = rest[..at].chars().last().is_none_or(|c| !is_word(c));
        // `name = ` ends the word itself; a bare name must not run on (`p_max_x`).
        let word_end = !tail.is_empty()
            || rest[at + pattern.len()..]
                .chars()
                .next()
                .is_none_or(|c| !is_word(c));
        out.push_str(&rest[..at]);
        if word_start && word_end {
            out.push_str(flag);
            out.push_str(tail);
        } else {
            out.push_str(&pattern);
        }
        rest = &rest[at + pattern.len()..];
    }
    out.push_str(rest);
    out
}

/// `e` with the fields of this command's `table` (and the [`COMMON`] ones) named by
/// their flags; anything else passes unchanged.
pub(crate) fn flagged(e: QcarError, table: &[(&str, &str)]) -> QcarError {
    let all = || table.iter().chain(COMMON.iter());
    // A run-time failure that names a setting names it by its flag too (not `f = ` or
    // `phi0 = `, which there say where it failed, whichever flag set them).
    if let QcarError::Integration(mut what) = e {
        for (name, flag) in all().filter(|(name, _)| name.contains('_') || *name == "y0") {
            what = replace_word(&what, name, flag);
        }
        return QcarError::Integration(what);
    }
    let QcarError::InvalidParameter {
        field,
        value,
        mut allowed,
    } = e
    else {
        return e;
    };
    let key = normalise(&field);
    for (name, flag) in all() {
        allowed = replace_word(&allowed, name, flag);
    }
    let field = all()
        .find(|(name, _)| *name == key)
        .map_or(field, |(_, flag)| flag.to_string());
    QcarError::InvalidParameter {
        field,
        value,
        allowed,
    }
}

/// Runs `f` and names the fields of its error by this command's flags.
pub(crate) fn with_flags<T>(
    table: &[(&str, &str)],
    f: impl FnOnce() -> crate::error::Result<T>,
) -> crate::error::Result<T> {
    f().map_err(|e| flagged(e, table))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fields_become_flags_in_the_name_and_the_text() {
        let e = QcarError::invalid("y_max", 1, "> y_min = 2 (an empty range)");
        let e = flagged(e, &[("y_min", "--y-min"), ("y_max", "--y-max")]);
        assert_eq!(
            e.to_string(),
            "invalid --y-max = 1: must be > --y-min = 2 (an empty range)"
        );
        let e = flagged(
            QcarError::invalid("member[7].steps_per_period", 5, "<= 4"),
            &[("member.steps_per_period", "--f-min")],
        );
        assert!(e.to_string().starts_with("invalid --f-min = 5"), "{e}");
        // Unknown fields and words that merely contain a name stay.
        let e = flagged(
            QcarError::invalid("k_s", -5, "finite and > 0 (N/m); not_p_max = 3"),
            &[],
        );
        assert_eq!(
            e.to_string(),
            "invalid k_s = -5: must be finite and > 0 (N/m); not_p_max = 3"
        );
        let e = flagged(
            QcarError::invalid("record_periods", 8, ">= p_max = 16"),
            &[],
        );
        assert_eq!(
            e.to_string(),
            "invalid --record = 8: must be >= --p-max = 16"
        );
        // A name with an underscore is a field wherever it stands, a word is not.
        let e = flagged(
            QcarError::invalid(
                "max_periods",
                10,
                ">= transient_periods + chunk_periods = 128 (threads and plot stay)",
            ),
            &[],
        );
        assert_eq!(
            e.to_string(),
            "invalid --max-periods = 10: must be >= --transient + --chunk = 128 (threads and plot stay)"
        );
    }
}
