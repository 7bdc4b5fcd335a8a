//! Values with units on the command line: `--f 12Hz`, `--phi0 5cm`, `--speed 80km/h`.
//! A plain number keeps its SI meaning (Hz, m, m/s, s); a unit, where one is given,
//! converts it. Each flag's parser is one of the functions here.

/// One accepted unit: its spellings (compared without case), how it is written in
/// messages, and its size in SI units.
struct Unit {
    names: &'static [&'static str],
    shown: &'static str,
    si: f64,
}

const FREQUENCY: &[Unit] = &[
    Unit {
        names: &["hz"],
        shown: "Hz",
        si: 1.0,
    },
    Unit {
        names: &["khz"],
        shown: "kHz",
        si: 1e3,
    },
    Unit {
        names: &["rad/s"],
        shown: "rad/s",
        si: 1.0 / std::f64::consts::TAU,
    },
];

const LENGTH: &[Unit] = &[
    Unit {
        names: &["m"],
        shown: "m",
        si: 1.0,
    },
    Unit {
        names: &["cm"],
        shown: "cm",
        si: 1e-2,
    },
    Unit {
        names: &["mm"],
        shown: "mm",
        si: 1e-3,
    },
    Unit {
        names: &["km"],
        shown: "km",
        si: 1e3,
    },
];

const SPEED: &[Unit] = &[
    Unit {
        names: &["m/s"],
        shown: "m/s",
        si: 1.0,
    },
    Unit {
        names: &["km/h", "kmh", "kph"],
        shown: "km/h",
        si: 1.0 / 3.6,
    },
    Unit {
        names: &["mph"],
        shown: "mph",
        si: 0.44704,
    },
];

const TIME: &[Unit] = &[
    Unit {
        names: &["s"],
        shown: "s",
        si: 1.0,
    },
    Unit {
        names: &["ms"],
        shown: "ms",
        si: 1e-3,
    },
    Unit {
        names: &["min"],
        shown: "min",
        si: 60.0,
    },
];

/// A value of `text`, a number alone (in `si_name`) or followed by one of `units`.
/// Returns the value in SI units and the unit written, if any.
fn parse(
    text: &str,
    units: &'static [Unit],
    si_name: &str,
) -> Result<(f64, Option<&'static Unit>), String> {
    let t = text.trim();
    let lower = t.to_ascii_lowercase();
    // The longest spelling that ends the text: "mm" before "m", "km/h" before "m/s".
    let mut best: Option<(&str, &'static Unit)> = None;
    for u in units {
        for &name in u.names {
            if lower.ends_with(name) && best.is_none_or(|(b, _)| name.len() > b.len()) {
                best = Some((name, u));
            }
        }
    }
    let bad = || {
        format!(
            "a number in {si_name}, or one with a unit ({}; e.g. 12{})",
            spellings(units),
            units[0].shown
        )
    };
    if let Ok(v) = t.parse::<f64>() {
        return Ok((v, None));
    }
    let (name, unit) = best.ok_or_else(bad)?;
    let number = t[..t.len() - name.len()].trim_end();
    let v: f64 = number.parse().map_err(|_| bad())?;
    Ok((v * unit.si, Some(unit)))
}

/// How the units are written in messages: `Hz, kHz, rad/s`.
fn spellings(units: &[Unit]) -> String {
    units.iter().map(|u| u.shown).collect::<Vec<_>>().join(", ")
}

/// A frequency, Hz: `12`, `12Hz`, `0.5kHz`, `75rad/s`.
pub fn frequency(text: &str) -> Result<f64, String> {
    parse(text, FREQUENCY, "Hz").map(|(v, _)| v)
}

/// A length, m: `0.05`, `5cm`, `50mm`.
pub fn length(text: &str) -> Result<f64, String> {
    parse(text, LENGTH, "m").map(|(v, _)| v)
}

/// A duration, s: `60`, `60s`, `1min`.
pub fn duration(text: &str) -> Result<f64, String> {
    parse(text, TIME, "s").map(|(v, _)| v)
}

/// A unit as written: its name and its size in SI units (`km/h`, 1/3.6 m/s).
pub type WrittenUnit = (&'static str, f64);

/// A speed, m/s, and the unit written, if any: `22.2`, `22.2m/s`, `80km/h`, `50mph`.
pub fn speed(text: &str) -> Result<(f64, Option<WrittenUnit>), String> {
    parse(text, SPEED, "m/s").map(|(v, unit)| (v, unit.map(|u| (u.shown, u.si))))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn plain_numbers_keep_their_si_meaning_and_units_convert() {
        assert_eq!(frequency("12").unwrap(), 12.0);
        assert_eq!(frequency("12Hz").unwrap(), 12.0);
        assert_eq!(frequency(" 12 hz ").unwrap(), 12.0);
        assert_eq!(frequency("0.5kHz").unwrap(), 500.0);
        assert!((frequency("6.283185307179586rad/s").unwrap() - 1.0).abs() < 1e-15);
        assert_eq!(length("5cm").unwrap(), 0.05);
        assert_eq!(length("50mm").unwrap(), 0.05);
        assert_eq!(length("0.05m").unwrap(), 0.05);
        assert_eq!(length("1e-3m").unwrap(), 1e-3);
        assert_eq!(length("-2cm").unwrap(), -0.02);
        assert_eq!(duration("1min").unwrap(), 60.0);
        assert_eq!(speed("80").unwrap(), (80.0, None));
        assert_eq!(speed("22.2m/s").unwrap(), (22.2, Some(("m/s", 1.0))));
        assert_eq!(speed("80 KPH").unwrap().1, Some(("km/h", 1.0 / 3.6)));
        assert!((speed("80km/h").unwrap().0 - 22.222_222_222_222_2).abs() < 1e-12);
        assert!((speed("80 KPH").unwrap().0 - 80.0 / 3.6).abs() < 1e-12);
        assert!((speed("50mph").unwrap().0 - 22.352).abs() < 1e-12);
    }

    #[test]
    fn a_wrong_unit_or_number_is_refused_with_the_accepted_units() {
        let e = frequency("12m").unwrap_err();
        assert!(
            e.contains("a number in Hz") && e.contains("Hz, kHz, rad/s"),
            "{e}"
        );
        let e = length("5 inches").unwrap_err();
        assert!(e.contains("m, cm, mm, km"), "{e}");
        assert!(speed("km/h").is_err());
        assert!(length("cm").is_err());
    }
}
