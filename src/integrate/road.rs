//! The reference integrator of a vehicle on a road (docs/model.md, "Road input" and "Ride
//! comfort"): classical RK4 in time with the ground read from a [`RoadColumns`] (the road tables side by side) at each
//! stage (`phi = z(x0 + v t)`, `phid = v z'(x0 + v t)`, on the whole-step-per-sample grid of
//! [`RoadGrid`]), the ISO 2631-1 `Wk` filter
//! integrated as eight extra states through the same stages (its input, the body
//! acceleration, changes within a step, so an exact discretisation with a held input would
//! be less accurate, not more), and the ride and road-holding metrics collected at every
//! step's start over the recorded window, as the ensemble kernels collect extremes.

use super::MemberStatus;
use crate::error::{QcarError, Result};
use crate::model::comfort::{Biquad, wk_rate, wk_sections};
use crate::model::road::RoadColumns;
use crate::model::{Coefficients, State, is_runaway};

/// RK4 steps per period of the vehicle's fastest mode: the harmonic input's rule.
pub use super::STEPS_PER_FAST_PERIOD;
/// RK4 steps per period of the road's highest temporal frequency `v n_max`.
pub const STEPS_PER_ROAD_PERIOD: f64 = 20.0;

/// The largest step (s) for a vehicle whose fastest mode is `f_fast` Hz at `speed` m/s on
/// a road whose content reaches `n_max` cycles/m: the finer of 60 steps a fast-mode
/// period and 20 a period of `v n_max`, and never above 1 ms (well within RK4's stability
/// for the `Wk` filter's 100 Hz low-pass, `h < 4.3 ms`). [`RoadGrid`] refines it to a
/// whole number of steps per road sample.
pub fn road_step(f_fast: f64, speed: f64, n_max: f64) -> f64 {
    let rate = (STEPS_PER_FAST_PERIOD * f_fast)
        .max(STEPS_PER_ROAD_PERIOD * speed * n_max)
        .max(1000.0);
    1.0 / rate
}

/// The most RK4 steps per road sample (a speed of 1 mm/s at 1 ms steps and 5 cm spacing
/// needs 50 000).
pub const MAX_STEPS_PER_SAMPLE: u32 = 1 << 20;

/// The time grid of the members at one speed: `p` whole RK4 steps per road sample, so
/// every RK4 stage (start, middle, end of a step: half-step `H = 2 j + 0, 1, 2`) falls on
/// sample `H div 2p` at the fraction `(H mod 2p) / 2p` exactly, the same on every engine
/// and in any precision (a position `v t` in f32 would be off by centimetres after a few
/// kilometres). The Hermite weights of the `2p` fractions are computed here once, in f64,
/// with the speed folded in: entry `k` holds the weights of `(z_j, dx z'_j, z_j+1,
/// dx z'_j+1)` for the height and then for the ground velocity `v dz/dx`.
#[derive(Debug, Clone, PartialEq)]
pub struct RoadGrid {
    /// Speed, m/s.
    pub speed: f64,
    /// RK4 steps per road sample, `p`.
    pub steps_per_sample: u32,
    /// The step `dx / (v p)`, s.
    pub step: f64,
    /// Per half-step fraction `k = 0..2p`: four height weights, four velocity weights.
    pub weights: Vec<[f64; 8]>,
}

impl RoadGrid {
    /// Steps per sample `p` and the step (s) at `speed` m/s on samples `spacing` m apart
    /// with steps of at most `max_step` s (without building the weights); an error for a
    /// speed, spacing or step that is not finite and positive, or a `p` beyond
    /// [`MAX_STEPS_PER_SAMPLE`].
    pub fn size(speed: f64, spacing: f64, max_step: f64) -> Result<(u32, f64)> {
        for (name, v) in [("speed", speed), ("spacing", spacing), ("step", max_step)] {
            if !(v.is_finite() && v > 0.0) {
                return Err(QcarError::invalid(name, v, "finite and > 0"));
            }
        }
        let p = (spacing / (speed * max_step)).ceil();
        if p > MAX_STEPS_PER_SAMPLE as f64 {
            return Err(QcarError::invalid(
                "speed",
                speed,
                format!(
                    "at most {MAX_STEPS_PER_SAMPLE} RK4 steps of {max_step:e} s per {spacing} m road sample"
                ),
            ));
        }
        let p = p.max(1.0) as u32;
        Ok((p, spacing / (speed * p as f64)))
    }

