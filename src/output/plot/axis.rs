//! Axes: nice ticks (1, 2 and 5 of every decade on a log axis, minor ticks between),
//! one number format for all the ticks of an axis, and the padded range of the data.
//! Pure arithmetic, in every build; only the drawing (the `plot` feature) calls it.
#![cfg_attr(not(feature = "plot"), allow(dead_code))]

/// `n` in Unicode superscript digits (`-12` ⁻¹²).
pub(super) fn superscript(n: i32) -> String {
    const DIGITS: [char; 10] = ['⁰', '¹', '²', '³', '⁴', '⁵', '⁶', '⁷', '⁸', '⁹'];
    let mut s = String::new();
    if n < 0 {
        s.push('⁻');
    }
    for d in n.unsigned_abs().to_string().bytes() {
        s.push(DIGITS[(d - b'0') as usize]);
    }
    s
}

/// A plot axis.
#[derive(Debug, Clone, PartialEq)]
pub struct Axis {
    /// Label with unit.
    pub label: String,
    /// Logarithmic.
    pub log: bool,
}

impl Axis {
    /// A linear axis.
    pub fn linear(label: impl Into<String>) -> Self {
        Axis {
            label: label.into(),
            log: false,
        }
    }

    /// A logarithmic axis.
    pub fn log(label: impl Into<String>) -> Self {
        Axis {
            label: label.into(),
            log: true,
        }
    }

    /// The plot coordinate of a value (log10 on a log axis); `None` where it has none.
    pub(super) fn map(&self, v: f64) -> Option<f64> {
        if self.log {
            (v > 0.0 && v.is_finite()).then(|| v.log10())
        } else {
            v.is_finite().then_some(v)
        }
    }

    /// The value at a plot coordinate.
    pub(super) fn value(&self, c: f64) -> f64 {
        if self.log { 10f64.powf(c) } else { c }
    }
}

/// "Nice" ticks `k * step` within `lo..=hi`, with `step` 1, 2 or 5 times a power of ten
/// and about `target` ticks.
pub(super) fn nice_ticks(lo: f64, hi: f64, target: usize) -> Vec<f64> {
    if !(lo.is_finite() && hi.is_finite()) || hi <= lo {
        return vec![lo];
    }
    let raw = (hi - lo) / target.max(1) as f64;
    let magnitude = 10f64.powf(raw.log10().floor());
    let step = [1.0, 2.0, 5.0, 10.0]
        .iter()
        .map(|m| m * magnitude)
        .find(|s| *s >= raw)
        .unwrap_or(10.0 * magnitude);
    let first = (lo / step).ceil() as i64;
    let last = (hi / step).floor() as i64;
    (first..=last)
        .map(|k| {
            let v = k as f64 * step;
            // Round off the representation error of k * step.
            if v.abs() < 1e-12 * step { 0.0 } else { v }
        })
        .collect()
}

/// Tick positions (plot coordinates) of `axis` over `lo..hi` (plot coordinates): on a
/// log axis 1, 2 and 5 of each decade (only the powers of ten over many decades, nice
/// linear ticks within less than one), on a linear axis nice ticks.
pub(super) fn ticks(axis: &Axis, lo: f64, hi: f64) -> Vec<f64> {
    if !axis.log {
        return nice_ticks(lo, hi, 6);
    }
    let decade = |mantissas: &[f64]| -> Vec<f64> {
        let mut v = Vec::new();
        for d in (lo.floor() as i32 - 1)..=(hi.ceil() as i32) {
            for m in mantissas {
                let c = (m * 10f64.powi(d)).log10();
                if c >= lo - 1e-9 && c <= hi + 1e-9 {
                    v.push(c);
                }
            }
        }
        v
    };
    let mut t = decade(&[1.0, 2.0, 5.0]);
    let powers = decade(&[1.0]);
    // Three decades or more: the powers of ten alone, labelled 10ⁿ, the rest minor.
    if t.len() > 10 || powers.len() >= 4 {
        t = powers;
    }
    if t.len() > 10 {
        let step = t.len().div_ceil(8);
        t = t.into_iter().step_by(step).collect();
    }
    if t.len() < 4 {
        // Less than about a decade: nice ticks of the values themselves, at least four
        // where a finer step gives them.
        for target in [5, 8, 12] {
            let finer: Vec<f64> = nice_ticks(10f64.powf(lo), 10f64.powf(hi), target)
                .into_iter()
                .filter(|v| *v > 0.0)
                .map(f64::log10)
                .collect();
            if finer.len() > t.len() {
                t = finer;
            }
            if t.len() >= 4 {
                break;
            }
        }
    }
    t
}

