//! Ride comfort: the ISO 2631-1 frequency weighting `Wk` (vertical, seated) and its guide
//! to the comfort of a weighted RMS acceleration.

use nalgebra::Complex;

/// Corner frequencies (Hz) and quality factors of `Wk` (ISO 2631-1, as in physics.md).
const F1: f64 = 0.4;
const F2: f64 = 100.0;
const F3: f64 = 12.5;
const F4: f64 = 12.5;
const Q4: f64 = 0.63;
const F5: f64 = 2.37;
const Q5: f64 = 0.91;
const F6: f64 = 3.35;
const Q6: f64 = 0.91;

/// `Wk(i 2 pi f)`: the product of the high-pass `Hh`, the low-pass `Hl`, the
/// acceleration-velocity transition `Ht` and the upward step `Hs`, at `f` Hz (> 0).
pub fn wk(f_hz: f64) -> Complex<f64> {
    let w = |f: f64| std::f64::consts::TAU * f;
    let s = Complex::new(0.0, w(f_hz));
    let one = Complex::new(1.0, 0.0);
    let sqrt2 = std::f64::consts::SQRT_2;
    let (w1, w2, w3, w4, w5, w6) = (w(F1), w(F2), w(F3), w(F4), w(F5), w(F6));
    let hh = one / (one + sqrt2 * w1 / s + (w1 / s) * (w1 / s));
    let hl = one / (one + sqrt2 * s / w2 + (s / w2) * (s / w2));
    let ht = (one + s / w3) / (one + s / (Q4 * w4) + (s / w4) * (s / w4));
    let hs = (s * s + s * w5 / Q5 + w5 * w5) / (s * s + s * w6 / Q6 + w6 * w6);
    hh * hl * ht * hs
}

/// ISO 2631-1's guide to the comfort of a weighted RMS acceleration `a_w` (m/s^2): the
/// lower and upper edges of each band and its words. The bands overlap, as the standard
/// prints them.
pub const COMFORT_BANDS: [(f64, f64, &str); 6] = [
    (0.0, 0.315, "not uncomfortable"),
    (0.315, 0.63, "a little uncomfortable"),
    (0.5, 1.0, "fairly uncomfortable"),
    (0.8, 1.6, "uncomfortable"),
    (1.25, 2.5, "very uncomfortable"),
    (2.0, f64::INFINITY, "extremely uncomfortable"),
];

/// The words of the bands `a_w` (m/s^2) falls in, joined by " to " where two overlap
/// (`0.9` is "fairly uncomfortable to uncomfortable").
pub fn comfort_words(a_w: f64) -> String {
    let bands: Vec<&str> = COMFORT_BANDS
        .iter()
        .filter(|(lo, hi, _)| a_w >= *lo && a_w < *hi)
        .map(|b| b.2)
        .collect();
    match bands.as_slice() {
        [] => "not a finite acceleration".to_string(),
        [one] => one.to_string(),
        [first, .., last] => format!("{first} to {last}"),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// ISO 2631-1's table of `|Wk|`, to the three digits printed (physics.md).
    #[test]
    fn wk_matches_the_standards_table() {
        for (f, table) in [
            (0.5, 0.418),
            (1.0, 0.482),
            (4.0, 0.967),
            (5.0, 1.039),
            (10.0, 0.988),
            (16.0, 0.768),
        ] {
            let got = wk(f).norm();
            assert!(
                (got - table).abs() < 1e-3,
                "|Wk({f} Hz)| = {got}, table {table}"
            );
        }
    }

    /// The filter's limits: a high-pass at 0.4 Hz (|Wk| ~ (f/0.4)^2 far below it) and a
    /// low-pass at 100 Hz; between them Ht and Hs shape it.
    #[test]
    fn wk_falls_off_outside_its_band() {
        let low = wk(0.01).norm() / wk(0.02).norm();
        assert!((low - 0.25).abs() < 0.01, "{low}");
        assert!(wk(1000.0).norm() < 1e-3);
    }

    #[test]
    fn comfort_words_follow_the_overlapping_bands() {
        assert_eq!(comfort_words(0.2), "not uncomfortable");
        assert_eq!(comfort_words(0.4), "a little uncomfortable");
        assert_eq!(comfort_words(0.9), "fairly uncomfortable to uncomfortable");
        assert_eq!(comfort_words(3.0), "extremely uncomfortable");
        assert_eq!(comfort_words(f64::NAN), "not a finite acceleration");
    }
}