    /// The grid at `speed` m/s on samples `spacing` m apart with steps of at most
    /// `max_step` s (errors as [`RoadGrid::size`]).
    pub fn new(speed: f64, spacing: f64, max_step: f64) -> Result<Self> {
        let (p, step) = Self::size(speed, spacing, max_step)?;
        let per_second = speed / spacing;
        let weights = (0..2 * p)
            .map(|k| {
                let (wz, wd) = crate::model::road::hermite_basis(k as f64 / (2 * p) as f64);
                [
                    wz[0],
                    wz[1],
                    wz[2],
                    wz[3],
                    wd[0] * per_second,
                    wd[1] * per_second,
                    wd[2] * per_second,
                    wd[3] * per_second,
                ]
            })
            .collect();
        Ok(RoadGrid {
            speed,
            steps_per_sample: p,
            step,
            weights,
        })
    }

    /// Bytes of the weights of a grid with `p` steps per sample (f64).
    pub fn weight_bytes(p: u32) -> u64 {
        2 * p as u64 * 64
    }

    /// The sample and the weights' entry of half-step `half` (`2 j` starts step `j`).
    #[inline(always)]
    pub fn locate(&self, half: u64) -> (usize, usize) {
        let per = 2 * self.steps_per_sample as u64;
        ((half / per) as usize, (half % per) as usize)
    }

    /// Samples a run of `steps` steps from sample `start` reads (the last one's end and
    /// the sample after it).
    pub fn samples_read(&self, start: usize, steps: u64) -> usize {
        samples_read(self.steps_per_sample, start, steps)
    }
}

/// Samples a run of `steps` steps from sample `start` reads with `p` steps per sample.
pub fn samples_read(p: u32, start: usize, steps: u64) -> usize {
    start
        .saturating_add((steps / p as u64) as usize)
        .saturating_add(2)
}

/// Ground displacement (m) and velocity (m/s) of road `r` at half-step `half` of `grid`,
/// from sample `start`: the weights of [`RoadGrid`] applied to two samples.
#[inline(always)]
pub fn ground(
    roads: &RoadColumns,
    r: usize,
    grid: &RoadGrid,
    start: usize,
    half: u64,
) -> (f64, f64) {
    let (j, k) = grid.locate(half);
    let w = &grid.weights[k];
    let (z0, s0) = roads.sample(r, start + j);
    let (z1, s1) = roads.sample(r, start + j + 1);
    (
        w[0] * z0 + w[1] * s0 + w[2] * z1 + w[3] * s1,
        w[4] * z0 + w[5] * s0 + w[6] * z1 + w[7] * s1,
    )
}

/// One member on a road.
#[derive(Debug, Clone, Copy)]
pub struct RoadMember<'a> {
    /// The vehicle's coefficients (contact model included).
    pub coeffs: Coefficients,
    /// |x1| or |x2| beyond this counts as divergence, m.
    pub runaway_limit: f64,
    /// The roads.
    pub roads: &'a RoadColumns,
    /// Which road.
    pub road: usize,
    /// The time grid of its speed.
    pub grid: &'a RoadGrid,
    /// The sample the run starts at.
    pub start: usize,
    /// Steps skipped before the metrics are collected (the transient).
    pub transient_steps: u64,
    /// Steps of the recorded window.
    pub record_steps: u64,
}

/// Ride and road-holding metrics of one member over its recorded window (docs/model.md,
/// "Ride comfort"; the CSV columns of `qcar road`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RideMetrics {
    /// RMS body acceleration, m/s^2.
    pub body_acc_rms_m_s2: f64,
    /// Largest |body acceleration|, m/s^2.
    pub body_acc_peak_m_s2: f64,
    /// ISO 2631-1 Wk-weighted RMS body acceleration `a_w`, m/s^2.
    pub a_w_m_s2: f64,
    /// RMS dynamic tyre force (the force the wheel feels), N.
    pub tyre_force_rms_n: f64,
    /// Dynamic load coefficient `RMS(F_t) / W`.
    pub dlc: f64,
    /// RMS suspension travel, m.
    pub travel_rms_m: f64,
    /// Largest |suspension travel|, m.
    pub travel_peak_m: f64,
    /// Share of the window with `F_t > W` (airborne with unilateral contact).
    pub contact_lost_fraction: f64,
}

impl RideMetrics {
    /// Every metric NaN: a member that diverged.
    pub fn nan() -> Self {
        RideMetrics {
            body_acc_rms_m_s2: f64::NAN,
            body_acc_peak_m_s2: f64::NAN,
            a_w_m_s2: f64::NAN,
            tyre_force_rms_n: f64::NAN,
            dlc: f64::NAN,
            travel_rms_m: f64::NAN,
            travel_peak_m: f64::NAN,
            contact_lost_fraction: f64::NAN,
        }
    }

