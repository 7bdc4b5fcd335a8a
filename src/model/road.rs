//! Road input: ISO 8608 random road profiles as seeded sums of harmonics.
//!
//! The displacement PSD is `Gd(n) = Gd(n0) (n / n0)^-2` over `0.011 <= n <= 2.83`
//! cycles/m, `n0 = 0.1`; a realisation is `z(x) = sum_i A_i cos(2 pi n_i x + theta_i)`
//! with `A_i = sqrt(2 Gd(n_i) dn)` and phases from a counter-based generator keyed on
//! (seed, realisation, harmonic), so that every engine and every shard draws the same road.

use super::comfort::wk;
use super::linear::frequency_response;
use super::params::VehicleParams;
use super::seeded::{splitmix64, unit};
use crate::error::{QcarError, Result, number};

/// Reference spatial frequency of ISO 8608, cycles/m.
pub const N0: f64 = 0.1;
/// The band of ISO 8608's PSD, cycles/m.
pub const N_MIN: f64 = 0.011;
/// Upper edge of the band, cycles/m.
pub const N_MAX: f64 = 2.83;

/// ISO 8608's road classes and their geometric-mean `Gd(n0)`, m^3.
pub const CLASSES: [(char, f64); 8] = [
    ('A', 16e-6),
    ('B', 64e-6),
    ('C', 256e-6),
    ('D', 1024e-6),
    ('E', 4096e-6),
    ('F', 16384e-6),
    ('G', 65536e-6),
    ('H', 262144e-6),
];

/// `Gd(n0)` of class `class` (A-H, either case), m^3.
pub fn class_gd0(class: &str) -> Result<f64> {
    let mut chars = class.trim().chars();
    let (Some(c), None) = (chars.next(), chars.next()) else {
        return Err(QcarError::invalid("class", class, "one of A-H (ISO 8608)"));
    };
    CLASSES
        .iter()
        .find(|(k, _)| k.eq_ignore_ascii_case(&c))
        .map(|(_, gd0)| *gd0)
        .ok_or_else(|| QcarError::invalid("class", class, "one of A-H (ISO 8608)"))
}

/// ISO 8608's displacement PSD at `n` cycles/m for the level `gd0` = `Gd(n0)`, m^3.
pub fn gd(gd0: f64, n: f64) -> f64 {
    gd0 * (N0 / n) * (N0 / n)
}

/// The road's mean square over `n_lo..n_hi` from the continuous PSD: the integral of
/// `Gd`, m^2.
pub fn mean_square(gd0: f64, n_lo: f64, n_hi: f64) -> f64 {
    gd0 * N0 * N0 * (1.0 / n_lo - 1.0 / n_hi)
}

/// One harmonic of a road realisation.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Harmonic {
    /// Spatial frequency, cycles/m.
    pub n: f64,
    /// Amplitude `sqrt(2 Gd(n) dn)`, m.
    pub amplitude: f64,
    /// Phase, rad.
    pub phase: f64,
}

/// A seeded realisation of an ISO 8608 road.
#[derive(Debug, Clone, PartialEq)]
pub struct Realisation {
    /// Its harmonics, by rising `n`.
    pub harmonics: Vec<Harmonic>,
}

/// The phase of harmonic `i` of realisation `r` of seed `seed`, uniform in `[0, 2 pi)`:
/// a pure function of the three, so it is the same wherever it is drawn.
pub fn phase(seed: u64, r: u64, i: u64) -> f64 {
    let key = splitmix64(splitmix64(splitmix64(seed) ^ r) ^ i);
    unit(key) * std::f64::consts::TAU
}

