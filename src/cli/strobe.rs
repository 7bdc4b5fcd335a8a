//! `qcar strobe`: stroboscopic maps of one or a few members over many periods.

use std::path::PathBuf;

use clap::Args;

use super::engine::EngineArgs;
use super::{VehicleArgs, parse_state, validate_state, validate_tolerance};
use crate::analysis::PeriodOptions;
use crate::ensemble::member_steps;
use crate::error::{QcarError, Result};
use crate::integrate::MemberStatus;
use crate::model::params::validate_count;
use crate::model::{Excitation, State};
use crate::output::strobe::{projection_plot, strobe_csv, time_plot};
use crate::studies::strobe::{StrobeSpec, run_strobe, time_series};

/// Arguments of `qcar strobe`.
#[derive(Debug, Args)]
pub struct StrobeArgs {
    /// Forcing frequency, Hz.
    #[arg(long, value_name = "HZ", default_value_t = 1.0)]
    pub f: f64,
    /// Ground amplitude, m.
    #[arg(long, value_name = "M", default_value_t = 0.05)]
    pub phi0: f64,
    /// Initial state x1,v1,x2,v2 (m, m/s); repeat for several members.
    #[arg(long, value_name = "X1,V1,X2,V2", value_parser = parse_state, default_value = "0,0,0,0")]
    pub y0: Vec<State>,
    /// Forcing periods (stroboscopic points k = 0..P).
    #[arg(long, value_name = "P", default_value_t = 5000)]
    pub periods: u64,
    /// Leave out the first K points (the transient) from the CSV and the plots.
    #[arg(long, value_name = "K", default_value_t = 0)]
    pub skip: usize,
    /// RK4 steps per period (default: max(400, ceil(60 f_fast / f))).
    #[arg(long, value_name = "N")]
    pub steps_per_period: Option<u64>,
    /// Largest period looked for.
    #[arg(long, value_name = "P", default_value_t = 16)]
    pub p_max: usize,
    /// Period-detection tolerance (default: 1e-6 in f64, 1e-4 in f32).
    #[arg(long, value_name = "TOL")]
    pub period_tol: Option<f64>,
    /// Distance to the final orbit that ends the transient (relative).
    #[arg(long, value_name = "TOL", default_value = "1e-3")]
    pub transient_tol: f64,
    /// Periods of the first member's time series plot.
    #[arg(long, value_name = "P", default_value_t = 20)]
    pub time_periods: u64,
    /// Output prefix: <prefix>.csv, <prefix>_x1v1.png, <prefix>_x2v2.png, <prefix>_time_x1.png, <prefix>_time_x2.png.
    #[arg(long, value_name = "PREFIX", default_value = "strobe")]
    pub out: PathBuf,
    #[command(flatten)]
    pub engine: EngineArgs,
    #[command(flatten)]
    pub vehicle: VehicleArgs,
}

/// Runs `qcar strobe`.
pub fn strobe(args: &StrobeArgs) -> Result<()> {
    let vehicle = args.vehicle.resolve()?;
    let excitation = Excitation {
        phi0: args.phi0,
        f: args.f,
    };
    excitation.validate()?;
    for y in &args.y0 {
        validate_state("y0", y)?;
    }
    validate_count("periods", args.periods, 1)?;
    validate_count("p_max", args.p_max as u64, 1)?;
    validate_tolerance("transient_tol", args.transient_tol)?;
    if args.skip as u64 > args.periods {
        return Err(QcarError::invalid(
            "skip",
            args.skip,
            format!("<= periods = {}", args.periods),
        ));
    }
    let precision = args.engine.precision.into();
    let period_tol = args
        .period_tol
        .unwrap_or_else(|| crate::ensemble::Precision::period_tolerance(&precision));
    validate_tolerance("period_tol", period_tol)?;
    let steps = super::step_rule(args.steps_per_period)?;
    let spec = StrobeSpec {
        vehicle,
        excitation,
        initial_states: args.y0.clone(),
        periods: args.periods,
        steps,
        precision,
        period: PeriodOptions {
            p_max: args.p_max,
            tol: period_tol,
            window: 4 * args.p_max,
        },
        transient_tol: args.transient_tol,
    };
    let mut probe = crate::ensemble::Ensemble::new(vehicle);
    probe.push(excitation, args.y0[0]);
    let n = member_steps(&probe, steps)?[0];

    let selected = args.engine.open()?;
    let members = run_strobe(selected.backend.as_ref(), &spec)?;
    let file = |suffix: &str| crate::output::prefixed(&args.out, "strobe", suffix);
    let csv = strobe_csv(&file(".csv"), &members, args.skip)?;
    let title = |plane: &str| {
        format!(
            "Stroboscopic map on ({plane}), f = {} Hz, phi0 = {} m, points {}..{}",
            args.f, args.phi0, args.skip, args.periods
        )
    };
    projection_plot(
        &file("_x1v1.png"),
        &title("x1, v1"),
        &members,
        args.skip,
        true,
    )?;
    projection_plot(
        &file("_x2v2.png"),
        &title("x2, v2"),
        &members,
        args.skip,
        false,
    )?;
    let series = time_series(&vehicle, &excitation, args.y0[0], n, args.time_periods, 1);
    time_plot(
        &file("_time_x1.png"),
        &format!("Body x1(t), f = {} Hz, phi0 = {} m", args.f, args.phi0),
        "x1 [m]",
        series.iter().map(|p| (p.0, p.1)).collect(),
    )?;
    time_plot(
        &file("_time_x2.png"),
        &format!("Wheel x2(t), f = {} Hz, phi0 = {} m", args.f, args.phi0),
        "x2 [m]",
        series.iter().map(|p| (p.0, p.2)).collect(),
    )?;
    let out = csv.finish()?;
    for (i, m) in members.iter().enumerate() {
        let head = format!(
            "member {i}: {} periods, N = {}",
            args.periods, m.steps_per_period
        );
        if let MemberStatus::Diverged { period } = m.status {
            println!("{head}: diverged in period {period}");
            continue;
        }
        match (m.summary.period, m.summary.transient) {
            (Some(p), Some(t)) => println!(
                "{head}: stroboscopic period {p}, transient {t} periods (to within {:e})",
                args.transient_tol
            ),
            _ => println!(
                "{head}: no period up to {} (quasi-periodic, chaotic or not settled)",
                args.p_max
            ),
        }
    }
    println!("wrote {}", out.display());
    for s in ["_x1v1.png", "_x2v2.png", "_time_x1.png", "_time_x2.png"] {
        println!("wrote {}", file(s).display());
    }
    Ok(())
}
