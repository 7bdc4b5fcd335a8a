//! The reference integrator of a vehicle on a road (physics.md, "Road input" and "Ride
//! comfort"): classical RK4 in time with the ground read from a [`RoadTable`] at each
//! stage (`phi = z(x0 + v t)`, `phid = v z'(x0 + v t)`), the ISO 2631-1 `Wk` filter
//! integrated as eight extra states through the same stages (its input, the body
//! acceleration, changes within a step, so an exact discretisation with a held input would
//! be less accurate, not more), and the ride and road-holding metrics collected at every
//! step's start over the recorded window, as the ensemble kernels collect extremes.

use super::MemberStatus;
use crate::model::comfort::{Biquad, wk_rate, wk_sections};
use crate::model::road::RoadTable;
use crate::model::{Coefficients, State, is_runaway};

/// RK4 steps per period of the vehicle's fastest mode (as for harmonic input).
pub const STEPS_PER_FAST_PERIOD: f64 = 60.0;
/// RK4 steps per period of the road's highest temporal frequency `v n_max`.
pub const STEPS_PER_ROAD_PERIOD: f64 = 20.0;

/// The step (s) for a vehicle whose fastest mode is `f_fast` Hz at `speed` m/s on a road
/// whose content reaches `n_max` cycles/m: the finer of 60 steps a fast-mode period and
/// 20 a period of `v n_max`, and never above 1 ms (well within RK4's stability for the
/// `Wk` filter's 100 Hz low-pass, `h < 4.3 ms`).
pub fn road_step(f_fast: f64, speed: f64, n_max: f64) -> f64 {
    let rate = (STEPS_PER_FAST_PERIOD * f_fast)
        .max(STEPS_PER_ROAD_PERIOD * speed * n_max)
        .max(1000.0);
    1.0 / rate
}

/// One member on a road.
#[derive(Debug, Clone, Copy)]
pub struct RoadMember<'a> {
    /// The vehicle's coefficients (contact model included).
    pub coeffs: Coefficients,
    /// |x1| or |x2| beyond this counts as divergence, m.
    pub runaway_limit: f64,
    /// The road.
    pub table: &'a RoadTable,
    /// Speed `v`, m/s.
    pub speed: f64,
    /// Where on the road the run starts, m.
    pub start: f64,
    /// The RK4 step, s.
    pub step: f64,
    /// Steps skipped before the metrics are collected (the transient).
    pub transient_steps: u64,
    /// Steps of the recorded window.
    pub record_steps: u64,
}

/// Ride and road-holding metrics of one member over its recorded window (physics.md,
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
    /// Ground displacement (m) and velocity (m/s) at time `t` s.
    #[inline(always)]
    fn ground(&self, t: f64) -> (f64, f64) {
        let (z, slope) = self.table.at(self.start + self.speed * t);
        (z, self.speed * slope)
    }

    /// The rate of the full state at `t`, the forces there and the weighted
    /// acceleration.
    #[inline(always)]
    fn rate(&self, sections: &[Biquad; 4], y: &Full, t: f64) -> (Full, crate::model::Forces, f64) {
        let (phi, phid) = self.ground(t);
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
        let h = self.step;
        let z0 = self.table.at(self.start).0;
        let mut y: Full = [0.0; 12];
        y[0] = z0;
        y[2] = z0;
        let mut sums = Sums::default();
        let total = self.transient_steps + self.record_steps;
        for i in 0..total {
            let t = i as f64 * h;
            let (k1, f, weighted) = self.rate(&sections, &y, t);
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
            let (k2, _, _) = self.rate(&sections, &along(0.5 * h, &k1), t + 0.5 * h);
            let (k3, _, _) = self.rate(&sections, &along(0.5 * h, &k2), t + 0.5 * h);
            let (k4, _, _) = self.rate(&sections, &along(h, &k3), t + h);
            let next: Full = std::array::from_fn(|j| {
                y[j] + h / 6.0 * (k1[j] + 2.0 * k2[j] + 2.0 * k3[j] + k4[j])
            });
            let vehicle = [next[0], next[1], next[2], next[3]];
            if is_runaway(&vehicle, self.runaway_limit) || !next[4..].iter().all(|v| v.is_finite())
            {
                return (MemberStatus::Diverged { period: i }, RideMetrics::nan());
            }
            y = next;
        }
        let n = sums.samples.max(1) as f64;
        let tyre_force_rms = (sums.ft2 / n).sqrt();
        (
            MemberStatus::Ok,
            RideMetrics {
                body_acc_rms_m_s2: (sums.acc2 / n).sqrt(),
                body_acc_peak_m_s2: sums.acc_peak,
                a_w_m_s2: (sums.aw2 / n).sqrt(),
                tyre_force_rms_n: tyre_force_rms,
                dlc: tyre_force_rms / self.coeffs.wheel_load,
                travel_rms_m: (sums.travel2 / n).sqrt(),
                travel_peak_m: sums.travel_peak,
                contact_lost_fraction: sums.lost as f64 / n,
            },
        )
    }
}
