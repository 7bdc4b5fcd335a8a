//! `qcar continue`: pseudo-arclength continuation of a periodic orbit in f or in phi0,
//! with its stability and bifurcations.

use std::path::PathBuf;

use clap::Args;

use super::engine::provenance;
use super::flags::with_flags;
use super::study::PlotArgs;
use super::{Console, VehicleArgs};
use crate::ensemble::Precision;
use crate::error::{QcarError, Result};
use crate::output::continuation::{branch_plot, read_sweep_points, write_branch, write_events};
use crate::output::prefixed;
use crate::studies::continuation::{Branch, ContinuationSpec, Parameter, continue_branch};

/// Arguments of `qcar continue`.
#[derive(Debug, Args)]
pub struct ContinueArgs {
    /// Continue in f at this ground amplitude, m (the default; with --f-min/--f-max).
    #[arg(long, value_name = "M", conflicts_with_all = ["f", "phi0_min", "phi0_max"])]
    pub phi0: Option<f64>,
    /// Lowest frequency, Hz: the branch starts there, on the orbit settled from rest.
    #[arg(long, value_name = "HZ", default_value_t = 0.3, conflicts_with = "f")]
    pub f_min: f64,
    /// Highest frequency, Hz.
    #[arg(long, value_name = "HZ", default_value_t = 30.0, conflicts_with = "f")]
    pub f_max: f64,
    /// Continue in phi0 at this frequency, Hz (with --phi0-min/--phi0-max).
    #[arg(long, value_name = "HZ")]
    pub f: Option<f64>,
    /// Smallest amplitude, m: the branch starts there.
    #[arg(long, value_name = "M", default_value_t = 0.01, requires = "f")]
    pub phi0_min: f64,
    /// Largest amplitude, m.
    #[arg(long, value_name = "M", default_value_t = 2.0, requires = "f")]
    pub phi0_max: f64,
    /// Period of the orbit, in forcing periods.
    #[arg(long, value_name = "K", default_value_t = 1)]
    pub period: usize,
    /// Where Newton's method looks for the first orbit, x1,v1,x2,v2 (m, m/s); default: the
    /// state settled from rest (pick another branch with a state of its basin).
    #[arg(long, value_name = "X1,V1,X2,V2", value_parser = super::parse_state, allow_hyphen_values = true)]
    pub y0: Option<crate::model::State>,
    /// RK4 steps per forcing period (default: from the orbits' tangent stiffness).
    #[arg(long, value_name = "N")]
    pub steps_per_period: Option<u64>,
    /// Most points on the branch.
    #[arg(long, value_name = "P", default_value_t = 5000)]
    pub max_points: usize,
    /// At the first period doubling, also continue the period-doubled branch.
    #[arg(long)]
    pub switch: bool,
    /// Plot the branch over the points of this sweep CSV (from `qcar sweep`; a branch in
    /// f only).
    #[arg(long, value_name = "SWEEP.csv", conflicts_with_all = ["no_plot", "f"])]
    pub over: Option<PathBuf>,
    /// Output prefix (several files; `DIR/` puts them in DIR under the command's name):
    /// <prefix>_branch.csv, <prefix>_events.csv and the plot <prefix>.png.
    #[arg(long, value_name = "PREFIX", default_value = "continue")]
    pub out: PathBuf,
    #[command(flatten)]
    pub plot: PlotArgs,
    #[command(flatten)]
    pub vehicle: VehicleArgs,
}

const FLAGS: [(&str, &str); 10] = [
    ("y0", "--y0"),
    ("f_min", "--f-min"),
    ("f_max", "--f-max"),
    ("phi0_min", "--phi0-min"),
    ("phi0_max", "--phi0-max"),
    ("phi0", "--phi0"),
    ("f", "--f"),
    ("period", "--period"),
    ("max_points", "--max-points"),
    ("steps_per_period", "--steps-per-period"),
];

