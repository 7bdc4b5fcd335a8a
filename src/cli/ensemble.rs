//! `qcar ensemble`: a frequency-spread ensemble on one of the backends.

use std::path::PathBuf;

use clap::Args;

use super::engine::{Bar, EngineArgs};
use super::{VehicleArgs, parse_state, validate_state};
use crate::ensemble::{Ensemble, EnsembleResult, RunConfig, frequency_grid, member_steps};
use crate::error::{QcarError, Result};
use crate::integrate::MemberStatus;
use crate::model::params::validate_count;
use crate::model::{Excitation, State};
use crate::output::{CsvOut, fmt_f64};

/// Arguments of `qcar ensemble`.
#[derive(Debug, Args)]
pub struct EnsembleArgs {
    /// Lowest forcing frequency, Hz.
    #[arg(long, value_name = "HZ", default_value_t = 0.5)]
    pub f_min: f64,
    /// Highest forcing frequency, Hz.
    #[arg(long, value_name = "HZ", default_value_t = 20.0)]
    pub f_max: f64,
    /// Number of members (frequencies).
    #[arg(long, value_name = "COUNT", default_value_t = 4096)]
    pub n: usize,
    /// Space the frequencies logarithmically (default: evenly).
    #[arg(long)]
    pub log: bool,
    /// Ground amplitude of every member, m.
    #[arg(long, value_name = "M", default_value_t = 0.05)]
    pub phi0: f64,
    /// Initial state of every member x1,v1,x2,v2 (m, m/s).
    #[arg(long, value_name = "X1,V1,X2,V2", value_parser = parse_state, default_value = "0,0,0,0")]
    pub y0: State,
    /// Forcing periods in all, transient and recorded window (>= record).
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
    /// One row per member: member,f_hz,phi0_m,status, the minima and maxima, the final state.
    #[arg(long, value_name = "FILE.csv", default_value = "ensemble.csv")]
    pub out: PathBuf,
    /// Kept stroboscopic points: member,k,x1_m,v1_m_s,x2_m,v2_m_s.
    #[arg(long, value_name = "FILE.csv")]
    pub strobe_out: Option<PathBuf>,
    #[command(flatten)]
    pub engine: EngineArgs,
    #[command(flatten)]
    pub vehicle: VehicleArgs,
}

/// Header of the per-member CSV.
pub const MEMBER_HEADER: [&str; 20] = [
    "member",
    "f_hz",
    "phi0_m",
    "status",
    "x1_min_m",
    "x1_max_m",
    "x2_min_m",
    "x2_max_m",
    "travel_min_m",
    "travel_max_m",
    "tyre_force_min_n",
    "tyre_force_max_n",
    "body_acc_min_m_s2",
    "body_acc_max_m_s2",
    "x1_m",
    "v1_m_s",
    "x2_m",
    "v2_m_s",
    "steps_per_period",
    "diverged_in_period",
];

/// Header of the stroboscopic CSV.
pub const STROBE_HEADER: [&str; 6] = ["member", "k", "x1_m", "v1_m_s", "x2_m", "v2_m_s"];

/// Runs `qcar ensemble`.
pub fn ensemble(args: &EnsembleArgs) -> Result<()> {
    let params = args.vehicle.resolve()?;
    let freqs = frequency_grid(args.f_min, args.f_max, args.n, args.log)?;
    Excitation {
        phi0: args.phi0,
        f: args.f_min,
    }
    .validate()?;
    validate_state("y0", &args.y0)?;
    validate_count("periods", args.periods, 1)?;
    validate_count("record", args.record, 1)?;
    if args.record > args.periods {
        return Err(QcarError::invalid(
            "record",
            args.record,
            format!("<= periods = {}", args.periods),
        ));
    }
    let steps = super::step_rule(args.steps_per_period)?;
    let mut ens = Ensemble::new(params);
    for &f in &freqs {
        ens.push(Excitation { phi0: args.phi0, f }, args.y0);
    }
    let config = RunConfig {
        steps,
        transient_periods: args.periods - args.record,
        record_periods: args.record,
        strobe_keep: args.strobe_keep,
        precision: args.engine.precision.into(),
    };
    ens.validate()?;
    config.validate()?;
    let total_work: u64 = member_steps(&ens, steps)?
        .iter()
        .map(|&n| n as u64 * args.periods)
        .sum();

    let selected = args.engine.open()?;
    let bar = Bar::new(total_work);
    let start = std::time::Instant::now();
    let result = selected.backend.run(&ens, &config, &bar)?;
    bar.finish();
    let seconds = start.elapsed().as_secs_f64();

    // Both files are complete before either is renamed into place.
    let members = write_members(&args.out, &ens, &result)?;
    let strobe = match &args.strobe_out {
        Some(path) => Some(write_strobe(path, &result)?),
        None => None,
    };
    let out = members.finish()?;
    let diverged = result
        .members
        .iter()
        .filter(|m| m.status != MemberStatus::Ok)
        .count();
    println!(
        "{} members, {} periods ({} recorded), {} precision on {}",
        ens.len(),
        args.periods,
        args.record,
        result.precision.label(),
        result.engine
    );
    println!(
        "{:.3e} member-steps in {seconds:.2} s ({:.3e} member-steps/s); {diverged} diverged",
        total_work as f64,
        total_work as f64 / seconds.max(1e-9)
    );
    println!("wrote {}", out.display());
    if let Some(s) = strobe {
        println!("wrote {}", s.finish()?.display());
    }
    Ok(())
}

fn write_members(
    path: &std::path::Path,
    ens: &Ensemble,
    result: &EnsembleResult,
) -> Result<CsvOut> {
    let mut csv = CsvOut::create(path, &MEMBER_HEADER)?;
    for (i, (m, o)) in ens.members.iter().zip(&result.members).enumerate() {
        let mut row = vec![
            i.to_string(),
            fmt_f64(m.excitation.f),
            fmt_f64(m.excitation.phi0),
            o.status.label().to_string(),
        ];
        for c in 0..o.min.len() {
            row.push(fmt_f64(o.min[c]));
            row.push(fmt_f64(o.max[c]));
        }
        row.extend(o.final_state.iter().map(|v| fmt_f64(*v)));
        row.push(o.steps_per_period.to_string());
        row.push(match o.status {
            MemberStatus::Ok => String::new(),
            MemberStatus::Diverged { period } => period.to_string(),
        });
        csv.row(&row)?;
    }
    Ok(csv)
}

fn write_strobe(path: &std::path::Path, result: &EnsembleResult) -> Result<CsvOut> {
    let mut csv = CsvOut::create(path, &STROBE_HEADER)?;
    for (i, o) in result.members.iter().enumerate() {
        for (j, p) in result.strobe(i).iter().enumerate() {
            let k = o.strobe_first + j as u64;
            csv.row(
                [i.to_string(), k.to_string()]
                    .into_iter()
                    .chain(p.iter().map(|v| fmt_f64(*v))),
            )?;
        }
    }
    Ok(csv)
}
