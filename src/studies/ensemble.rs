//! A plain ensemble run (`qcar ensemble`): members spread over a frequency range, and
//! their results as tables, one row per member with its extremes, final state and, where
//! carried, Floquet multipliers and Lyapunov exponent; and the stroboscopic points each
//! member kept.

use super::defaults::scan_range;
use super::table::{ColumnValues, STATE_COLUMNS, Table};
use crate::analysis::floquet::multipliers;
use crate::ensemble::{Ensemble, EnsembleResult, RunConfig, Tangents, frequency_grid};
use crate::error::{QcarError, Result};
use crate::integrate::MemberStatus;
use crate::model::params::{validate_count, validate_state};
use crate::model::{Excitation, OBSERVABLE_COLUMNS, State, VehicleParams};

/// A frequency-spread ensemble: `nf` members of one vehicle from one state, at forcing
/// frequencies spread over a range, integrated for the run's periods.
#[derive(Debug, Clone, PartialEq)]
pub struct EnsembleSpec {
    /// The vehicle.
    pub vehicle: VehicleParams,
    /// Ground amplitude, m.
    pub phi0: f64,
    /// Lowest and highest frequency, Hz.
    pub f_range: (f64, f64),
    /// Members (>= 1).
    pub nf: usize,
    /// Frequencies spaced logarithmically (else linearly).
    pub log: bool,
    /// Every member's state at `t = 0` (m, m/s).
    pub y0: State,
    /// The run: transient and recorded periods, kept points, precision, tangents.
    pub run: RunConfig,
}

impl Default for EnsembleSpec {
    /// `qcar ensemble` without flags: 4096 members of the paper's vehicle from rest,
    /// 0.3-30 Hz (linear), 5 cm, 196 periods of transient and 4 recorded.
    fn default() -> Self {
        let vehicle = VehicleParams::default();
        EnsembleSpec {
            vehicle,
            phi0: super::defaults::PHI0,
            // The case study's modes exist: the fallback is never taken.
            f_range: scan_range(&vehicle, None, None).unwrap_or((0.3, 30.0)),
            nf: 4096,
            log: false,
            y0: [0.0; 4],
            run: RunConfig {
                transient_periods: 196,
                tangents: Tangents {
                    monodromy_periods: 1,
                    ..Tangents::default()
                },
                ..RunConfig::default()
            },
        }
    }
}

impl EnsembleSpec {
    /// Checks the specification: the forcing over the range, the start, the periods.
    pub fn validate(&self) -> Result<()> {
        self.vehicle.validate()?;
        let (f_min, f_max) = self.f_range;
        Excitation {
            phi0: self.phi0,
            f: f_min,
        }
        .validate()?;
        crate::model::linear::check_forcing_frequency(&self.vehicle, "f_max", f_max)?;
        validate_state("y0", &self.y0)?;
        let periods = self.periods();
        validate_count("periods", periods, 1)?;
        validate_count("record", self.run.record_periods, 1)?;
        validate_count(
            "floquet_periods",
            self.run.tangents.monodromy_periods as u64,
            1,
        )?;
        if self.run.record_periods > periods {
            return Err(QcarError::invalid(
                "record",
                self.run.record_periods,
                format!("<= periods = {periods}"),
            ));
        }
        crate::ensemble::check_axis_count("nf", self.nf)
    }

    /// Periods integrated in all: the transient and the recorded window.
    pub fn periods(&self) -> u64 {
        self.run
            .transient_periods
            .saturating_add(self.run.record_periods)
    }

    /// Host bytes the run holds at its peak: each member's, and its frequency.
    pub fn host_bytes(&self) -> u64 {
        self.member_bytes().saturating_mul(self.nf as u64)
    }

    /// Host bytes one member holds at the run's peak.
    pub fn member_bytes(&self) -> u64 {
        self.run.host_bytes_per_member().saturating_add(8)
    }

    /// The members, checked: one per frequency of the range.
    pub fn members(&self) -> Result<Ensemble> {
        self.validate()?;
        let (f_min, f_max) = self.f_range;
        let mut ens = Ensemble::new(self.vehicle);
        for f in frequency_grid(f_min, f_max, self.nf, self.log)? {
            ens.push(Excitation { phi0: self.phi0, f }, self.y0);
        }
        Ok(ens)
    }
}