fn spec_of(args: &ContinueArgs) -> Result<ContinuationSpec> {
    let (parameter, range) = match args.f {
        Some(f) => (Parameter::Amplitude { f }, (args.phi0_min, args.phi0_max)),
        None => (
            Parameter::Frequency {
                phi0: args.phi0.unwrap_or(1.0),
            },
            (args.f_min, args.f_max),
        ),
    };
    // The names say which end the branch starts from.
    let (low, high) = match args.f {
        Some(_) => ("phi0_min", "phi0_max"),
        None => ("f_min", "f_max"),
    };
    if range.1.partial_cmp(&range.0) != Some(std::cmp::Ordering::Greater) {
        return Err(QcarError::invalid(
            high,
            range.1,
            format!("> {low} = {}", range.0),
        ));
    }
    let spec = ContinuationSpec {
        vehicle: args.vehicle.resolve()?,
        parameter,
        range,
        period: args.period,
        start: args.y0,
        steps_per_period: args
            .steps_per_period
            .map(|n| crate::integrate::checked_steps_per_period("steps_per_period", n))
            .transpose()?,
        max_points: args.max_points,
        switch_at_period_doubling: args.switch,
    };
    spec.validate()?;
    Ok(spec)
}

/// `x` rounded to 12 significant digits, as the shortest text of that value: the ends of
/// a branch continued in the log of the parameter come back as 30.000000000000004.
fn to_12_digits(x: f64) -> String {
    let rounded: f64 = format!("{x:.11e}").parse().unwrap_or(x);
    crate::error::number(rounded)
}

fn say_branch(out: &Console, b: &Branch) {
    let p = &b.spec.parameter;
    let stable = b.points.iter().filter(|q| q.is_stable()).count();
    out.say(format!(
        "period-{} branch: {} orbits ({stable} stable) from {} = {} to {}",
        b.points[0].period,
        b.points.len(),
        p.name(),
        to_12_digits(p.value(&b.points[0].excitation)),
        to_12_digits(b.points.last().map_or(f64::NAN, |q| p.value(&q.excitation)))
    ));
    for e in &b.events {
        let a = e.point.amplitudes();
        out.say(format!(
            "{} at f = {:.9} Hz, phi0 = {:.9} m (amp x1 {:.4e} m, x2 {:.4e} m); with twice the steps: {}",
            e.kind.label(),
            e.point.excitation.f,
            e.point.excitation.phi0,
            a[0],
            a[1],
            e.relative_change_at_double_steps(p)
                .map_or("did not converge".into(), |c| format!("moves by {c:.1e}"))
        ));
    }
}

/// The branch and the period-doubled branches it switched onto.
fn branches_of(branch: &Branch) -> impl Iterator<Item = &Branch> {
    std::iter::successors(Some(branch), |b| b.doubled.as_deref())
}

/// Runs `qcar continue`.
pub fn continuation(args: &ContinueArgs, out: &Console) -> Result<()> {
    let spec = with_flags(&FLAGS, || spec_of(args))?;
    let figures = with_flags(&FLAGS, || args.plot.figures(&args.out, "continue"))?;
    let over = match &args.over {
        Some(path) => read_sweep_points(path).map_err(super::input_flag("--over"))?,
        None => Vec::new(),
    };
    super::not_stdout("--out", &args.out)?;
    let branch_path = prefixed(&args.out, "continue", "_branch.csv");
    let events_path = prefixed(&args.out, "continue", "_events.csv");
    super::check_outputs(
        [
            ("--out", branch_path.clone()),
            ("--out", events_path.clone()),
        ]
        .into_iter()
        .chain(super::plot_outputs(
            figures.as_ref(),
            args.plot.origin(),
            &[""],
        )),
    )?;
    let start = std::time::Instant::now();
    let branch = with_flags(&FLAGS, || continue_branch(&spec))?;
    let seconds = start.elapsed().as_secs_f64();
    say_branch(out, &branch);
    if let Some(d) = &branch.doubled {
        say_branch(out, d);
    } else if args.switch {
        out.say("no period doubling to switch at");
    }
    super::report_contact(
        out,
        &spec.vehicle,
        branches_of(&branch).flat_map(|b| {
            b.points
                .iter()
                .map(|p| (p.excitation.f, p.contact_lost_fraction))
        }),
    );
    out.say(format!("continued in {seconds:.2} s"));
    let meta = provenance(Some(&spec.vehicle), None, Some(Precision::F64), None);
    let b = write_branch(&branch_path, &branch, &meta)?;
    let e = write_events(&events_path, &branch, &meta)?;
    out.say(format!("wrote {}", b.display()));
    out.say(format!("wrote {}", e.display()));
    if let Some(fig) = figures {
        let p = fig.path("");
        branch_plot(&p, &branch, &over)?;
        out.say(format!("wrote {}", p.display()));
    }
    Ok(())
}
