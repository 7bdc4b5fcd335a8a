//! Ride comfort: the ISO 2631-1 frequency weighting `Wk` (vertical, seated) and its guide
//! to the comfort of a weighted RMS acceleration.

use nalgebra::Complex;

/// Corner frequencies (Hz) and quality factors of `Wk` (ISO 2631-1, as in docs/model.md).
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

/// One second-order section `(b2 s^2 + b1 s + b0) / (s^2 + a1 s + a0)`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Biquad {
    /// Numerator coefficients `b2, b1, b0`.
    pub b: [f64; 3],
    /// Denominator coefficients `a1` (1/s) and `a0` (1/s^2).
    pub a: [f64; 2],
}

impl Biquad {
    /// Its transfer function at `s`.
    pub fn at(&self, s: Complex<f64>) -> Complex<f64> {
        let [b2, b1, b0] = self.b;
        let [a1, a0] = self.a;
        (s * s * b2 + s * b1 + b0) / (s * s + s * a1 + a0)
    }

    /// The state derivative `(q1', q2')` and the output of its controllable canonical
    /// form at states `q` and input `u`: `q1' = q2`, `q2' = u - a0 q1 - a1 q2`,
    /// `y = (b0 - a0 b2) q1 + (b1 - a1 b2) q2 + b2 u`.
    #[inline(always)]
    pub fn step(&self, q: [f64; 2], u: f64) -> ([f64; 2], f64) {
        let [b2, b1, b0] = self.b;
        let [a1, a0] = self.a;
        let dq = [q[1], u - a0 * q[0] - a1 * q[1]];
        let y = (b0 - a0 * b2) * q[0] + (b1 - a1 * b2) * q[1] + b2 * u;
        (dq, y)
    }
}

/// `Wk` as four second-order sections in cascade (`Hh`, `Hl`, `Ht`, `Hs`), each in
/// controllable canonical form: the eight extra states the road kernels integrate with
/// the vehicle's, through the same RK4 stages. (An exact discretisation would need the
/// input held over a step; the body acceleration changes within each RK4 step, so the
/// filter is integrated with the state instead, to the same order.) The 100 Hz low-pass
/// is its fastest pole (at 135 degrees, where RK4's stability limit is about 2.7): RK4
/// needs `h < 2.7 / (2 pi 100 Hz)` = 4.3 ms.
pub fn wk_sections() -> [Biquad; 4] {
    let w = |f: f64| std::f64::consts::TAU * f;
    let sqrt2 = std::f64::consts::SQRT_2;
    let (w1, w2, w3, w4, w5, w6) = (w(F1), w(F2), w(F3), w(F4), w(F5), w(F6));
    [
        // Hh = s^2 / (s^2 + sqrt2 w1 s + w1^2)
        Biquad {
            b: [1.0, 0.0, 0.0],
            a: [sqrt2 * w1, w1 * w1],
        },
        // Hl = w2^2 / (s^2 + sqrt2 w2 s + w2^2)
        Biquad {
            b: [0.0, 0.0, w2 * w2],
            a: [sqrt2 * w2, w2 * w2],
        },
        // Ht = (w4^2 / w3 s + w4^2) / (s^2 + w4 / Q4 s + w4^2)
        Biquad {
            b: [0.0, w4 * w4 / w3, w4 * w4],
            a: [w4 / Q4, w4 * w4],
        },
        // Hs = (s^2 + w5 / Q5 s + w5^2) / (s^2 + w6 / Q6 s + w6^2)
        Biquad {
            b: [1.0, w5 / Q5, w5 * w5],
            a: [w6 / Q6, w6 * w6],
        },
    ]
}

/// The cascade's state derivative and output: `q` the eight states (two per section, in
/// the order of [`wk_sections`]), `u` the unweighted acceleration (m/s^2); returns `q'`
/// and the weighted acceleration (m/s^2).
#[inline(always)]
pub fn wk_rate(sections: &[Biquad; 4], q: &[f64; 8], u: f64) -> ([f64; 8], f64) {
    let mut dq = [0.0; 8];
    let mut x = u;
    for (k, section) in sections.iter().enumerate() {
        let (d, y) = section.step([q[2 * k], q[2 * k + 1]], x);
        dq[2 * k] = d[0];
        dq[2 * k + 1] = d[1];
        x = y;
    }
    (dq, x)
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

    /// ISO 2631-1's table of `|Wk|`, to the three digits printed (docs/model.md).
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

    /// The sections' product is `Wk` (at 60 frequencies from 0.05 to 200 Hz, to 1e-12),
    /// and their state-space form has that transfer function: its steady response to a
    /// sinusoid, integrated by RK4 through the same stages as its input, has amplitude
    /// `|Wk|` (within 1e-4 at 1, 4, 12 and 30 Hz, 512 steps a period: the sampled peak
    /// alone may fall 2e-5 short).
    #[test]
    fn the_state_space_filter_is_wk() {
        let sections = wk_sections();
        for k in 0..60 {
            let f = 0.05 * (4000f64).powf(k as f64 / 59.0);
            let s = Complex::new(0.0, std::f64::consts::TAU * f);
            let product = sections
                .iter()
                .fold(Complex::new(1.0, 0.0), |p, b| p * b.at(s));
            assert!(
                (product - wk(f)).norm() <= 1e-12 * wk(f).norm().max(1e-6),
                "{f} Hz"
            );
        }
        for f in [1.0, 4.0, 12.0, 30.0] {
            let w = std::f64::consts::TAU * f;
            let n = 512;
            let h = 1.0 / (f * n as f64);
            let mut q = [0.0; 8];
            let mut peak = 0.0f64;
            // 0.4 Hz high-pass: some 40 s to settle.
            let periods = (60.0 * f).ceil() as usize;
            for i in 0..periods * n {
                let t = i as f64 * h;
                let rate = |q: &[f64; 8], t: f64| wk_rate(&sections, q, (w * t).sin());
                let (k1, y) = rate(&q, t);
                let add = |a: &[f64; 8], c: f64, k: &[f64; 8]| -> [f64; 8] {
                    std::array::from_fn(|j| a[j] + c * k[j])
                };
                let (k2, _) = rate(&add(&q, h / 2.0, &k1), t + h / 2.0);
                let (k3, _) = rate(&add(&q, h / 2.0, &k2), t + h / 2.0);
                let (k4, _) = rate(&add(&q, h, &k3), t + h);
                if i >= (periods - 2) * n {
                    peak = peak.max(y.abs());
                }
                q = std::array::from_fn(|j| {
                    q[j] + h / 6.0 * (k1[j] + 2.0 * k2[j] + 2.0 * k3[j] + k4[j])
                });
            }
            let want = wk(f).norm();
            assert!((peak / want - 1.0).abs() < 1e-4, "{f} Hz: {peak} vs {want}");
        }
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
