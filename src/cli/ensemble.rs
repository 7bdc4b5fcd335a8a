//! `qcar ensemble`: a frequency-spread ensemble on one of the backends.

use std::path::PathBuf;

use clap::Args;

use super::engine::{Bar, EngineArgs, provenance};
use super::flags::with_flags;
use super::{Console, Scale, VehicleArgs, parse_state};
use crate::analysis::floquet::multipliers;
use crate::ensemble::{Ensemble, Plan, RunConfig, Tangents};
use crate::error::{QcarError, Result};
use crate::integrate::MemberStatus;
use crate::model::State;
use crate::model::params::validate_count;
use crate::output::ensemble::{members_csv, strobe_points_csv};
use crate::studies::ensemble::EnsembleSpec;

/// Arguments of `qcar ensemble`.
#[derive(Debug, Args)]
pub struct EnsembleArgs {
    /// Lowest frequency, Hz [default: the body mode / 1.79 to two digits, 0.3 Hz for the
    /// paper's vehicle].
    #[arg(long, value_parser = super::units::frequency, value_name = "HZ")]
    pub f_min: Option<f64>,
    /// Highest frequency, Hz [default: 2.54 times the wheel mode to two digits, 30 Hz for
    /// the paper's vehicle].
    #[arg(long, value_parser = super::units::frequency, value_name = "HZ")]
    pub f_max: Option<f64>,
    /// Number of members (frequencies).
    #[arg(long, value_name = "COUNT", default_value_t = 4096, alias = "n")]
    pub nf: usize,
    /// Spacing of the frequencies.
    #[arg(long, value_enum, default_value_t = Scale::Linear)]
    pub f_scale: Scale,
    /// Old spelling of --f-scale log.
    #[arg(long, hide = true)]
    pub log: bool,
    /// Ground amplitude of every member, m.
    #[arg(long, value_parser = super::units::length, value_name = "M", default_value_t = 0.05)]
    pub phi0: f64,
    /// Initial state of every member x1,v1,x2,v2 (m, m/s).
    #[arg(long, value_name = "X1,V1,X2,V2", value_parser = parse_state, default_value = "0,0,0,0", allow_hyphen_values = true)]
    pub y0: State,
    /// Forcing periods in all, transient and recorded window (>= --record).
    #[arg(long, value_name = "P", default_value_t = 200)]
    pub periods: u64,
    /// The last R periods form the recorded window of the minima and maxima (>= 1).
    #[arg(long, value_name = "R", default_value_t = 4)]
    pub record: u64,
    /// Stroboscopic points kept per member (the last K of y(kT), k = 0..P).
    #[arg(long, value_name = "K", default_value_t = 16)]
    pub strobe_keep: usize,
    /// RK4 steps per forcing period for every member (default: each member's own
    /// max(400, ceil(60 f_fast / f))).
    #[arg(long, value_name = "N")]
    pub steps_per_period: Option<u64>,
    /// Output file (one file): one row per member, member,f_hz,phi0_m,status, the minima
    /// and maxima, the final state (`-`: standard output, the summary then on stderr).
    #[arg(long, value_name = "FILE.csv", default_value = "ensemble.csv")]
    pub out: PathBuf,
    /// Also write the kept stroboscopic points: member,k,x1_m,v1_m_s,x2_m,v2_m_s (`-`:
    /// standard output).
    #[arg(long, value_name = "FILE.csv")]
    pub strobe_out: Option<PathBuf>,
    /// Carry the monodromy of the last period and write its eigenvalues per member
    /// (`mu1_re,mu1_im,...,mu4_im,max_abs_mu`): the Floquet multipliers of a member settled
    /// on a period-1 orbit.
    #[arg(long)]
    pub floquet: bool,
    /// With --floquet: the monodromy spans the last K periods (the multipliers of a
    /// period-K orbit); 1 <= K <= --record.
    #[arg(long, value_name = "K", default_value_t = 1, requires = "floquet")]
    pub floquet_periods: u32,
    /// Carry a tangent vector over the recorded window, renormalised every period, and
    /// write the largest Lyapunov exponent per member (`lyapunov_1_s`, 1/s).
    #[arg(long)]
    pub lyapunov: bool,
    #[command(flatten)]
    pub engine: EngineArgs,
    #[command(flatten)]
    pub vehicle: VehicleArgs,
}

/// The flags of the fields the library checks.
pub(super) const FLAGS: [(&str, &str); 12] = [
    ("floquet_periods", "--floquet-periods"),
    ("monodromy_periods", "--floquet-periods"),
    ("strobe_keep", "--strobe-keep"),
    ("f_min", "--f-min"),
    ("f_max", "--f-max"),
    ("nf", "--nf"),
    ("phi0", "--phi0"),
    ("y0", "--y0"),
    ("periods", "--periods"),
    ("record", "--record"),
    ("member.f", "--f-min"),
    // The lowest frequency is checked as an excitation before the grid is built.
    ("f", "--f-min"),
];

