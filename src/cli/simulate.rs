//! `qcar simulate`: one quarter car, its trajectory and stroboscopic points.

use std::path::PathBuf;

use clap::{Args, ValueEnum};

use super::{VehicleArgs, parse_state, validate_state, validate_tolerance};
use crate::analysis::{PeriodOptions, summarize};
use crate::error::{QcarError, Result};
use crate::integrate::dop853::run_dop853;
use crate::integrate::{
    DEFAULT_MIN_STEPS_PER_PERIOD, Dop853Options, ForcingTable, MemberStatus, Observer, Rk4Member,
    default_steps_per_period,
};
use crate::model::params::{MIN_STEPS_PER_PERIOD, validate_count};
use crate::model::{Coefficients, Excitation, State};
use crate::output::{CsvOut, fmt_f64};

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
    #[arg(long, value_name = "HZ", default_value_t = 1.0)]
    pub f: f64,
    /// Ground amplitude phi0, m (>= 0).
    #[arg(long, value_name = "M", default_value_t = 0.05)]
    pub phi0: f64,
    /// Initial state x1,v1,x2,v2 (m, m/s) at t = 0.
    #[arg(long, value_name = "X1,V1,X2,V2", value_parser = parse_state, default_value = "0,0,0,0")]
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
    /// Relative tolerance of --method dop853 (absolute tolerance is 1e-3 of it, in SI units).
    #[arg(long, value_name = "TOL", default_value = "1e-12")]
    pub rtol: f64,
    /// Trajectory CSV: t_s,x1_m,v1_m_s,x2_m,v2_m_s,phi_m,travel_m,tyre_force_n,body_acc_m_s2.
    #[arg(long, value_name = "FILE.csv", default_value = "simulate.csv")]
    pub out: PathBuf,
    /// Stroboscopic points CSV: k,x1_m,v1_m_s,x2_m,v2_m_s (y at t = kT).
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

/// Header of the trajectory CSV.
pub const TRAJECTORY_HEADER: [&str; 9] = [
    "t_s",
    "x1_m",
    "v1_m_s",
    "x2_m",
    "v2_m_s",
    "phi_m",
    "travel_m",
    "tyre_force_n",
    "body_acc_m_s2",
];

/// Header of the stroboscopic CSV.
pub const STROBE_HEADER: [&str; 5] = ["k", "x1_m", "v1_m_s", "x2_m", "v2_m_s"];

struct Recorder {
    csv: CsvOut,
    coeffs: Coefficients,
    every: u64,
    /// Seconds per step.
    h: f64,
    strobe: Vec<State>,
    error: Option<QcarError>,
}

impl Recorder {
    fn write(&mut self, t: f64, y: &State, phi: f64, phid: f64) {
        if self.error.is_some() {
            return;
        }
        let f = self.coeffs.forces(y, phi, phid);
        let row = [
            t,
            y[0],
            y[1],
            y[2],
            y[3],
            phi,
            f.travel,
            f.tyre_force,
            f.body_acc,
        ];
        if let Err(e) = self.csv.row(row.iter().map(|v| fmt_f64(*v))) {
            self.error = Some(e);
        }
    }
}

impl Observer for Recorder {
    fn step(&mut self, n: u64, y: &State, phi: f64, phid: f64) {
        if (n + 1).is_multiple_of(self.every) {
            self.write((n + 1) as f64 * self.h, y, phi, phid);
        }
    }
    fn period_end(&mut self, _k: u64, y: &State) {
        self.strobe.push(*y);
    }
}

