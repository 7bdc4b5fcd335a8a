//! The plan of a run: the one place that validates an ensemble and its [`RunConfig`],
//! chooses every member's steps per period, sizes the stroboscopic ring and the totals,
//! and builds the forcing tables and the vehicle and member constants. Backends only
//! pack what the plan holds into their own layouts and run it, so every engine integrates
//! exactly the same thing.

use super::{Ensemble, MAX_STROBE_KEEP, Precision, RunConfig, StepRule};
use crate::error::{QcarError, Result};
use crate::integrate::{
    ForcingTable, MAX_STEPS_PER_PERIOD, MIN_STEPS_PER_PERIOD, MemberConstants, steps_for_fast_mode,
};
use crate::model::{Coefficients, KernelConstants, linear};

/// What an engine can run: its precisions and limits. Backends report it
/// (`Backend::capabilities`); [`Plan::precision_on`] checks a plan against it.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Capabilities {
    /// The engine in a few words (`reference`, `cpu (avx512+fma)`, an adapter's name).
    pub name: String,
    /// Precisions it computes in.
    pub precisions: Vec<Precision>,
    /// Largest number of steps per forcing period it accepts.
    pub max_steps_per_period: u32,
    /// The GPU adapter it runs on (`None` on the CPU).
    pub adapter: Option<String>,
    /// Whether it carries tangent dynamics ([`super::Tangents`]).
    pub tangents: bool,
}

impl Capabilities {
    /// The precision a run asking for `requested` is computed in: `requested` itself, or
    /// f64 for an engine that only has f64 (more precise is acceptable); `None` when the
    /// engine cannot reach `requested` (f64 on an adapter without it).
    pub fn runs(&self, requested: Precision) -> Option<Precision> {
        if self.precisions.contains(&requested) {
            Some(requested)
        } else if requested == Precision::F32 && self.precisions.contains(&Precision::F64) {
            Some(Precision::F64)
        } else {
            None
        }
    }
}

/// The constants of one vehicle, in both forms the engines use.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct VehicleConstants {
    /// Textbook coefficients (the reference integrator).
    pub coefficients: Coefficients,
    /// Factored constants per unit wheel mass (the ensemble kernels).
    pub kernel: KernelConstants,
    /// |x1| or |x2| beyond this counts as divergence, m.
    pub runaway_limit: f64,
}

impl VehicleConstants {
    /// The bound the ensemble kernels clamp the tyre force over `m` to, m/s^2: `W/m` with
    /// unilateral contact; with smooth contact `largest`, the precision's largest real
    /// (a clamp that never acts).
    pub fn tyre_clamp(&self, largest: f64) -> f64 {
        if self.kernel.unilateral {
            self.kernel.wheel_load
        } else {
            largest
        }
    }
}

/// A member's forcing and step sizes as the ensemble kernels take them: the ground terms
/// negated, so that each enters the tyre's spring and damper as one multiply-add. Both
/// engines read these, so the negation is written once.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct KernelMember {
    /// `-phi0`, m.
    pub neg_phi0: f64,
    /// `-phi0 w`, m/s.
    pub neg_phid_amp: f64,
    /// The step `h`, s.
    pub h: f64,
    /// `h/2`, s.
    pub hh: f64,
    /// `h/6`, s.
    pub h6: f64,
}

/// A validated run of one ensemble: every quantity a backend needs, derived once.
#[derive(Debug, Clone)]
pub struct Plan<'a> {
    ensemble: &'a Ensemble,
    config: RunConfig,
    steps: Vec<u32>,
    slots: usize,
    total_periods: u64,
    /// One per distinct step count, ascending.
    tables: Vec<ForcingTable>,
    vehicles: Vec<VehicleConstants>,
}