/// The ensemble the flags describe and its run settings, checked, within the memory.
pub(crate) fn checked(args: &EnsembleArgs, out: &Console) -> Result<(Ensemble, RunConfig)> {
    with_flags(&FLAGS, || {
        let vehicle = args.vehicle.resolve()?;
        let f_range = super::scan_range(&vehicle, args.f_min, args.f_max)?;
        // A record beyond the periods is named as such, not as a transient that
        // underflows.
        if args.record > args.periods {
            validate_count("periods", args.periods, 1)?;
            return Err(QcarError::invalid(
                "record",
                args.record,
                format!("<= periods = {}", args.periods),
            ));
        }
        let spec = EnsembleSpec {
            vehicle,
            phi0: args.phi0,
            f_range,
            nf: args.nf,
            log: args.f_scale.resolve(args.log, false).is_log(),
            y0: args.y0,
            run: RunConfig {
                steps: super::step_rule(args.steps_per_period)?,
                transient_periods: args.periods - args.record,
                record_periods: args.record,
                strobe_keep: args.strobe_keep,
                precision: args.engine.precision(),
                tangents: Tangents {
                    monodromy: args.floquet,
                    monodromy_periods: args.floquet_periods,
                    lyapunov: args.lyapunov,
                },
            },
        };
        spec.validate()?;
        // The memory before the frequency grid, which alone may not fit.
        out.check_memory(
            spec.host_bytes(),
            format!(
                "{} members x {}",
                spec.nf,
                crate::error::bytes(spec.member_bytes())
            ),
        )?;
        Ok((spec.members()?, spec.run))
    })
}

/// Runs `qcar ensemble`.
pub fn ensemble(args: &EnsembleArgs, out: &Console) -> Result<()> {
    let outputs = super::out_and_strobe_out(&args.out, args.strobe_out.as_deref());
    let out = &out.with_stdout_taken(super::writes_stdout(&outputs));
    let (ens, config) = checked(args, out)?;
    let plan = with_flags(&FLAGS, || Plan::new(&ens, &config))?;
    let total_work = plan.member_steps();
    super::check_outputs(outputs)?;

    let selected = args.engine.open(out)?;
    let backend = selected.backend.as_ref();
    let bar = Bar::new(out, total_work);
    let start = std::time::Instant::now();
    let result = backend.run_plan(&plan, &bar)?;
    bar.finish();
    let seconds = start.elapsed().as_secs_f64();

    let meta = provenance(
        Some(&ens.vehicles[0]),
        Some(backend),
        Some(config.precision),
        None,
    );
    // Both files are complete before either is renamed into place.
    let members = members_csv(&args.out, &ens, &result, config.tangents, &meta)?;
    let strobe = match &args.strobe_out {
        Some(path) => Some(strobe_points_csv(path, &result, &meta)?),
        None => None,
    };
    let written = members.finish()?;
    let diverged = result
        .members
        .iter()
        .filter(|m| m.status != MemberStatus::Ok)
        .count();
    super::flag_members(diverged as u64, 0);
    out.say(format!(
        "{} members, {} periods ({} recorded), {} precision on {}",
        ens.len(),
        args.periods,
        args.record,
        result.precision.label(),
        result.engine
    ));
    out.say(format!(
        "{:.3e} member-steps in {seconds:.2} s ({:.3e} member-steps/s); {diverged} diverged",
        total_work as f64,
        total_work as f64 / seconds.max(1e-9)
    ));
    if args.floquet {
        let (mut stable, mut unstable) = (0, 0);
        for i in 0..result.len() {
            if let Some(m) = result.monodromy(i) {
                if multipliers(m)[0].norm() < 1.0 {
                    stable += 1;
                } else {
                    unstable += 1;
                }
            }
        }
        out.say(format!(
            "monodromy of the last {}: max |mu| < 1 for {stable} members, >= 1 for {unstable}",
            match config.tangents.monodromy_window() {
                1 => "period".to_string(),
                k => format!("{k} periods"),
            }
        ));
    }
    if args.lyapunov {
        let exponents: Vec<f64> = (0..result.len())
            .filter_map(|i| result.lyapunov(i))
            .collect();
        let positive = exponents.iter().filter(|&&l| l > 0.0).count();
        let largest = exponents.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        out.say(format!(
            "largest Lyapunov exponent over the window: > 0 for {positive} of {} members (max {largest:.4} 1/s)",
            exponents.len()
        ));
    }
    super::report_contact(
        out,
        &ens.vehicles[0],
        (0..result.len()).map(|i| (ens.members[i].excitation.f, result.contact_lost_fraction(i))),
    );
    out.say(format!("wrote {}", written.display()));
    if let Some(s) = strobe {
        out.say(format!("wrote {}", s.finish()?.display()));
    }
    Ok(())
}