impl Realisation {
    /// Realisation `r` of seed `seed` at level `gd0` (m^3) with `count` harmonics over
    /// `n_lo..n_hi` (cycles/m), one at the geometric centre of each of `count` bins of
    /// equal width in `ln n`. Equal relative widths resolve a resonance of damping ratio
    /// `zeta` (relative half-power width `2 zeta`) equally well at every speed: a vehicle
    /// at `v` m/s meets its mode at `f` Hz at `n = f / v`.
    pub fn new(gd0: f64, n_lo: f64, n_hi: f64, count: usize, seed: u64, r: u64) -> Result<Self> {
        if !(gd0.is_finite() && gd0 > 0.0) {
            return Err(QcarError::invalid("gd0", gd0, "finite and > 0 (m^3)"));
        }
        if !(n_lo.is_finite() && n_lo > 0.0 && n_hi.is_finite() && n_hi > n_lo) {
            return Err(QcarError::invalid(
                "n_max",
                n_hi,
                format!("finite and > n_min = {n_lo} > 0 (cycles/m)"),
            ));
        }
        if !(1..=1 << 20).contains(&count) {
            return Err(QcarError::invalid(
                "harmonics",
                count,
                ">= 1 and <= 1048576",
            ));
        }
        let log_width = (n_hi / n_lo).ln() / count as f64;
        let edge = |k: usize| n_lo * (log_width * k as f64).exp();
        let harmonics = (0..count)
            .map(|i| {
                let (a, b) = (edge(i), if i + 1 == count { n_hi } else { edge(i + 1) });
                // The geometric centre: there `Gd(n) (b - a)` is the bin's exact share of
                // the PSD's integral (for `n^-2`, `1/a - 1/b = (b - a) / (a b)`).
                let n = (a * b).sqrt();
                Harmonic {
                    n,
                    amplitude: (2.0 * gd(gd0, n) * (b - a)).sqrt(),
                    phase: phase(seed, r, i as u64),
                }
            })
            .collect();
        Ok(Realisation { harmonics })
    }

    /// The profile's height at `x` m, m.
    pub fn height(&self, x: f64) -> f64 {
        self.harmonics
            .iter()
            .map(|h| h.amplitude * (std::f64::consts::TAU * h.n * x + h.phase).cos())
            .sum()
    }

    /// The profile's slope `dz/dx` at `x` m.
    pub fn slope(&self, x: f64) -> f64 {
        self.harmonics
            .iter()
            .map(|h| {
                let k = std::f64::consts::TAU * h.n;
                -h.amplitude * k * (k * x + h.phase).sin()
            })
            .sum()
    }

    /// Its mean square over an infinite distance: `sum A_i^2 / 2`, m^2.
    pub fn mean_square(&self) -> f64 {
        self.harmonics
            .iter()
            .map(|h| 0.5 * h.amplitude * h.amplitude)
            .sum()
    }
}

/// Default spacing of a road table, m: seven samples on the shortest ISO 8608 wavelength
/// (`1 / N_MAX` = 0.35 m), where cubic Hermite interpolation errs by `(k dx)^4 / 384` =
/// 1.6e-3 of that harmonic's (small) amplitude.
pub const DEFAULT_SPACING: f64 = 0.05;

/// The most samples one road table holds (16 Mi: 256 MiB of f64 heights and slopes).
pub const MAX_TABLE_SAMPLES: usize = 1 << 24;

/// A road as the ensemble kernels read it: heights `z_j` and slopes `z'_j` at
/// `x_j = j dx`, `j = 0..=M`, shared by every member on that road; between samples the
/// profile is the cubic Hermite interpolant of both, so height and slope are continuous
/// and a member at speed `v` sees `phi = z(x0 + v t)` and `phid = v z'(x0 + v t)`.
/// Memory: `16 (M + 1)` bytes per road in f64 (half in f32), 320 kB per km at the default
/// spacing; nothing per member but its road, speed and start.
#[derive(Debug, Clone, PartialEq)]
pub struct RoadTable {
    /// Sample spacing `dx`, m.
    pub spacing: f64,
    /// Heights `z_j`, m.
    pub heights: Vec<f64>,
    /// Slopes `dz/dx` at the samples.
    pub slopes: Vec<f64>,
}

/// Checks a measured profile (`xs`, `zs` m): at least two points, finite, `xs` strictly
/// increasing, at most `max_gap` m apart; an error names the first row at fault (rows
/// counted from 1).
pub fn check_profile(xs: &[f64], zs: &[f64], max_gap: f64) -> Result<()> {
    if xs.len() != zs.len() || xs.len() < 2 {
        return Err(QcarError::invalid(
            "profile",
            format!("{} points", xs.len().min(zs.len())),
            "at least 2 rows x_m,z_m",
        ));
    }
    for (i, (&x, &z)) in xs.iter().zip(zs).enumerate() {
        if !x.is_finite() || !z.is_finite() {
            return Err(QcarError::invalid(
                "profile",
                format!("row {} (x = {}, z = {})", i + 1, number(x), number(z)),
                "finite x_m and z_m",
            ));
        }
        if i > 0 {
            let gap = x - xs[i - 1];
            if gap <= 0.0 {
                return Err(QcarError::invalid(
                    "profile",
                    format!(
                        "row {} (x = {} after {})",
                        i + 1,
                        number(x),
                        number(xs[i - 1])
                    ),
                    "x_m strictly increasing",
                ));
            }
            if gap > max_gap {
                return Err(QcarError::invalid(
                    "profile",
                    format!(
                        "row {} (x = {}, {} m after the row before)",
                        i + 1,
                        number(x),
                        number(gap)
                    ),
                    format!("points at most {max_gap} m apart"),
                ));
            }
        }
    }
    Ok(())
}