impl<'a> Plan<'a> {
    /// Checks `ensemble` and `config` and derives everything a backend needs.
    pub fn new(ensemble: &'a Ensemble, config: &RunConfig) -> Result<Self> {
        ensemble.validate()?;
        if config.record_periods < 1 {
            return Err(QcarError::invalid(
                "record_periods",
                config.record_periods,
                ">= 1",
            ));
        }
        if config.tangents.monodromy && config.tangents.monodromy_window() > config.record_periods {
            return Err(QcarError::invalid(
                "monodromy_periods",
                config.tangents.monodromy_periods,
                format!(
                    "<= record_periods = {} (the monodromy lies in the recorded window)",
                    config.record_periods
                ),
            ));
        }
        let total = config.transient_periods as u128 + config.record_periods as u128;
        // Period indices travel as u32 to the GPU.
        if total >= u32::MAX as u128 {
            return Err(QcarError::invalid(
                "periods",
                total,
                format!("< {}", u32::MAX),
            ));
        }
        if !(1..=MAX_STROBE_KEEP).contains(&config.strobe_keep) {
            return Err(QcarError::invalid(
                "strobe_keep",
                config.strobe_keep,
                format!(">= 1 and <= {MAX_STROBE_KEEP}"),
            ));
        }
        let floor = match config.steps {
            StepRule::Fixed(n) | StepRule::Default { n_min: n } => n,
        };
        if !(MIN_STEPS_PER_PERIOD..=MAX_STEPS_PER_PERIOD).contains(&floor) {
            return Err(QcarError::invalid(
                "steps_per_period",
                floor,
                format!(">= {MIN_STEPS_PER_PERIOD} and <= {MAX_STEPS_PER_PERIOD}"),
            ));
        }
        let total_periods = total as u64;
        let steps = member_steps(ensemble, config.steps)?;
        let mut distinct = steps.clone();
        distinct.sort_unstable();
        distinct.dedup();
        let tables = distinct.into_iter().map(ForcingTable::new).collect();
        let vehicles = ensemble
            .vehicles
            .iter()
            .map(|v| VehicleConstants {
                coefficients: Coefficients::from(v),
                kernel: KernelConstants::from(v),
                runaway_limit: v.runaway_limit(),
            })
            .collect();
        let all = total_periods.saturating_add(1);
        let slots = config
            .strobe_keep
            .min(usize::try_from(all).unwrap_or(usize::MAX));
        Ok(Plan {
            ensemble,
            config: *config,
            steps,
            slots,
            total_periods,
            tables,
            vehicles,
        })
    }