/// Minor tick positions (plot coordinates) of a log axis over `lo..hi`: 2 to 9 times
/// each power of ten that is not a major tick; none on a linear axis.
pub(super) fn minor_ticks(axis: &Axis, lo: f64, hi: f64, major: &[f64]) -> Vec<f64> {
    if !(axis.log && lo.is_finite() && hi.is_finite()) || hi - lo > 12.0 {
        return Vec::new();
    }
    let mut v = Vec::new();
    for d in (lo.floor() as i32 - 1)..=(hi.ceil() as i32) {
        for m in 1..=9 {
            let c = (m as f64 * 10f64.powi(d)).log10();
            if c >= lo && c <= hi && major.iter().all(|t| (t - c).abs() > 1e-9) {
                v.push(c);
            }
        }
    }
    v
}

/// Decimals that write `v` to within 1e-9 of its size (at most 8).
pub(super) fn decimals_needed(v: f64) -> usize {
    (0..=8)
        .find(|&d| {
            let p = 10f64.powi(d as i32);
            ((v * p).round() / p - v).abs() <= 1e-9 * v.abs().max(1e-300)
        })
        .unwrap_or(8)
}

/// One number format for every tick of an axis.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) enum TickFormat {
    /// Fixed point with this many decimals.
    Fixed(usize),
    /// Fixed point, each tick with the decimals it needs (a log axis: 0.1, 1, 10).
    Shortest,
    /// Scientific with this many mantissa decimals, written `2.5×10⁻³` (`10⁻³` for a
    /// power of ten).
    Scientific(usize),
}

impl TickFormat {
    /// The format that writes every one of `values` exactly enough, all alike.
    pub(super) fn for_values(values: &[f64]) -> Self {
        let nonzero: Vec<f64> = values.iter().copied().filter(|v| *v != 0.0).collect();
        let (small, large) = nonzero.iter().fold((f64::INFINITY, 0.0f64), |(a, b), v| {
            (a.min(v.abs()), b.max(v.abs()))
        });
        // Fixed point unless the ticks span three decades or more (0.001 .. 10 would
        // need three decimals on every tick) or leave its comfortable range.
        let fixed = nonzero.iter().all(|v| (1e-3..1e5).contains(&v.abs()))
            && (nonzero.is_empty() || large / small < 1e3);
        if fixed {
            TickFormat::Fixed(
                nonzero
                    .iter()
                    .map(|&v| decimals_needed(v))
                    .max()
                    .unwrap_or(0),
            )
        } else {
            let mantissa = |v: f64| v / 10f64.powf(v.abs().log10().floor());
            TickFormat::Scientific(
                nonzero
                    .iter()
                    .map(|&v| decimals_needed(mantissa(v)).min(3))
                    .max()
                    .unwrap_or(0),
            )
        }
    }

    pub(super) fn write(&self, v: f64) -> String {
        match *self {
            TickFormat::Fixed(d) => format!("{:.d$}", if v == 0.0 { 0.0 } else { v }),
            TickFormat::Shortest => {
                let d = decimals_needed(v);
                format!("{v:.d$}")
            }
            TickFormat::Scientific(_) if v == 0.0 => "0".into(),
            TickFormat::Scientific(d) => {
                let exponent = v.abs().log10().floor() as i32;
                let mantissa = v / 10f64.powi(exponent);
                // Rounding the mantissa can carry it to 10.
                let (mantissa, exponent) = if format!("{:.d$}", mantissa.abs()) == "10" {
                    (mantissa / 10.0, exponent + 1)
                } else {
                    (mantissa, exponent)
                };
                // Compared as written, so 9.96e2 to no decimals is 10³, not 1×10³.
                let written: f64 = format!("{mantissa:.d$}").parse().unwrap_or(mantissa);
                if written == 1.0 {
                    format!("10{}", superscript(exponent))
                } else if written == -1.0 {
                    format!("-10{}", superscript(exponent))
                } else {
                    format!("{mantissa:.d$}×10{}", superscript(exponent))
                }
            }
        }
    }
}

