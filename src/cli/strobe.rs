//! `qcar strobe`: stroboscopic maps of one or a few members over many periods.

use std::path::PathBuf;

use clap::Args;

use super::engine::{EngineArgs, provenance};
use super::flags::with_flags;
use super::study::PlotArgs;
use super::{Console, VehicleArgs, parse_state};
use crate::analysis::PeriodOptions;
use crate::ensemble::{Ensemble, MAX_STROBE_KEEP, Plan, RunConfig};
use crate::error::{QcarError, Result, number};
use crate::integrate::MemberStatus;
use crate::model::params::validate_count;
use crate::model::{Excitation, State};
use crate::output::prefixed;
use crate::output::strobe::{projection_plot, strobe_csv, time_plot};
use crate::studies::strobe::{StrobeSpec, run_strobe, time_series};

/// Arguments of `qcar strobe`.
#[derive(Debug, Args)]
pub struct StrobeArgs {
    /// Forcing frequency, Hz.
    #[arg(long, value_parser = super::units::frequency, value_name = "HZ", default_value_t = 1.0)]
    pub f: f64,
    /// Ground amplitude, m.
    #[arg(long, value_parser = super::units::length, value_name = "M", default_value_t = 0.05)]
    pub phi0: f64,
    /// Initial state x1,v1,x2,v2 (m, m/s); repeat for several members.
    #[arg(long, value_name = "X1,V1,X2,V2", value_parser = parse_state, default_value = "0,0,0,0", allow_hyphen_values = true)]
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
    #[arg(
        long,
        value_name = "P",
        default_value_t = 20,
        conflicts_with = "no_plot"
    )]
    pub time_periods: u64,
    /// Output prefix (several files; `DIR/` puts them in DIR under the command's name):
    /// <prefix>.csv and the plots <prefix>_x1v1.png, _x2v2, _time_x1 and _time_x2.
    #[arg(long, value_name = "PREFIX", default_value = "strobe")]
    pub out: PathBuf,
    #[command(flatten)]
    pub plot: PlotArgs,
    #[command(flatten)]
    pub engine: EngineArgs,
    #[command(flatten)]
    pub vehicle: VehicleArgs,
}

pub(super) const FLAGS: [(&str, &str); 8] = [
    ("f", "--f"),
    ("phi0", "--phi0"),
    ("y0", "--y0"),
    ("periods", "--periods"),
    ("skip", "--skip"),
    ("transient_tol", "--transient-tol"),
    ("time_periods", "--time-periods"),
    ("member.f", "--f"),
];

/// The stroboscopic run the flags describe, checked, and the steps per period of its
/// time series.
pub(crate) fn checked(args: &StrobeArgs) -> Result<(StrobeSpec, u32)> {
    with_flags(&FLAGS, || {
        let vehicle = args.vehicle.resolve()?;
        let excitation = Excitation {
            phi0: args.phi0,
            f: args.f,
        };
        let precision = args.engine.precision();
        let period_tol = args
            .period_tol
            .unwrap_or_else(|| precision.period_tolerance());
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
                window: args.p_max.saturating_mul(4),
            },
            transient_tol: args.transient_tol,
        };
        spec.validate()?;
        validate_count("time_periods", args.time_periods, 1)?;
        // The plotted series is integrated on its own: bound its run like the map's.
        if args.time_periods >= MAX_STROBE_KEEP as u64 {
            return Err(QcarError::invalid(
                "time_periods",
                args.time_periods,
                format!("< {MAX_STROBE_KEEP}"),
            ));
        }
        if args.skip as u64 > args.periods {
            return Err(QcarError::invalid(
                "skip",
                args.skip,
                format!("<= periods = {}", args.periods),
            ));
        }
        // The step count of the time series, by the rule the ensemble uses.
        let mut probe = Ensemble::new(vehicle);
        probe.push(excitation, args.y0[0]);
        let config = RunConfig {
            steps,
            ..RunConfig::default()
        };
        let n = Plan::new(&probe, &config)?.steps(0);
        args.engine.validate()?;
        Ok((spec, n))
    })
}

/// Runs `qcar strobe`.
pub fn strobe(args: &StrobeArgs, out: &Console) -> Result<()> {
    let (spec, n) = checked(args)?;
    let figures = with_flags(&FLAGS, || args.plot.figures(&args.out, "strobe"))?;
    super::check_prefix("--out", &args.out)?;
    let csv_path = prefixed(&args.out, "strobe", ".csv");
    super::check_outputs(
        std::iter::once(("--out", csv_path.clone())).chain(super::plot_outputs(
            figures.as_ref(),
            args.plot.origin(),
            &["_x1v1", "_x2v2", "_time_x1", "_time_x2"],
        )),
    )?;

    let selected = args.engine.open(out)?;
    let backend = selected.backend.as_ref();
    let members = with_flags(&FLAGS, || run_strobe(backend, &spec))?;
    let meta = provenance(
        Some(&spec.vehicle),
        Some(backend),
        Some(spec.precision),
        None,
    );
    let csv = strobe_csv(&csv_path, &members, args.skip, &meta)?;
    let mut plots = Vec::new();
    if let Some(fig) = &figures {
        let title = |plane: &str| {
            format!(
                "Stroboscopic map on ({plane}), f = {} Hz, phi0 = {} m, points {}..{}",
                number(args.f),
                number(args.phi0),
                args.skip,
                args.periods
            )
        };
        for (suffix, plane, body) in [("_x1v1", "x1, v1", true), ("_x2v2", "x2, v2", false)] {
            let p = fig.path(suffix);
            projection_plot(&p, &title(plane), &members, args.skip, body)?;
            plots.push(p);
        }
        let series = time_series(
            &spec.vehicle,
            &spec.excitation,
            args.y0[0],
            n,
            args.time_periods,
            1,
        );
        for (suffix, what, label, x2) in [
            ("_time_x1", "Body x1(t)", "x1 [m]", false),
            ("_time_x2", "Wheel x2(t)", "x2 [m]", true),
        ] {
            let p = fig.path(suffix);
            time_plot(
                &p,
                &format!(
                    "{what}, f = {} Hz, phi0 = {} m",
                    number(args.f),
                    number(args.phi0)
                ),
                label,
                series
                    .iter()
                    .map(|s| (s.0, if x2 { s.2 } else { s.1 }))
                    .collect(),
            )?;
            plots.push(p);
        }
    }
    let written = csv.finish()?;
    super::report_contact(
        out,
        &spec.vehicle,
        members
            .iter()
            .map(|m| (spec.excitation.f, m.contact_lost_fraction)),
    );
    for (i, m) in members.iter().enumerate() {
        let head = format!(
            "member {i}: {} periods, N = {}",
            args.periods, m.steps_per_period
        );
        if let MemberStatus::Diverged { period } = m.status {
            super::flag_members(1, 0);
            out.say(format!("{head}: diverged in period {period}"));
            continue;
        }
        match (m.summary.period, m.summary.transient) {
            (Some(p), Some(t)) => out.say(format!(
                "{head}: stroboscopic period {p}, transient {t} periods (to within {:e})",
                args.transient_tol
            )),
            _ => out.say(format!(
                "{head}: no period up to {} (quasi-periodic, chaotic or not settled)",
                args.p_max
            )),
        }
    }
    out.say(format!("wrote {}", written.display()));
    for p in plots {
        out.say(format!("wrote {}", p.display()));
    }
    Ok(())
}