    /// The ensemble.
    pub fn ensemble(&self) -> &'a Ensemble {
        self.ensemble
    }

    /// Number of members.
    pub fn len(&self) -> usize {
        self.steps.len()
    }

    /// True without members (never: [`Plan::new`] refuses an empty ensemble).
    pub fn is_empty(&self) -> bool {
        self.steps.is_empty()
    }

    /// The precision asked for.
    pub fn precision(&self) -> Precision {
        self.config.precision
    }

    /// The precision an engine with `caps` computes this plan in, or the error that it
    /// cannot.
    pub fn precision_on(&self, caps: &Capabilities) -> Result<Precision> {
        if let Some(&n) = self.steps.iter().max()
            && n > caps.max_steps_per_period
        {
            return Err(QcarError::invalid(
                "steps_per_period",
                n,
                format!("<= {} on {}", caps.max_steps_per_period, caps.name),
            ));
        }
        if self.config.tangents.any() && !caps.tangents {
            return Err(QcarError::UnsupportedTangents {
                backend: caps.name.clone(),
            });
        }
        caps.runs(self.config.precision)
            .ok_or_else(|| QcarError::UnsupportedPrecision {
                backend: caps.name.clone(),
                precision: self.config.precision.label(),
                missing: "SHADER_F64",
            })
    }

    /// Steps per forcing period of member `i`.
    pub fn steps(&self, i: usize) -> u32 {
        self.steps[i]
    }

    /// Steps per forcing period of every member.
    pub fn all_steps(&self) -> &[u32] {
        &self.steps
    }

    /// The forcing tables, one per distinct step count, ascending.
    pub fn tables(&self) -> &[ForcingTable] {
        &self.tables
    }

    /// The forcing table of `n` steps per period (`n` must be the step count of a member).
    pub fn table(&self, n: u32) -> &ForcingTable {
        let k = self
            .tables
            .binary_search_by_key(&n, |t| t.steps_per_period())
            .unwrap_or_else(|k| k.min(self.tables.len() - 1));
        &self.tables[k]
    }

    /// Constants of vehicle `v`.
    pub fn vehicle(&self, v: usize) -> &VehicleConstants {
        &self.vehicles[v]
    }

    /// Constants of every vehicle, in ensemble order.
    pub fn vehicles(&self) -> &[VehicleConstants] {
        &self.vehicles
    }

    /// Forcing amplitudes and step sizes of member `i` (computed on demand: a million
    /// members need no second copy).
    pub fn member(&self, i: usize) -> MemberConstants {
        MemberConstants::new(&self.ensemble.members[i].excitation, self.steps[i])
    }

    /// [`Plan::member`] as the ensemble kernels take it.
    pub fn kernel_member(&self, i: usize) -> KernelMember {
        let c = self.member(i);
        KernelMember {
            neg_phi0: -c.phi0,
            neg_phid_amp: -c.phid_amp,
            h: c.h,
            hh: c.hh,
            h6: c.h6,
        }
    }

    /// Periods integrated, `P`.
    pub fn total_periods(&self) -> u64 {
        self.total_periods
    }

    /// First period of the recorded window.
    pub fn record_start(&self) -> u64 {
        self.config.transient_periods
    }

    /// The recorded window of member `i` in seconds: `record_periods` of its forcing
    /// periods (a Lyapunov exponent is the log-growth over it).
    pub fn window_seconds(&self, i: usize) -> f64 {
        self.config.record_periods as f64 * self.ensemble.members[i].excitation.period()
    }

    /// The tangent dynamics to carry.
    pub fn tangents(&self) -> super::Tangents {
        self.config.tangents
    }

    /// Stroboscopic points kept per member: `min(strobe_keep, P + 1)`.
    pub fn slots(&self) -> usize {
        self.slots
    }

    /// Member-steps of the whole run (saturating), for progress bars.
    pub fn member_steps(&self) -> u64 {
        let sum: u128 = self.steps.iter().map(|&n| n as u128).sum();
        u64::try_from(sum * self.total_periods as u128).unwrap_or(u64::MAX)
    }
}