/// The ticks of `axis` over `lo..hi` and their labels, one format for all (on a log
/// axis, fixed point with each tick's own decimals, or powers of ten).
pub(super) fn axis_ticks(axis: &Axis, lo: f64, hi: f64) -> (Vec<f64>, TickFormat) {
    let t = ticks(axis, lo, hi);
    let values: Vec<f64> = t.iter().map(|&c| axis.value(c)).collect();
    let format = match TickFormat::for_values(&values) {
        // A log axis over a decade or more: 0.1, 1, 10 rather than 0.1, 1.0, 10.0.
        TickFormat::Fixed(_)
            if axis.log
                && values
                    .last()
                    .zip(values.first())
                    .is_some_and(|(b, a)| b / a >= 10.0) =>
        {
            TickFormat::Shortest
        }
        f => f,
    };
    (t, format)
}

/// The range of `values` (plot coordinates; `log`: log10 of the data), padded.
pub(super) fn bounds(values: impl Iterator<Item = f64>, log: bool) -> (f64, f64) {
    let (lo, hi) = values.fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
        (a.min(v), b.max(v))
    });
    if !lo.is_finite() {
        return (0.0, 1.0);
    }
    // Data that (nearly) coincide get a box of 10 % of their size, so its ticks are
    // round numbers and not the last digits of one value.
    let size = lo.abs().max(hi.abs());
    if !log && hi - lo <= 1e-6 * size {
        let mid = 0.5 * (lo + hi);
        let pad = if size > 0.0 { 0.05 * size } else { 0.5 };
        return (mid - pad, mid + pad);
    }
    let pad = if hi > lo { 0.04 * (hi - lo) } else { 0.5 };
    (lo - pad, hi + pad)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn labels(axis: &Axis, lo: f64, hi: f64) -> Vec<String> {
        let (t, f) = axis_ticks(axis, lo, hi);
        t.iter().map(|&c| f.write(axis.value(c))).collect()
    }

    #[test]
    fn log_axes_tick_at_one_two_five() {
        let a = Axis::log("f");
        assert_eq!(
            labels(&a, 0.1f64.log10(), 30f64.log10()),
            ["0.1", "0.2", "0.5", "1", "2", "5", "10", "20"]
        );
        // Over many decades only the powers of ten, written as powers.
        assert_eq!(
            labels(&a, -7.0, 3.0),
            ["10⁻⁷", "10⁻⁵", "10⁻³", "10⁻¹", "10¹", "10³"]
        );
        // Within one decade, at least four nice values in one format.
        let narrow = labels(&a, 0.5f64.log10(), 0.7f64.log10());
        assert!(narrow.len() >= 4, "{narrow:?}");
        assert!(
            narrow.iter().all(|s| s.len() == narrow[0].len()),
            "{narrow:?}"
        );
        // Minor ticks: 2..9 of each decade that is not already a major tick.
        let major = ticks(&a, 0.0, 2.0);
        assert_eq!(major.len(), 7, "{major:?}");
        assert_eq!(minor_ticks(&a, 0.0, 2.0, &major).len(), 18 - 6);
        assert!(minor_ticks(&Axis::linear("x"), 0.0, 2.0, &major).is_empty());
    }

    #[test]
    fn scientific_ticks_are_written_as_powers() {
        let f = TickFormat::Scientific(1);
        assert_eq!(f.write(2.5e-3), "2.5×10⁻³");
        assert_eq!(f.write(-2.5e4), "-2.5×10⁴");
        assert_eq!(TickFormat::Scientific(0).write(1e-3), "10⁻³");
        assert_eq!(TickFormat::Scientific(0).write(0.0), "0");
        // A mantissa that rounds to 10 carries into the exponent.
        assert_eq!(TickFormat::Scientific(0).write(9.96e2), "10³");
        assert_eq!(TickFormat::Shortest.write(0.1), "0.1");
        assert_eq!(TickFormat::Shortest.write(10.0), "10");
    }

    #[test]
    fn linear_axes_share_one_format() {
        let a = Axis::linear("x");
        assert_eq!(
            labels(&a, -30.0, 30.0),
            ["-30", "-20", "-10", "0", "10", "20", "30"]
        );
        assert_eq!(
            labels(&a, 0.0, 1.0),
            ["0.0", "0.2", "0.4", "0.6", "0.8", "1.0"]
        );
        let tiny = labels(&a, 0.0, 3e-5);
        assert_eq!(tiny, ["0", "10⁻⁵", "2×10⁻⁵", "3×10⁻⁵"]);
    }
}
