//! `qcar simulate`: one quarter car, its trajectory and stroboscopic points.

use std::path::PathBuf;

use clap::{Args, ValueEnum};

use super::engine::provenance;
use super::flags::with_flags;
use super::{Console, VehicleArgs, parse_state, validate_state, validate_tolerance};
use crate::analysis::{PeriodOptions, summarize};
use crate::error::{QcarError, Result, number};
use crate::integrate::dop853::run_dop853;
use crate::integrate::{
    DEFAULT_MIN_STEPS_PER_PERIOD, Dop853Options, ForcingTable, MAX_STEPS_PER_PERIOD, MemberStatus,
    Observer, Rk4Member, checked_steps_per_period, default_steps_per_period,
};
use crate::model::params::validate_count;
use crate::model::{Coefficients, Excitation, State};
use crate::output::trajectory::{TrajectoryWriter, strobe_points_csv};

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

const FLAGS: [(&str, &str); 10] = [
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

/// The relative tolerance of --method dop853 unless --rtol gives one.
const DEFAULT_RTOL: f64 = 1e-12;

/// Periods per slice of an RK4 simulation: a signal is looked at between slices.
const SLICE_PERIODS: u64 = 64;

/// An observer seeing the steps and periods of a slice that starts `steps` steps and
/// `periods` periods into the run, as the whole run would number them.
struct Shifted<'a, O> {
    inner: &'a mut O,
    steps: u64,
    periods: u64,
}

impl<O: Observer> Observer for Shifted<'_, O> {
    fn step(&mut self, n: u64, y: &State, phi: f64, phid: f64) {
        self.inner.step(n + self.steps, y, phi, phid);
    }

    fn period_end(&mut self, k: u64, y: &State) {
        self.inner.period_end(k + self.periods, y);
    }
}

/// Runs `qcar simulate`.
pub fn simulate(args: &SimulateArgs, out: &Console) -> Result<()> {
    let outputs = super::out_and_strobe_out(&args.out, args.strobe_out.as_deref());
    let out = &out.with_stdout_taken(super::writes_stdout(&outputs));
    // Everything is checked before any file is touched.
    let (params, exc, n, dop853) = with_flags(&FLAGS, || {
        let params = args.vehicle.resolve()?;
        let exc = Excitation {
            phi0: args.phi0,
            f: args.f,
        };
        exc.validate()?;
        crate::model::linear::check_forcing_frequency(&params, "f", exc.f)?;
        validate_state("y0", &args.y0)?;
        // A start beyond the divergence bound would write infinite forces into the
        // trajectory's first row: refused like the orbit studies' starts.
        crate::model::linear::check_orbit_start(&params, "y0", &args.y0)?;
        validate_count("periods", args.periods, 1)?;
        validate_count("every", args.every, 1)?;
        super::validate_p_max(args.p_max)?;
        validate_tolerance("period_tol", args.period_tol)?;
        validate_tolerance("transient_tol", args.transient_tol)?;
        super::refuse_unused(
            "rtol",
            args.rtol,
            args.method == Method::Dop853,
            "--method dop853",
            "RK4 takes --steps-per-period",
        )?;
        let dop853 = match args.method {
            Method::Rk4 => None,
            Method::Dop853 => {
                let rtol = args.rtol.unwrap_or(DEFAULT_RTOL);
                let opts = Dop853Options {
                    rtol,
                    atol: rtol * 1e-3,
                };
                opts.validate()?;
                Some(opts)
            }
        };
        let n = match args.steps_per_period {
            Some(n) => checked_steps_per_period("steps_per_period", n)?,
            None => {
                let n = default_steps_per_period(&params, exc.f, DEFAULT_MIN_STEPS_PER_PERIOD)?;
                if n > MAX_STEPS_PER_PERIOD {
                    return Err(QcarError::invalid(
                        "f",
                        exc.f,
                        crate::integrate::slowest_forcing_text(
                            crate::model::linear::fastest_mode_hz(&params)?,
                        ),
                    ));
                }
                n
            }
        };
        Ok((params, exc, n, dop853))
    })?;
    // The stroboscopic points are kept for the period search (a Vec: up to twice its
    // length), the trajectory streams to its file.
    let per_point = 2 * std::mem::size_of::<State>() as u64;
    out.check_memory(
        args.periods.saturating_add(1).saturating_mul(per_point),
        format!(
            "{} stroboscopic points x {}",
            args.periods.saturating_add(1),
            crate::error::bytes(per_point)
        ),
    )?;
    super::check_outputs(outputs)?;
    let meta = provenance(
        Some(&params),
        None,
        Some(crate::ensemble::Precision::F64),
        None,
    );
    let mut recorder = TrajectoryWriter::create(
        &args.out,
        Coefficients::from(&params),
        args.every,
        exc.period() / n as f64,
        &args.y0,
        exc.phi0 * exc.omega(),
        &meta,
    )?;
    let mut y = args.y0;
    let status = match dop853 {
        None => {
            let table = ForcingTable::new(n);
            let member = Rk4Member::new(&params, &exc, &table);
            // In slices of periods, so that a signal stops the run between two (each period
            // starts at phase 0 of the table: the slices are the whole run, bit for bit).
            let mut done = 0;
            let mut status = MemberStatus::Ok;
            while done < args.periods && status == MemberStatus::Ok {
                crate::error::check_interrupt()?;
                let slice = SLICE_PERIODS.min(args.periods - done);
                let mut shifted = Shifted {
                    inner: &mut recorder,
                    steps: done * u64::from(n),
                    periods: done,
                };
                status = match member.run(&mut y, slice, &mut shifted) {
                    MemberStatus::Diverged { period } => MemberStatus::Diverged {
                        period: period + done,
                    },
                    ok => ok,
                };
                done += slice;
            }
            status
        }
        Some(opts) => run_dop853(
            &params,
            &exc,
            &mut y,
            n,
            args.every,
            args.periods,
            &opts,
            &mut recorder,
        )?,
    };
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

    let method = match dop853 {
        None => "rk4".to_string(),
        Some(opts) => format!("dop853, rtol {:e}", opts.rtol),
    };
    out.say(format!(
        "f = {} Hz, phi0 = {} m, {} periods, N = {n} steps per period ({method})",
        number(exc.f),
        number(exc.phi0),
        args.periods
    ));
    if let MemberStatus::Diverged { period } = status {
        super::flag_members(1, 0);
        out.say(format!(
            "status: diverged in period {period} (|x| above {:e} m or not finite)",
            params.runaway_limit()
        ));
        return Ok(());
    }
    out.say("status: ok");
    let opts = PeriodOptions {
        p_max: args.p_max,
        tol: args.period_tol,
        window: 4 * args.p_max,
    };
    let summary = summarize(&strobe, &opts, args.transient_tol);
    match summary.period {
        Some(p) => out.say(format!(
            "stroboscopic period: {p} (tolerance {:e} over the last {} points)",
            args.period_tol,
            opts.window.min(strobe.len())
        )),
        None => out.say(format!(
            "stroboscopic period: none up to p_max = {} (quasi-periodic, chaotic or not settled)",
            args.p_max
        )),
    }
    if let Some(t) = summary.transient {
        out.say(format!(
            "transient: {t} periods (to within {:e} of the final orbit)",
            args.transient_tol
        ));
    }
    Ok(())
}
