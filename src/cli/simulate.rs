//! `qcar simulate`: one quarter car, its trajectory and stroboscopic points.

use std::path::PathBuf;

use clap::{Args, ValueEnum};

use super::engine::provenance;
use super::flags::with_flags;
use super::{Console, VehicleArgs, parse_state};
use crate::analysis::PeriodOptions;
use crate::error::{Result, number};
use crate::integrate::{Dop853Options, MemberStatus, checked_steps_per_period};
use crate::model::{Excitation, State};
use crate::output::trajectory::{strobe_points_csv, trajectory_csv};
use crate::studies::simulate::{DEFAULT_RTOL, SimulateSpec, Simulation, simulate as run};

/// Integration method of `qcar simulate`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum Method {
    /// Classical RK4 with N steps per forcing period (the reference the ensembles use).
    Rk4,
    /// Adaptive Dormand-Prince 8(5,3); N and --every then only set the output times.
    Dop853,
}

/// Arguments of `qcar simulate`.
#[derive(Debug, Args)]
pub struct SimulateArgs {
    /// Forcing frequency f, Hz (> 0).
    #[arg(long, value_parser = super::units::frequency, value_name = "HZ", default_value_t = 1.0)]
    pub f: f64,
    /// Ground amplitude phi0, m (>= 0).
    #[arg(long, value_parser = super::units::length, value_name = "M", default_value_t = 0.05)]
    pub phi0: f64,
    /// Initial state x1,v1,x2,v2 (m, m/s) at t = 0.
    #[arg(long, value_name = "X1,V1,X2,V2", value_parser = parse_state, default_value = "0,0,0,0", allow_hyphen_values = true)]
    pub y0: State,
    /// Number of forcing periods to integrate (>= 1).
    #[arg(long, value_name = "P", default_value_t = 200)]
    pub periods: u64,
    /// RK4 steps per forcing period (>= 4); default max(400, ceil(60 f_fast / f)).
    #[arg(long, value_name = "N")]
    pub steps_per_period: Option<u64>,
    /// Write every K-th step to the trajectory CSV (>= 1).
    #[arg(long, value_name = "K", default_value_t = 1)]
    pub every: u64,
    /// Integration method.
    #[arg(long, value_enum, default_value_t = Method::Rk4)]
    pub method: Method,
    /// Relative tolerance of --method dop853, >= 2.2e-15 and < 1 (absolute tolerance is
    /// 1e-3 of it, in SI units) [default: 1e-12].
    #[arg(long, value_name = "TOL")]
    pub rtol: Option<f64>,
    /// Output file (one file), the trajectory:
    /// t_s,x1_m,v1_m_s,x2_m,v2_m_s,phi_m,travel_m,tyre_force_n,body_acc_m_s2 (`-`: standard
    /// output, the summary then on stderr).
    #[arg(long, value_name = "FILE.csv", default_value = "simulate.csv")]
    pub out: PathBuf,
    /// Also write the stroboscopic points: k,x1_m,v1_m_s,x2_m,v2_m_s (y at t = kT; `-`:
    /// standard output).
    #[arg(long, value_name = "FILE.csv")]
    pub strobe_out: Option<PathBuf>,
    /// Largest stroboscopic period tried, in forcing periods.
    #[arg(long, value_name = "P", default_value_t = 16)]
    pub p_max: usize,
    /// Relative tolerance of period detection (over the last 4 p_max points).
    #[arg(long, value_name = "TOL", default_value = "1e-6")]
    pub period_tol: f64,
    /// Relative distance to the final orbit that ends the transient.
    #[arg(long, value_name = "TOL", default_value = "1e-3")]
    pub transient_tol: f64,
    #[command(flatten)]
    pub vehicle: VehicleArgs,
}

pub(super) const FLAGS: [(&str, &str); 10] = [
    ("f", "--f"),
    ("phi0", "--phi0"),
    ("y0", "--y0"),
    ("periods", "--periods"),
    ("every", "--every"),
    ("p_max", "--p-max"),
    ("period_tol", "--period-tol"),
    ("transient_tol", "--transient-tol"),
    ("rtol", "--rtol"),
    ("steps_per_period", "--steps-per-period"),
];

