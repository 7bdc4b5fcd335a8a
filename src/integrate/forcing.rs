//! Ground-input tables on the shared phase grid.
//!
//! With `N` RK4 steps per forcing period, the classical RK4 stages of step `n` sit at
//! phases `(n + 0)/N`, `(n + 1/2)/N` and `(n + 1)/N` of the period. In half-steps that is
//! `j = 2 (n mod N) + {0, 1, 2}` on a grid of `2N` points, the same for every member
//! with the same `N`, whatever its frequency. The tables hold `sin(pi j / N)` and
//! `cos(pi j / N)` computed once in f64 on the host, so neither backend evaluates a
//! transcendental function in the inner loop (WGSL's f32 `sin` is only good to about
//! 2^-11, and lavapipe's f64 `sin` returns NaN).

/// `sin` and `cos` of the half-step phases of one step count `N`.
#[derive(Debug, Clone, PartialEq)]
pub struct ForcingTable {
    steps_per_period: u32,
    /// `sin(pi j / N)`, `j = 0 .. 2N`.
    sin: Vec<f64>,
    /// `cos(pi j / N)`, `j = 0 .. 2N`.
    cos: Vec<f64>,
}

impl ForcingTable {
    /// Builds the table for `steps_per_period` (`N >= 1`) steps per forcing period.
    pub fn new(steps_per_period: u32) -> Self {
        let n = steps_per_period.max(1);
        let half_steps = 2 * n as usize;
        let angle = |j: usize| std::f64::consts::PI * j as f64 / n as f64;
        ForcingTable {
            steps_per_period: n,
            sin: (0..half_steps).map(|j| angle(j).sin()).collect(),
            cos: (0..half_steps).map(|j| angle(j).cos()).collect(),
        }
    }

    /// `N`, steps per forcing period.
    pub fn steps_per_period(&self) -> u32 {
        self.steps_per_period
    }

    /// Number of half-step entries, `2N`.
    pub fn len(&self) -> usize {
        self.sin.len()
    }

    /// Always false: a table has at least two entries.
    pub fn is_empty(&self) -> bool {
        self.sin.is_empty()
    }

    /// `(sin, cos)` at half-step `j` (taken modulo `2N`, so the end of a period is its start).
    #[inline(always)]
    pub fn at(&self, j: usize) -> (f64, f64) {
        let j = if j >= self.sin.len() {
            j % self.sin.len()
        } else {
            j
        };
        (self.sin[j], self.cos[j])
    }

    /// The `sin` column, `j = 0 .. 2N`.
    pub fn sin_values(&self) -> &[f64] {
        &self.sin
    }

    /// The `cos` column, `j = 0 .. 2N`.
    pub fn cos_values(&self) -> &[f64] {
        &self.cos
    }
}

/// A forcing parameter the stroboscopic map is differentiated by, in logarithm (so that
/// the derivative is relative): `ln f` at fixed `phi0`, or `ln phi0` at fixed `f`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ForcingParameter {
    /// `ln f`: the step `h = 1/(f N)` and the ground velocity's amplitude `phi0 w` change.
    Frequency,
    /// `ln phi0`: the ground displacement and velocity scale with it.
    Amplitude,
}

impl ForcingParameter {
    /// `(d ln h, d ln phi0, d ln(phi0 w))` per unit of the parameter.
    #[inline(always)]
    pub fn log_rates(self) -> (f64, f64, f64) {
        match self {
            ForcingParameter::Frequency => (-1.0, 0.0, 1.0),
            ForcingParameter::Amplitude => (0.0, 1.0, 1.0),
        }
    }
}