impl RoadTable {
    /// Checks a table's length and spacing before it is built: `length` m at `spacing` m.
    fn samples_for(length: f64, spacing: f64) -> Result<usize> {
        if !(spacing.is_finite() && spacing > 0.0) {
            return Err(QcarError::invalid("spacing", spacing, "finite and > 0 (m)"));
        }
        if !(length.is_finite() && length > 0.0) {
            return Err(QcarError::invalid("distance", length, "finite and > 0 (m)"));
        }
        let samples = (length / spacing).ceil() + 1.0;
        if samples > MAX_TABLE_SAMPLES as f64 {
            return Err(QcarError::invalid(
                "distance",
                length,
                format!(
                    "at most {} m at a spacing of {spacing} m ({MAX_TABLE_SAMPLES} samples)",
                    (MAX_TABLE_SAMPLES - 1) as f64 * spacing
                ),
            ));
        }
        Ok(samples as usize)
    }

    /// The realisation `road` over `0..=length` m, sampled every `spacing` m. Each
    /// harmonic's phasor is rotated from sample to sample (two multiply-adds instead of a
    /// cosine and a sine) and set exactly at the start of every block of 256 samples, so
    /// the rounding never accumulates over more than 256 rotations (1e-14 relative).
    pub fn from_realisation(road: &Realisation, length: f64, spacing: f64) -> Result<Self> {
        const BLOCK: usize = 256;
        const LANES: usize = 8;
        let m = Self::samples_for(length, spacing)?;
        let mut heights = vec![0.0; m];
        let mut slopes = vec![0.0; m];
        for (b, (hs, ss)) in heights
            .chunks_mut(BLOCK)
            .zip(slopes.chunks_mut(BLOCK))
            .enumerate()
        {
            let x0 = (b * BLOCK) as f64 * spacing;
            // Eight harmonics at a time: eight independent rotations per sample keep the
            // multipliers busy where one would wait on its own latency (2x faster here).
            for group in road.harmonics.chunks(LANES) {
                let mut cos = [0.0; LANES];
                let mut sin = [0.0; LANES];
                let mut dc = [1.0; LANES];
                let mut ds = [0.0; LANES];
                let mut a = [0.0; LANES];
                let mut ak = [0.0; LANES];
                for (l, h) in group.iter().enumerate() {
                    let k = std::f64::consts::TAU * h.n;
                    (sin[l], cos[l]) = (k * x0 + h.phase).sin_cos();
                    (ds[l], dc[l]) = (k * spacing).sin_cos();
                    (a[l], ak[l]) = (h.amplitude, h.amplitude * k);
                }
                for (z, slope) in hs.iter_mut().zip(ss.iter_mut()) {
                    let (mut dz, mut dslope) = (0.0, 0.0);
                    for l in 0..LANES {
                        dz += a[l] * cos[l];
                        dslope += ak[l] * sin[l];
                        (cos[l], sin[l]) = (
                            cos[l] * dc[l] - sin[l] * ds[l],
                            sin[l] * dc[l] + cos[l] * ds[l],
                        );
                    }
                    *z += dz;
                    *slope -= dslope;
                }
            }
        }
        Ok(RoadTable {
            spacing,
            heights,
            slopes,
        })
    }