/// The run `args` ask for, checked: every check of the command, before any work.
pub(crate) fn checked(args: &SimulateArgs) -> Result<SimulateSpec> {
    with_flags(&FLAGS, || {
        super::refuse_unused(
            "rtol",
            args.rtol,
            args.method == Method::Dop853,
            "--method dop853",
            "RK4 takes --steps-per-period",
        )?;
        let spec = SimulateSpec {
            vehicle: args.vehicle.resolve()?,
            excitation: Excitation {
                phi0: args.phi0,
                f: args.f,
            },
            y0: args.y0,
            periods: args.periods,
            every: args.every,
            steps_per_period: args
                .steps_per_period
                .map(|n| checked_steps_per_period("steps_per_period", n))
                .transpose()?,
            dop853: match args.method {
                Method::Rk4 => None,
                Method::Dop853 => {
                    let rtol = args.rtol.unwrap_or(DEFAULT_RTOL);
                    Some(Dop853Options {
                        rtol,
                        atol: rtol * 1e-3,
                    })
                }
            },
            period_search: PeriodOptions {
                p_max: args.p_max,
                tol: args.period_tol,
                window: args.p_max.saturating_mul(4),
            },
            transient_tol: args.transient_tol,
        };
        spec.validate()?;
        Ok(spec)
    })
}

/// Runs `qcar simulate`.
pub fn simulate(args: &SimulateArgs, out: &Console) -> Result<()> {
    let outputs = super::out_and_strobe_out(&args.out, args.strobe_out.as_deref());
    let out = &out.with_stdout_taken(super::writes_stdout(&outputs));
    // Everything is checked before any file is touched.
    let spec = checked(args)?;
    let n = with_flags(&FLAGS, || spec.steps())?;
    out.check_memory(
        spec.kept_bytes(),
        format!(
            "{} stroboscopic points x {}",
            spec.periods.saturating_add(1),
            crate::error::bytes(2 * std::mem::size_of::<State>() as u64)
        ),
    )?;
    super::check_outputs(outputs)?;
    let meta = provenance(
        Some(&spec.vehicle),
        None,
        Some(crate::ensemble::Precision::F64),
        None,
    );
    let mut recorder = trajectory_csv(&args.out, &spec, n, &meta)?;
    let ran = with_flags(&FLAGS, || {
        run(&spec, &mut recorder, &crate::backend::NoProgress)
    })?;
    let rows = recorder.rows();
    let (trajectory, strobe) = recorder.finish()?;

    // The stroboscopic file is complete before either file is renamed into place.
    let strobe_csv = match &args.strobe_out {
        Some(path) => Some(strobe_points_csv(path, &strobe, &meta)?),
        None => None,
    };
    let written = trajectory.finish()?;
    if let Some(csv) = strobe_csv {
        let path = csv.finish()?;
        out.say(format!(
            "wrote {} ({} stroboscopic points)",
            path.display(),
            strobe.len()
        ));
    }
    out.say(format!("wrote {} ({rows} rows)", written.display()));
    report(out, &spec, &ran, strobe.len());
    Ok(())
}

/// The run's lines after the files: the method, the status, the period and transient.
fn report(out: &Console, spec: &SimulateSpec, ran: &Simulation, points: usize) {
    let method = match &spec.dop853 {
        None => "rk4".to_string(),
        Some(opts) => format!("dop853, rtol {:e}", opts.rtol),
    };
    out.say(format!(
        "f = {} Hz, phi0 = {} m, {} periods, N = {} steps per period ({method})",
        number(spec.excitation.f),
        number(spec.excitation.phi0),
        spec.periods,
        ran.steps_per_period
    ));
    if let MemberStatus::Diverged { period } = ran.status {
        super::flag_members(1, 0);
        out.say(format!(
            "status: diverged in period {period} (|x| above {:e} m or not finite)",
            spec.vehicle.runaway_limit()
        ));
        return;
    }
    out.say("status: ok");
    let search = &spec.period_search;
    match ran.summary.period {
        Some(p) => out.say(format!(
            "stroboscopic period: {p} (tolerance {:e} over the last {} points)",
            search.tol,
            search.window.min(points)
        )),
        None => out.say(format!(
            "stroboscopic period: none up to p_max = {} (quasi-periodic, chaotic or not settled)",
            search.p_max
        )),
    }
    if let Some(t) = ran.summary.transient {
        out.say(format!(
            "transient: {t} periods (to within {:e} of the final orbit)",
            spec.transient_tol
        ));
    }
}