/// Runs `qcar simulate`.
pub fn simulate(args: &SimulateArgs) -> Result<()> {
    // Everything is checked before any file is touched.
    let params = args.vehicle.resolve()?;
    let exc = Excitation {
        phi0: args.phi0,
        f: args.f,
    };
    exc.validate()?;
    validate_state("y0", &args.y0)?;
    validate_count("periods", args.periods, 1)?;
    validate_count("every", args.every, 1)?;
    validate_count("p_max", args.p_max as u64, 1)?;
    validate_tolerance("period_tol", args.period_tol)?;
    validate_tolerance("transient_tol", args.transient_tol)?;
    validate_tolerance("rtol", args.rtol)?;
    let n = match args.steps_per_period {
        Some(n) => {
            validate_count("steps_per_period", n, MIN_STEPS_PER_PERIOD)?;
            u32::try_from(n).map_err(|_| {
                QcarError::invalid("steps_per_period", n, format!("<= {}", u32::MAX))
            })?
        }
        None => default_steps_per_period(&params, exc.f, DEFAULT_MIN_STEPS_PER_PERIOD)?,
    };

    let mut recorder = Recorder {
        csv: CsvOut::create(&args.out, &TRAJECTORY_HEADER)?,
        coeffs: Coefficients::from(&params),
        every: args.every,
        h: exc.period() / n as f64,
        strobe: vec![args.y0],
        error: None,
    };
    recorder.write(0.0, &args.y0, 0.0, exc.phi0 * exc.omega());
    let mut y = args.y0;
    let status = match args.method {
        Method::Rk4 => {
            let table = ForcingTable::new(n);
            Rk4Member::new(&params, &exc, &table).run(&mut y, args.periods, &mut recorder)
        }
        Method::Dop853 => {
            let opts = Dop853Options {
                rtol: args.rtol,
                atol: args.rtol * 1e-3,
            };
            run_dop853(
                &params,
                &exc,
                &mut y,
                n,
                args.every,
                args.periods,
                &opts,
                &mut recorder,
            )?
        }
    };
    if let Some(e) = recorder.error.take() {
        return Err(e);
    }
    let rows = recorder.csv.rows();
    let strobe = std::mem::take(&mut recorder.strobe);

    // The stroboscopic file is complete before either file is renamed into place.
    let strobe_csv = match &args.strobe_out {
        Some(path) => {
            let mut csv = CsvOut::create(path, &STROBE_HEADER)?;
            for (k, p) in strobe.iter().enumerate() {
                csv.row(std::iter::once(k.to_string()).chain(p.iter().map(|v| fmt_f64(*v))))?;
            }
            Some(csv)
        }
        None => None,
    };
    let out = recorder.csv.finish()?;
    if let Some(csv) = strobe_csv {
        let path = csv.finish()?;
        println!(
            "wrote {} ({} stroboscopic points)",
            path.display(),
            strobe.len()
        );
    }
    println!("wrote {} ({rows} rows)", out.display());

    let method = match args.method {
        Method::Rk4 => "rk4".to_string(),
        Method::Dop853 => format!("dop853, rtol {:e}", args.rtol),
    };
    println!(
        "f = {} Hz, phi0 = {} m, {} periods, N = {n} steps per period ({method})",
        exc.f, exc.phi0, args.periods
    );
    if let MemberStatus::Diverged { period } = status {
        println!(
            "status: diverged in period {period} (|x| above {:e} m or not finite)",
            params.runaway_limit()
        );
        return Ok(());
    }
    println!("status: ok");
    let opts = PeriodOptions {
        p_max: args.p_max,
        tol: args.period_tol,
        window: 4 * args.p_max,
    };
    let summary = summarize(&strobe, &opts, args.transient_tol);
    match summary.period {
        Some(p) => println!(
            "stroboscopic period: {p} (tolerance {:e} over the last {} points)",
            args.period_tol,
            opts.window.min(strobe.len())
        ),
        None => println!(
            "stroboscopic period: none up to p_max = {} (quasi-periodic, chaotic or not settled)",
            args.p_max
        ),
    }
    if let Some(t) = summary.transient {
        println!(
            "transient: {t} periods (to within {:e} of the final orbit)",
            args.transient_tol
        );
    }
    Ok(())
}