    /// A half-sine obstacle `z = height sin(pi (x - start) / length)` on
    /// `start..start + length` (a bump for `height > 0`, a pothole for `height < 0`), flat
    /// elsewhere, over `0..=total` m. The slope jumps at the edges; the table holds the
    /// jump over one cell, where the interpolant departs from the corner by about
    /// `(4/27) height (pi / length) spacing`.
    pub fn bump(height: f64, length: f64, start: f64, total: f64, spacing: f64) -> Result<Self> {
        if !height.is_finite() {
            return Err(QcarError::invalid("bump height", height, "finite (m)"));
        }
        if !(length.is_finite() && length >= 2.0 * spacing) {
            return Err(QcarError::invalid(
                "bump length",
                length,
                format!(
                    "finite and >= 2 samples of the road table ({} m)",
                    2.0 * spacing
                ),
            ));
        }
        let m = Self::samples_for(total, spacing)?;
        let k = std::f64::consts::PI / length;
        let on = |x: f64| x >= start && x <= start + length;
        let x = |j: usize| j as f64 * spacing;
        Ok(RoadTable {
            spacing,
            heights: (0..m)
                .map(|j| {
                    if on(x(j)) {
                        height * (k * (x(j) - start)).sin()
                    } else {
                        0.0
                    }
                })
                .collect(),
            slopes: (0..m)
                .map(|j| {
                    if on(x(j)) {
                        height * k * (k * (x(j) - start)).cos()
                    } else {
                        0.0
                    }
                })
                .collect(),
        })
    }

    /// A measured profile (`xs` m, strictly increasing, `zs` m, finite) resampled every
    /// `spacing` m from its first point (which becomes the table's `x = 0`) by linear
    /// interpolation, slopes by central
    /// differences of the resampled heights (one-sided at the ends). Its points must be
    /// at most `max_gap` m apart: a longer gap would be bridged by a straight line the
    /// kernels then read as road.
    pub fn from_profile(xs: &[f64], zs: &[f64], spacing: f64, max_gap: f64) -> Result<Self> {
        check_profile(xs, zs, max_gap)?;
        let (x0, length) = (xs[0], xs[xs.len() - 1] - xs[0]);
        let m = Self::samples_for(length, spacing)?;
        let mut heights = Vec::with_capacity(m);
        let mut k = 0;
        for j in 0..m {
            let x = (x0 + j as f64 * spacing).min(xs[xs.len() - 1]);
            while k + 2 < xs.len() && xs[k + 1] < x {
                k += 1;
            }
            let t = ((x - xs[k]) / (xs[k + 1] - xs[k])).clamp(0.0, 1.0);
            heights.push(zs[k] + t * (zs[k + 1] - zs[k]));
        }
        let slopes = (0..m)
            .map(|j| match (j.checked_sub(1), (j + 1 < m).then_some(j + 1)) {
                (Some(a), Some(b)) => (heights[b] - heights[a]) / (2.0 * spacing),
                (None, Some(b)) => (heights[b] - heights[j]) / spacing,
                (Some(a), None) => (heights[j] - heights[a]) / spacing,
                (None, None) => 0.0,
            })
            .collect();
        Ok(RoadTable {
            spacing,
            heights,
            slopes,
        })
    }

    /// The table's length, m.
    pub fn length(&self) -> f64 {
        (self.heights.len().saturating_sub(1)) as f64 * self.spacing
    }

    /// Bytes of the table in f64.
    pub fn bytes(&self) -> u64 {
        16 * self.heights.len() as u64
    }

    /// Height (m) and slope at `x` m by cubic Hermite interpolation of the samples; before
    /// the table's start and beyond its end the road is flat at the end's height (slope
    /// 0). The same arithmetic the kernels use.
    pub fn at(&self, x: f64) -> (f64, f64) {
        let last = self.heights.len() - 1;
        if x.is_nan() || x < 0.0 {
            return (self.heights[0], 0.0);
        }
        if x > self.length() {
            return (self.heights[last], 0.0);
        }
        let u = (x / self.spacing).clamp(0.0, last as f64);
        let j = (u.floor() as usize).min(last.saturating_sub(1));
        if last == 0 {
            return (self.heights[0], self.slopes[0]);
        }
        let t = u - j as f64;
        let (z0, z1) = (self.heights[j], self.heights[j + 1]);
        let (m0, m1) = (
            self.slopes[j] * self.spacing,
            self.slopes[j + 1] * self.spacing,
        );
        let (wz, wd) = hermite_basis(t);
        let z = wz[0] * z0 + wz[1] * m0 + wz[2] * z1 + wz[3] * m1;
        let dz = wd[0] * z0 + wd[1] * m0 + wd[2] * z1 + wd[3] * m1;
        (z, dz / self.spacing)
    }
}