/// The steps per period of every member under `rule` (the fastest mode is computed once
/// per vehicle), each checked against [`MAX_STEPS_PER_PERIOD`].
fn member_steps(ensemble: &Ensemble, rule: StepRule) -> Result<Vec<u32>> {
    let steps: Vec<u32> = match rule {
        StepRule::Fixed(n) => vec![n; ensemble.len()],
        StepRule::Default { n_min } => {
            let fast: Vec<f64> = ensemble
                .vehicles
                .iter()
                .map(linear::fastest_mode_hz)
                .collect::<Result<_>>()?;
            ensemble
                .members
                .iter()
                .map(|m| steps_for_fast_mode(fast[m.vehicle], m.excitation.f, n_min))
                .collect()
        }
    };
    if let Some(i) = steps.iter().position(|&n| n > MAX_STEPS_PER_PERIOD) {
        let member = &ensemble.members[i];
        let f_fast = linear::fastest_mode_hz(&ensemble.vehicles[member.vehicle])?;
        return Err(QcarError::invalid(
            format!("member[{i}].f"),
            member.excitation.f,
            crate::integrate::slowest_forcing_text(f_fast),
        ));
    }
    Ok(steps)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::{Excitation, VehicleParams};

    fn two_frequencies() -> Ensemble {
        let mut e = Ensemble::new(VehicleParams::default());
        e.push(Excitation { phi0: 0.05, f: 1.0 }, [0.0; 4]);
        e.push(
            Excitation {
                phi0: 0.05,
                f: 20.0,
            },
            [0.0; 4],
        );
        e.push(Excitation { phi0: 0.1, f: 1.0 }, [0.0; 4]);
        e
    }

    #[test]
    fn derives_steps_tables_slots_and_totals() {
        let ens = two_frequencies();
        let config = RunConfig {
            transient_periods: 3,
            record_periods: 2,
            strobe_keep: 100,
            ..RunConfig::default()
        };
        let plan = Plan::new(&ens, &config).unwrap();
        // ceil(60 * 11.7956 / 1) = 708; 20 Hz takes the floor of 400.
        assert_eq!(plan.all_steps(), [708, 400, 708]);
        let ns: Vec<u32> = plan.tables().iter().map(|t| t.steps_per_period()).collect();
        assert_eq!(ns, [400, 708]);
        assert_eq!(plan.table(708).steps_per_period(), 708);
        assert_eq!((plan.total_periods(), plan.record_start()), (5, 3));
        assert_eq!(plan.slots(), 6, "all of y(0T)..y(5T)");
        assert_eq!(plan.member_steps(), 5 * (708 + 400 + 708));
        let m = plan.member(1);
        assert_eq!(m.h, 1.0 / 20.0 / 400.0);
        assert_eq!(m.phid_amp, 0.05 * (std::f64::consts::TAU * 20.0));
    }

    #[test]
    fn refuses_bad_runs_before_any_work() {
        let ens = two_frequencies();
        let bad = |c: RunConfig, needle: &str| {
            let e = Plan::new(&ens, &c).unwrap_err().to_string();
            assert!(e.contains(needle), "{e}");
        };
        let ok = RunConfig::default();
        bad(
            RunConfig {
                record_periods: 0,
                ..ok
            },
            "record_periods = 0",
        );
        bad(
            RunConfig {
                strobe_keep: 0,
                ..ok
            },
            "strobe_keep = 0",
        );
        bad(
            RunConfig {
                steps: StepRule::Fixed(3),
                ..ok
            },
            "steps_per_period = 3",
        );
        bad(
            RunConfig {
                transient_periods: u64::MAX,
                ..ok
            },
            "invalid periods",
        );
        let empty = Ensemble::new(VehicleParams::default());
        assert!(Plan::new(&empty, &ok).is_err());
    }

    #[test]
    fn capabilities_decide_the_precision() {
        let ens = two_frequencies();
        let f32_run = RunConfig {
            precision: Precision::F32,
            ..RunConfig::default()
        };
        let plan = Plan::new(&ens, &f32_run).unwrap();
        let only_f64 = Capabilities {
            name: "reference".into(),
            precisions: vec![Precision::F64],
            max_steps_per_period: MAX_STEPS_PER_PERIOD,
            adapter: None,
            tangents: true,
        };
        assert_eq!(plan.precision_on(&only_f64).unwrap(), Precision::F64);
        let only_f32 = Capabilities {
            name: "gl".into(),
            precisions: vec![Precision::F32],
            max_steps_per_period: 500,
            adapter: Some("gl".into()),
            tangents: false,
        };
        // 708 steps at 1 Hz exceed this engine's limit.
        let e = plan.precision_on(&only_f32).unwrap_err().to_string();
        assert!(e.contains("<= 500 on gl"), "{e}");
        let plan = Plan::new(&ens, &RunConfig::default()).unwrap();
        let roomy = Capabilities {
            max_steps_per_period: MAX_STEPS_PER_PERIOD,
            ..only_f32
        };
        let e = plan.precision_on(&roomy).unwrap_err().to_string();
        assert!(e.contains("gl cannot run f64"), "{e}");
    }
}