/// One row per member: `member, f_hz, phi0_m, status`, the minimum and maximum of each
/// observable (`x1_min_m, x1_max_m, ...`), the final state, the member's steps per
/// period, the period it diverged in (empty where it did not) and `contact_lost_fraction`
/// (the share of the recorded window with the tyre force over the wheel load; NaN for a
/// diverged member); with the monodromy carried, the eigenvalues of the monodromy of the
/// last K periods by falling modulus (`mu1_re, mu1_im, ..., mu4_im`) and the largest
/// modulus `max_abs_mu`; with the Lyapunov vector, `lyapunov_1_s` (1/s). A diverged
/// member's tangent cells are empty.
pub fn members_table(ens: &Ensemble, result: &EnsembleResult, tangents: Tangents) -> Table {
    use ColumnValues::{Float, Int, OptionalFloat, OptionalInt, Text};
    let n = ens.members.len().min(result.members.len());
    let of = |f: &dyn Fn(usize) -> f64| Float((0..n).map(f).collect());
    let mut t = Table::new()
        .with("member", Int((0..n as i64).collect()))
        .with("f_hz", of(&|i| ens.members[i].excitation.f))
        .with("phi0_m", of(&|i| ens.members[i].excitation.phi0))
        .with(
            "status",
            Text(
                (0..n)
                    .map(|i| result.members[i].status.label().to_string())
                    .collect(),
            ),
        );
    for (c, (name, unit)) in OBSERVABLE_COLUMNS.iter().enumerate() {
        t = t
            .with(
                format!("{name}_min_{unit}"),
                of(&|i| result.members[i].min[c]),
            )
            .with(
                format!("{name}_max_{unit}"),
                of(&|i| result.members[i].max[c]),
            );
    }
    for (c, name) in STATE_COLUMNS.iter().enumerate() {
        t = t.with(*name, of(&|i| result.members[i].final_state[c]));
    }
    t = t
        .with(
            "steps_per_period",
            Int((0..n)
                .map(|i| i64::from(result.members[i].steps_per_period))
                .collect()),
        )
        .with(
            "diverged_in_period",
            OptionalInt(
                (0..n)
                    .map(|i| match result.members[i].status {
                        MemberStatus::Ok => None,
                        MemberStatus::Diverged { period } => Some(period as i64),
                    })
                    .collect(),
            ),
        )
        .with(
            "contact_lost_fraction",
            of(&|i| result.contact_lost_fraction(i)),
        );
    if tangents.monodromy {
        // Eigenvalues by falling modulus, then the largest modulus.
        let mus: Vec<Option<Vec<f64>>> = (0..n)
            .map(|i| {
                result.monodromy(i).map(|m| {
                    let mu = multipliers(m);
                    let mut v: Vec<f64> = mu.iter().flat_map(|z| [z.re, z.im]).collect();
                    v.push(mu[0].norm());
                    v
                })
            })
            .collect();
        let column =
            |k: usize| OptionalFloat(mus.iter().map(|m| m.as_ref().map(|v| v[k])).collect());
        for k in 1..=4 {
            t = t
                .with(format!("mu{k}_re"), column(2 * (k - 1)))
                .with(format!("mu{k}_im"), column(2 * (k - 1) + 1));
        }
        t = t.with("max_abs_mu", column(8));
    }
    if tangents.lyapunov {
        t = t.with(
            "lyapunov_1_s",
            OptionalFloat((0..n).map(|i| result.lyapunov(i)).collect()),
        );
    }
    t
}

/// The stroboscopic points each member kept: `member, k` and its state `y(kT)`.
pub fn strobe_points_table(result: &EnsembleResult) -> Table {
    use ColumnValues::{Float, Int};
    let rows: Vec<(usize, u64, &crate::model::State)> = result
        .members
        .iter()
        .enumerate()
        .flat_map(|(i, o)| {
            result
                .strobe(i)
                .iter()
                .enumerate()
                .map(move |(j, p)| (i, o.strobe_first + j as u64, p))
        })
        .collect();
    let mut t = Table::new()
        .with("member", Int(rows.iter().map(|r| r.0 as i64).collect()))
        .with("k", Int(rows.iter().map(|r| r.1 as i64).collect()));
    for (c, name) in STATE_COLUMNS.iter().enumerate() {
        t = t.with(*name, Float(rows.iter().map(|r| r.2[c]).collect()));
    }
    t
}