/// The cubic Hermite basis on `[0, 1]` at `t`: the weights of `(z0, dx z0', z1, dx z1')`
/// in the height, and in its derivative with respect to `t`.
pub fn hermite_basis(t: f64) -> ([f64; 4], [f64; 4]) {
    let (t2, t3) = (t * t, t * t * t);
    (
        [
            2.0 * t3 - 3.0 * t2 + 1.0,
            t3 - 2.0 * t2 + t,
            -2.0 * t3 + 3.0 * t2,
            t3 - t2,
        ],
        [
            6.0 * t2 - 6.0 * t,
            3.0 * t2 - 4.0 * t + 1.0,
            -6.0 * t2 + 6.0 * t,
            3.0 * t2 - 2.0 * t,
        ],
    )
}

/// Road tables side by side as every engine reads them: sample-major (`heights[j *
/// columns + r]` is road `r`'s height at `x_j`), so that lanes or invocations on
/// consecutive roads at one position read consecutive memory. Each road is extended
/// beyond its end to `samples` samples at its last height with slope 0 (flat from the
/// sample after its last on; the validated runs never reach its end), and the roads to
/// `columns` (a multiple of the widest vector) with flat zero roads, which only the
/// discarded padding lanes of a vector read. Memory: `16 samples columns` bytes in f64.
#[derive(Debug, Clone, PartialEq)]
pub struct RoadColumns {
    /// Sample spacing, m.
    pub spacing: f64,
    /// Samples per road.
    pub samples: usize,
    /// Roads side by side (padding included).
    pub columns: usize,
    /// Real roads.
    pub roads: usize,
    /// Heights, m, sample-major.
    pub heights: Vec<f64>,
    /// Slopes `dz/dx` times the spacing (m per sample), sample-major: the Hermite
    /// basis's own unit, so the kernels need no multiply.
    pub scaled_slopes: Vec<f64>,
}

impl RoadColumns {
    /// The `tables` (one spacing) side by side, `samples` long, in a multiple of
    /// `column_multiple` columns.
    pub fn new(tables: &[RoadTable], samples: usize, column_multiple: usize) -> Result<Self> {
        let Some(first) = tables.first() else {
            return Err(QcarError::Internal("no road table to lay out".into()));
        };
        let spacing = first.spacing;
        if tables
            .iter()
            .any(|t| t.spacing != spacing || t.heights.is_empty())
        {
            return Err(QcarError::Internal(
                "road tables of different spacings (or empty) laid out together".into(),
            ));
        }
        let roads = tables.len();
        let columns = roads.div_ceil(column_multiple.max(1)) * column_multiple.max(1);
        let mut heights = vec![0.0; samples * columns];
        let mut scaled_slopes = vec![0.0; samples * columns];
        for (r, t) in tables.iter().enumerate() {
            let last = t.heights.len() - 1;
            for j in 0..samples {
                let (z, s) = if j <= last {
                    (t.heights[j], t.slopes[j] * spacing)
                } else {
                    (t.heights[last], 0.0)
                };
                heights[j * columns + r] = z;
                scaled_slopes[j * columns + r] = s;
            }
        }
        Ok(RoadColumns {
            spacing,
            samples,
            columns,
            roads,
            heights,
            scaled_slopes,
        })
    }

    /// Road `r`'s height (m) and scaled slope (m) at sample `j` (`j < samples`).
    #[inline(always)]
    pub fn sample(&self, r: usize, j: usize) -> (f64, f64) {
        let k = j * self.columns + r;
        (self.heights[k], self.scaled_slopes[k])
    }

    /// Bytes in f64.
    pub fn bytes(&self) -> u64 {
        16 * (self.samples * self.columns) as u64
    }
}

/// Steady RMS values of the linear vehicle's responses to a road.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ResponseRms {
    /// Body acceleration, m/s^2.
    pub body_acc_m_s2: f64,
    /// ISO 2631-1 Wk-weighted body acceleration `a_w`, m/s^2.
    pub a_w_m_s2: f64,
    /// Suspension travel, m.
    pub travel_m: f64,
    /// Dynamic tyre force, N.
    pub tyre_force_n: f64,
}