    /// The metrics of a recorded window of `samples` samples from `sums` =
    /// `[sum a^2, max |a|, sum a_w^2, sum F_t^2, sum travel^2, max |travel|]` (body
    /// acceleration `a`, weighted `a_w`, tyre force in N) and its samples with `F_t > W`
    /// (`wheel_load_n` = W, N). Every engine finishes with this.
    pub fn from_sums(sums: [f64; 6], lost: u64, samples: u64, wheel_load_n: f64) -> Self {
        let [acc2, acc_peak, aw2, ft2, travel2, travel_peak] = sums;
        let n = samples.max(1) as f64;
        let tyre_force_rms = (ft2 / n).sqrt();
        RideMetrics {
            body_acc_rms_m_s2: (acc2 / n).sqrt(),
            body_acc_peak_m_s2: acc_peak,
            a_w_m_s2: (aw2 / n).sqrt(),
            tyre_force_rms_n: tyre_force_rms,
            dlc: tyre_force_rms / wheel_load_n,
            travel_rms_m: (travel2 / n).sqrt(),
            travel_peak_m: travel_peak,
            contact_lost_fraction: lost as f64 / n,
        }
    }
}

/// The vehicle's and the filter's states together.
type Full = [f64; 12];

/// The running sums of the metrics.
#[derive(Default)]
struct Sums {
    acc2: f64,
    acc_peak: f64,
    aw2: f64,
    ft2: f64,
    travel2: f64,
    travel_peak: f64,
    lost: u64,
    samples: u64,
}

impl RoadMember<'_> {
    /// The rate of the full state at half-step `half`, the forces there and the
    /// weighted acceleration.
    #[inline(always)]
    fn rate(
        &self,
        sections: &[Biquad; 4],
        y: &Full,
        half: u64,
    ) -> (Full, crate::model::Forces, f64) {
        let (phi, phid) = ground(self.roads, self.road, self.grid, self.start, half);
        let v: State = [y[0], y[1], y[2], y[3]];
        let f = self.coeffs.forces(&v, phi, phid);
        let q: [f64; 8] = std::array::from_fn(|k| y[4 + k]);
        let (dq, weighted) = wk_rate(sections, &q, f.body_acc);
        let mut d = [0.0; 12];
        d[..4].copy_from_slice(&[y[1], f.body_acc, y[3], f.wheel_acc]);
        d[4..].copy_from_slice(&dq);
        (d, f, weighted)
    }

    /// Integrates the member from rest on the road's height at its start (both masses at
    /// `z(x0)`, at rest, the filter empty) and returns how it ended and its metrics (NaN
    /// for a member that diverged; its `Diverged { period }` counts steps here, a road
    /// having no forcing period).
    pub fn run(&self) -> (MemberStatus, RideMetrics) {
        let sections = wk_sections();
        let h = self.grid.step;
        let z0 = self.roads.sample(self.road, self.start).0;
        let mut y: Full = [0.0; 12];
        y[0] = z0;
        y[2] = z0;
        let mut sums = Sums::default();
        let total = self.transient_steps + self.record_steps;
        for i in 0..total {
            let (k1, f, weighted) = self.rate(&sections, &y, 2 * i);
            if i >= self.transient_steps {
                sums.acc2 += f.body_acc * f.body_acc;
                sums.acc_peak = sums.acc_peak.max(f.body_acc.abs());
                sums.aw2 += weighted * weighted;
                sums.ft2 += f.tyre_force * f.tyre_force;
                sums.travel2 += f.travel * f.travel;
                sums.travel_peak = sums.travel_peak.max(f.travel.abs());
                sums.lost += u64::from(f.contact_lost);
                sums.samples += 1;
            }
            let along = |c: f64, k: &Full| -> Full { std::array::from_fn(|j| y[j] + c * k[j]) };
            let (k2, _, _) = self.rate(&sections, &along(0.5 * h, &k1), 2 * i + 1);
            let (k3, _, _) = self.rate(&sections, &along(0.5 * h, &k2), 2 * i + 1);
            let (k4, _, _) = self.rate(&sections, &along(h, &k3), 2 * i + 2);
            let next: Full = std::array::from_fn(|j| {
                y[j] + h / 6.0 * (k1[j] + 2.0 * k2[j] + 2.0 * k3[j] + k4[j])
            });
            let vehicle = [next[0], next[1], next[2], next[3]];
            // The filter's sections are a cascade fed within each stage, so a non-finite
            // state anywhere reaches the last section's two in the same step: the kernels'
            // test, kept the same here.
            let filter_size = next[10].abs() + next[11].abs();
            if is_runaway(&vehicle, self.runaway_limit) || !filter_size.is_finite() {
                return (MemberStatus::Diverged { period: i }, RideMetrics::nan());
            }
            y = next;
        }
        (
            MemberStatus::Ok,
            RideMetrics::from_sums(
                [
                    sums.acc2,
                    sums.acc_peak,
                    sums.aw2,
                    sums.ft2,
                    sums.travel2,
                    sums.travel_peak,
                ],
                sums.lost,
                sums.samples,
                self.coeffs.wheel_load,
            ),
        )
    }
}
