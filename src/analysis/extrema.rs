//! Running minima and maxima of the observables, refined between samples.
//!
//! A sampled maximum underestimates the true one by about `(pi/N)^2 / 2` relative
//! (3e-5 at `N = 400`). When the middle of the last three samples is a local extremum,
//! the vertex of the parabola through them is used instead, which is accurate to
//! `O(h^4)` for smooth signals. The ensemble kernels (CPU and GPU) apply the same rule.

use crate::model::N_OBSERVABLES;

/// Minima and maxima of the tracked observables over a window of samples.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Extrema {
    /// Minimum of each observable.
    pub min: [f64; N_OBSERVABLES],
    /// Maximum of each observable.
    pub max: [f64; N_OBSERVABLES],
    prev: [f64; N_OBSERVABLES],
    prev2: [f64; N_OBSERVABLES],
    samples: u64,
}

impl Default for Extrema {
    fn default() -> Self {
        Self::new()
    }
}

impl Extrema {
    /// An empty window (min = +inf, max = -inf).
    pub fn new() -> Self {
        Extrema {
            min: [f64::INFINITY; N_OBSERVABLES],
            max: [f64::NEG_INFINITY; N_OBSERVABLES],
            prev: [0.0; N_OBSERVABLES],
            prev2: [0.0; N_OBSERVABLES],
            samples: 0,
        }
    }

    /// Adds one sample of every observable. (`#[inline]`, so that it may inline into the
    /// scalar integrators' AVX2 copies, see `integrate::with_avx2`.)
    #[inline]
    pub fn push(&mut self, value: &[f64; N_OBSERVABLES]) {
        for (c, &v) in value.iter().enumerate() {
            let (a, b) = (self.prev2[c], self.prev[c]);
            let mut lo = v;
            let mut hi = v;
            if self.samples >= 2 {
                let (peak, trough) = parabola_extremum(a, b, v);
                hi = hi.max(peak);
                lo = lo.min(trough);
            }
            self.max[c] = self.max[c].max(hi);
            self.min[c] = self.min[c].min(lo);
            self.prev2[c] = b;
            self.prev[c] = v;
        }
        self.samples += 1;
    }

    /// Half the peak-to-peak range, `(max - min)/2`, of each observable.
    pub fn amplitudes(&self) -> [f64; N_OBSERVABLES] {
        std::array::from_fn(|c| 0.5 * (self.max[c] - self.min[c]))
    }
}

/// The refined (maximum, minimum) candidates from three equally spaced samples `a, b, c`:
/// the parabola's vertex when `b` is a local maximum (or minimum), else `b` itself.
#[inline(always)]
pub fn parabola_extremum(a: f64, b: f64, c: f64) -> (f64, f64) {
    let curvature = 2.0 * b - a - c; // > 0 at a maximum, < 0 at a minimum
    let slope = c - a;
    let vertex_shift = slope * slope / (8.0 * curvature);
    let peak = if b >= a && b >= c && curvature > 0.0 {
        b + vertex_shift
    } else {
        b
    };
    let trough = if b <= a && b <= c && curvature < 0.0 {
        b + vertex_shift
    } else {
        b
    };
    (peak, trough)
}