impl ResponseRms {
    /// From the mean squares, in the field order.
    fn from_mean_squares(ms: [f64; 4]) -> Self {
        ResponseRms {
            body_acc_m_s2: ms[0].sqrt(),
            a_w_m_s2: ms[1].sqrt(),
            travel_m: ms[2].sqrt(),
            tyre_force_n: ms[3].sqrt(),
        }
    }
}

/// `|H_q(f)|^2` of body acceleration, weighted acceleration, travel and tyre force of the
/// linear model (`es = et = 0`, smooth contact) at `f` Hz.
fn response_squares(p: &VehicleParams, f: f64) -> [f64; 4] {
    let h = frequency_response(p, f);
    let acc = h.body_acc.norm_sqr();
    [
        acc,
        acc * wk(f).norm_sqr(),
        h.travel.norm_sqr(),
        h.tyre_force.norm_sqr(),
    ]
}

/// The steady RMS responses of the linear vehicle `p` (its cubic terms ignored) to the
/// realisation `road` at `speed` m/s: `sqrt(sum_i |H_q(v n_i)|^2 A_i^2 / 2)` over the
/// road's own harmonics (what a long enough run averages to).
pub fn linear_response_rms(p: &VehicleParams, road: &Realisation, speed: f64) -> ResponseRms {
    let mut ms = [0.0; 4];
    for h in &road.harmonics {
        let sq = response_squares(p, speed * h.n);
        for (m, s) in ms.iter_mut().zip(sq) {
            *m += s * 0.5 * h.amplitude * h.amplitude;
        }
    }
    ResponseRms::from_mean_squares(ms)
}

/// The same from the continuous spectrum: `sqrt(integral of |H_q(v n)|^2 Gd(n) dn)` over
/// `n_lo..n_hi`, by Simpson's rule on `ln n` with `panels` (even) panels: the ride
/// engineer's classic estimate.
pub fn linear_response_rms_continuous(
    p: &VehicleParams,
    gd0: f64,
    speed: f64,
    n_lo: f64,
    n_hi: f64,
    panels: usize,
) -> ResponseRms {
    let panels = panels.max(2).next_multiple_of(2);
    let h = (n_hi / n_lo).ln() / panels as f64;
    let mut ms = [0.0; 4];
    for k in 0..=panels {
        let weight = if k == 0 || k == panels {
            1.0
        } else if k % 2 == 1 {
            4.0
        } else {
            2.0
        };
        let n = n_lo * (h * k as f64).exp();
        // dn = n d(ln n)
        let sq = response_squares(p, speed * n);
        for (m, s) in ms.iter_mut().zip(sq) {
            *m += weight * s * gd(gd0, n) * n * h / 3.0;
        }
    }
    ResponseRms::from_mean_squares(ms)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The sum over a realisation's harmonics and the continuous integral agree (the log
    /// bins resolve the body mode's half-power band, 2 zeta = 12 % wide, with ~ 45 bins at
    /// every speed), and the integral converges in its panels.
    #[test]
    fn harmonic_sum_and_continuous_integral_agree() {
        let p = VehicleParams {
            e_s: 0.0,
            e_t: 0.0,
            ..VehicleParams::default()
        };
        let gd0 = class_gd0("C").unwrap();
        let road = Realisation::new(gd0, N_MIN, N_MAX, 2048, 11, 0).unwrap();
        for speed in [5.0, 15.0, 30.0] {
            let sum = linear_response_rms(&p, &road, speed);
            let integral = linear_response_rms_continuous(&p, gd0, speed, N_MIN, N_MAX, 20_000);
            let finer = linear_response_rms_continuous(&p, gd0, speed, N_MIN, N_MAX, 40_000);
            for (name, a, b, c) in [
                (
                    "body_acc",
                    sum.body_acc_m_s2,
                    integral.body_acc_m_s2,
                    finer.body_acc_m_s2,
                ),
                ("a_w", sum.a_w_m_s2, integral.a_w_m_s2, finer.a_w_m_s2),
                ("travel", sum.travel_m, integral.travel_m, finer.travel_m),
                (
                    "tyre_force",
                    sum.tyre_force_n,
                    integral.tyre_force_n,
                    finer.tyre_force_n,
                ),
            ] {
                assert!(
                    (b / c - 1.0).abs() < 1e-9,
                    "{name} at {speed} m/s: {b} vs {c}"
                );
                assert!(
                    (a / b - 1.0).abs() < 0.01,
                    "{name} at {speed} m/s: {a} vs {b}"
                );
            }
            // Comfort weighting only removes: a_w below the unweighted RMS.
            assert!(sum.a_w_m_s2 < sum.body_acc_m_s2);
        }
    }

    #[test]
    fn classes_are_iso_8608s() {
        assert_eq!(class_gd0("A").unwrap(), 16e-6);
        assert_eq!(class_gd0("c").unwrap(), 256e-6);
        assert_eq!(class_gd0("H").unwrap(), 262144e-6);
        // Each class is four times the one before: 6 dB apart.
        for w in CLASSES.windows(2) {
            assert_eq!(w[1].1 / w[0].1, 4.0);
        }
        for bad in ["", "I", "AB", "1"] {
            assert!(class_gd0(bad).is_err(), "{bad:?}");
        }
    }

    /// The harmonics' mean square is the PSD's integral over the band, exactly (at the
    /// geometric centre `Gd(n_c) (b - a)` is the bin's integral of `n^-2`), and the
    /// profile's own mean square over a long stretch is the harmonics' to within the
    /// averaging error ~ 1 / (pi L dn_min) (dn_min the narrowest bin).
    #[test]
    fn a_realisation_has_the_spectrums_mean_square() {
        let gd0 = class_gd0("C").unwrap();
        let road = Realisation::new(gd0, N_MIN, N_MAX, 4096, 7, 0).unwrap();
        let exact = mean_square(gd0, N_MIN, N_MAX);
        let harmonics = road.mean_square();
        assert!(
            (harmonics / exact - 1.0).abs() < 1e-12,
            "{harmonics} vs {exact}"
        );
        // 64 harmonics: dn_min = 9.6e-4 /m, over 100 km the averaging error is ~ 3e-3.
        let road = Realisation::new(gd0, N_MIN, N_MAX, 64, 7, 1).unwrap();
        let length = 1e5;
        let samples = 800_000; // dx = 0.125 m: above Nyquist for n_max = 2.83 /m
        let dx = length / samples as f64;
        let sampled: f64 = (0..samples)
            .map(|k| road.height(k as f64 * dx).powi(2))
            .sum::<f64>()
            / samples as f64;
        let harmonics = road.mean_square();
        assert!(
            (sampled / harmonics - 1.0).abs() < 0.02,
            "{sampled} vs {harmonics}"
        );
    }

    /// The slope is the height's derivative (central differences).
    #[test]
    fn the_slope_is_the_heights_derivative() {
        let road = Realisation::new(class_gd0("B").unwrap(), N_MIN, N_MAX, 256, 1, 3).unwrap();
        for x in [0.0, 1.7, 123.4] {
            let h = 1e-4;
            let fd = (road.height(x + h) - road.height(x - h)) / (2.0 * h);
            assert!((fd - road.slope(x)).abs() < 1e-6 * road.slope(x).abs().max(1e-3));
        }
    }

    /// The table reproduces the realisation between its samples: at the default spacing
    /// a class C road's height within 1e-3 of its RMS and its slope within 2e-2 of the
    /// slope's RMS (the shortest waves carry the slope); halving the spacing divides the
    /// height error by about 16 (cubic Hermite: fourth order). Seen: 1.4e-4 and 7.1e-3 at
    /// 0.05 m, 8.7e-6 for the height at 0.025 m.
    #[test]
    fn the_table_interpolates_the_realisation() {
        let road = Realisation::new(class_gd0("C").unwrap(), N_MIN, N_MAX, 512, 5, 0).unwrap();
        let length = 200.0;
        let errors = |dx: f64| {
            let t = RoadTable::from_realisation(&road, length, dx).unwrap();
            let (mut ez, mut es, mut rz, mut rs) = (0.0f64, 0.0f64, 0.0, 0.0);
            let samples = 20_000;
            for k in 0..samples {
                // Off the samples: an irrational stride.
                let x = (k as f64 * 0.618_034 * length / samples as f64) % length;
                let (z, s) = t.at(x);
                ez = ez.max((z - road.height(x)).abs());
                es = es.max((s - road.slope(x)).abs());
                rz += road.height(x).powi(2);
                rs += road.slope(x).powi(2);
            }
            let (rz, rs) = ((rz / samples as f64).sqrt(), (rs / samples as f64).sqrt());
            (ez / rz, es / rs)
        };
        let (ez, es) = errors(DEFAULT_SPACING);
        assert!(ez < 1e-3 && es < 2e-2, "{ez:e} {es:e}");
        let (fine, _) = errors(DEFAULT_SPACING / 2.0);
        assert!(ez / fine > 10.0, "{ez:e} -> {fine:e}");
        let t = RoadTable::from_realisation(&road, 1000.0, DEFAULT_SPACING).unwrap();
        assert_eq!(t.bytes(), 16 * 20_001);
        assert_eq!(t.length(), 1000.0);
    }

    /// A bump's table is the half sine at its samples, with continuous slope, flat beyond.
    #[test]
    fn a_bump_is_a_half_sine() {
        let t = RoadTable::bump(0.1, 2.0, 5.0, 20.0, 0.01).unwrap();
        for x in [5.5, 6.0, 6.3] {
            let (z, s) = t.at(x);
            let k = std::f64::consts::PI / 2.0;
            assert!((z - 0.1 * (k * (x - 5.0)).sin()).abs() < 1e-8, "{x}: {z}");
            assert!(
                (s - 0.1 * k * (k * (x - 5.0)).cos()).abs() < 1e-5,
                "{x}: {s}"
            );
        }
        assert_eq!(t.at(3.0), (0.0, 0.0));
        assert_eq!(t.at(15.0), (0.0, 0.0));
        let pothole = RoadTable::bump(-0.05, 1.0, 1.0, 5.0, 0.01).unwrap();
        assert!(pothole.at(1.5).0 < -0.049);
        assert!(RoadTable::bump(0.1, 0.01, 0.0, 1.0, 0.01).is_err());
        assert!(RoadTable::bump(f64::NAN, 1.0, 0.0, 1.0, 0.01).is_err());
    }

    /// A measured profile is resampled on the table's grid and checked: strictly rising,
    /// finite, gaps within the bound (each refusal names the row).
    #[test]
    fn a_measured_profile_is_checked_and_resampled() {
        let xs: Vec<f64> = (0..=100).map(|i| i as f64 * 0.1).collect();
        let zs: Vec<f64> = xs.iter().map(|x| 0.01 * x).collect();
        let t = RoadTable::from_profile(&xs, &zs, 0.05, 0.5).unwrap();
        assert_eq!(t.heights.len(), 201);
        let (z, s) = t.at(3.33);
        assert!(
            (z - 0.0333).abs() < 1e-12 && (s - 0.01).abs() < 1e-12,
            "{z} {s}"
        );
        let err = |xs: &[f64], zs: &[f64]| {
            RoadTable::from_profile(xs, zs, 0.05, 0.5)
                .unwrap_err()
                .to_string()
        };
        assert!(err(&[0.0, 0.2, 0.1], &[0.0; 3]).contains("row 3"));
        assert!(err(&[0.0, 0.1, 0.2], &[0.0, f64::NAN, 0.0]).contains("row 2"));
        let e = err(&[0.0, 0.1, 1.0], &[0.0; 3]);
        assert!(e.contains("row 3") && e.contains("0.5 m apart"), "{e}");
        assert!(err(&[0.0], &[0.0]).contains("at least 2"));
    }

    /// Phases are a pure function of (seed, realisation, harmonic), uniform on [0, 2 pi).
    #[test]
    fn phases_are_reproducible_and_uniform() {
        let a = Realisation::new(64e-6, N_MIN, N_MAX, 1000, 42, 5).unwrap();
        let b = Realisation::new(64e-6, N_MIN, N_MAX, 1000, 42, 5).unwrap();
        assert_eq!(a, b);
        let c = Realisation::new(64e-6, N_MIN, N_MAX, 1000, 42, 6).unwrap();
        assert_ne!(a.harmonics[0].phase, c.harmonics[0].phase);
        let mean: f64 = (0..100_000).map(|i| phase(1, 2, i)).sum::<f64>() / 100_000.0;
        assert!((mean - std::f64::consts::PI).abs() < 0.02, "{mean}");
        assert!((0..1000).all(|i| (0.0..std::f64::consts::TAU).contains(&phase(3, 4, i))));
    }
}
