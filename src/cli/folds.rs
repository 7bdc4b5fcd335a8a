//! `qcar folds`: the fold curves of the period-1 response in the (f, phi0) plane, traced
//! from the folds of the branch at the largest amplitude, and their cusps.

use std::path::PathBuf;

use clap::Args;

use super::engine::provenance;
use super::flags::with_flags;
use super::study::PlotArgs;
use super::{Console, VehicleArgs};
use crate::ensemble::Precision;
use crate::error::{Result, number};
use crate::output::folds::{folds_plot, write_curves, write_cusps};
use crate::output::prefixed;
use crate::studies::continuation::EventKind;
use crate::studies::folds::{
    CurveEnd, FoldCurve, FoldSpec, Folds, PROBE_FACTOR, amplitude_with_folds, fold_curves_watched,
};

/// Arguments of `qcar folds`.
#[derive(Debug, Args)]
pub struct FoldsArgs {
    /// Lowest frequency, Hz: the starting branch begins there, on the orbit settled from
    /// rest [default: the body mode / 1.79 to two digits, 0.3 Hz for the paper's vehicle].
    #[arg(long, value_parser = super::units::frequency, value_name = "HZ")]
    pub f_min: Option<f64>,
    /// Highest frequency, Hz [default: 5.59 times the body mode to two digits, 3 Hz for the
    /// paper's vehicle].
    #[arg(long, value_parser = super::units::frequency, value_name = "HZ")]
    pub f_max: Option<f64>,
    /// Smallest amplitude, m: the curves stop below it.
    #[arg(long, value_parser = super::units::length, value_name = "M", default_value_t = 0.05)]
    pub phi0_min: f64,
    /// Largest amplitude, m: the curves start from the folds of the branch there.
    #[arg(long, value_parser = super::units::length, value_name = "M", default_value_t = 1.0)]
    pub phi0_max: f64,
    /// Most points per curve.
    #[arg(long, value_name = "P", default_value_t = 5000)]
    pub max_points: usize,
    /// Output prefix (several files; `DIR/` puts them in DIR under the command's name):
    /// <prefix>_curves.csv, <prefix>_cusps.csv and the plot <prefix>.png.
    #[arg(long, value_name = "PREFIX", default_value = "folds")]
    pub out: PathBuf,
    #[command(flatten)]
    pub plot: PlotArgs,
    #[command(flatten)]
    pub vehicle: VehicleArgs,
}

pub(super) const FLAGS: [(&str, &str); 5] = [
    ("f_min", "--f-min"),
    ("f_max", "--f-max"),
    ("phi0_min", "--phi0-min"),
    ("phi0_max", "--phi0-max"),
    ("max_points", "--max-points"),
];

/// The fold search the flags describe, checked.
pub(crate) fn checked(args: &FoldsArgs) -> Result<FoldSpec> {
    with_flags(&FLAGS, || {
        let vehicle = args.vehicle.resolve()?;
        let body = |factor| super::mode_frequency(&vehicle, super::ModeOf::Body, factor);
        let spec = FoldSpec {
            vehicle,
            f_range: (
                match args.f_min {
                    Some(f) => f,
                    None => body(super::LOW_OVER_BODY)?,
                },
                match args.f_max {
                    Some(f) => f,
                    None => body(super::FOLDS_HIGH_OVER_BODY)?,
                },
            ),
            phi0_range: (args.phi0_min, args.phi0_max),
            max_points: args.max_points,
        };
        spec.validate()?;
        Ok(spec)
    })
}

/// Runs `qcar folds`.
pub fn folds(args: &FoldsArgs, out: &Console) -> Result<()> {
    let spec = checked(args)?;
    let figures = with_flags(&FLAGS, || args.plot.figures(&args.out, "folds"))?;
    super::check_prefix("--out", &args.out)?;
    let curves_path = prefixed(&args.out, "folds", "_curves.csv");
    let cusps_path = prefixed(&args.out, "folds", "_cusps.csv");
    super::check_outputs(
        [
            ("--out", curves_path.clone()),
            ("--out", cusps_path.clone()),
        ]
        .into_iter()
        .chain(super::plot_outputs(
            figures.as_ref(),
            args.plot.origin(),
            &[""],
        )),
    )?;
    let start = std::time::Instant::now();
    let bar = super::engine::StudyBar::new(out, 0);
    let folds = with_flags(&FLAGS, || fold_curves_watched(&spec, &bar));
    bar.finish();
    let folds = folds?;
    let seconds = start.elapsed().as_secs_f64();
    let at_top = folds
        .start
        .events
        .iter()
        .filter(|e| e.kind == EventKind::Fold && folds.start.spec.in_range(e.value()))
        .count();
    out.say(format!(
        "{at_top} folds on the branch at phi0 = {} m from {} to {} Hz",
        number(spec.phi0_range.1),
        number(spec.f_range.0),
        number(spec.f_range.1)
    ));
    if at_top == 0 {
        say_why_no_fold(out, &spec, &folds)?;
        super::flag_unexplained(1);
    }
    super::flag_stalled_curves(
        (folds
            .curves
            .iter()
            .filter(|c| c.end == CurveEnd::Stalled)
            .count()
            + folds.untraced.len()) as u64,
    );
    for (fold, why) in &folds.untraced {
        out.say(format!(
            "the fold at f = {:.6} Hz, phi0 = {} m: its curve stalled at its first point ({why})",
            fold.excitation.f,
            number(fold.excitation.phi0)
        ));
    }
    for (c, curve) in folds.curves.iter().enumerate() {
        let (first, last) = (&curve.points[0], &curve.points[curve.points.len() - 1]);
        out.say(format!(
            "fold curve {c}: {} points from (f = {:.6} Hz, phi0 = {:.6} m) to (f = {:.6} Hz, phi0 = {:.6} m); {}",
            curve.points.len(),
            first.excitation.f,
            first.excitation.phi0,
            last.excitation.f,
            last.excitation.phi0,
            match curve.end {
                CurveEnd::MaxPoints => "stopped at --max-points".to_string(),
                CurveEnd::Stalled => {
                    // Which degenerate point: a second multiplier near 1 is a 1:1 resonance.
                    let mut near: Vec<f64> = last.multipliers.iter().map(|m| (m - 1.0).norm()).collect();
                    near.sort_by(f64::total_cmp);
                    format!(
                        "{}; there |mu - 1| = {:.1e} and {:.1e} for the two multipliers nearest 1",
                        CurveEnd::Stalled.describe(),
                        near[0],
                        near[1]
                    )
                }
                CurveEnd::LeftRange => left_range_text(&spec, curve),

            }
        ));
        for cusp in &curve.cusps {
            out.say(format!(
                "  cusp at f = {:.9} Hz, phi0 = {:.9} m: no hysteresis below this amplitude here",
                cusp.excitation.f, cusp.excitation.phi0
            ));
        }
    }
    out.say(format!("traced in {seconds:.2} s"));
    let meta = provenance(Some(&spec.vehicle), None, Some(Precision::F64), None);
    let c = write_curves(&curves_path, &folds, &meta)?;
    let k = write_cusps(&cusps_path, &folds, &meta)?;
    out.say(format!("wrote {}", c.display()));
    out.say(format!("wrote {}", k.display()));
    if let Some(fig) = figures {
        let p = fig.path("");
        folds_plot(&p, &folds)?;
        out.say(format!("wrote {}", p.display()));
    }
    Ok(())
}

/// Where the branch at the largest amplitude goes when it has no fold in the range, and
/// what to try, with the numbers.
fn say_why_no_fold(out: &Console, spec: &FoldSpec, folds: &Folds) -> Result<()> {
    let branch = &folds.start;
    let (f_min, f_max) = spec.f_range;
    let state = match branch
        .points
        .iter()
        .rev()
        .find(|p| branch.spec.in_range(p.excitation.f))
    {
        Some(p) if p.is_stable() => "still stable",
        _ => "unstable",
    };
    let beyond = branch
        .events
        .iter()
        .chain(&branch.beyond)
        .find(|e| e.kind == EventKind::Fold);
    out.say(match beyond {
        Some(e) => {
            let (flag, to) = if e.value() > f_max {
                ("--f-max", e.value() * 1.2)
            } else {
                ("--f-min", e.value() / 1.2)
            };
            format!(
                "the branch from rest at phi0 = {} m is {state} at the edge of the range; its fold lies beyond, at f = {:.6} Hz: try {flag} {}",
                number(spec.phi0_range.1),
                e.value(),
                super::two_digits(to, flag == "--f-max")
            )
        }
        None => format!(
            "the branch from rest at phi0 = {} m is single-valued from {} to {} Hz and {state} at --f-max, with no fold within {}x the range",
            number(spec.phi0_range.1),
            number(f_min),
            number(f_max),
            number(branch.spec.follow_beyond)
        ),
    });
    out.say(match amplitude_with_folds(spec)? {
        Some((phi0, n)) => format!(
            "at phi0 = {} m its branch has {n} fold(s) in the range: try --phi0-max {}",
            super::two_digits(phi0, false),
            super::two_digits(phi0, false)
        ),
        None => format!(
            "no amplitude from {} m down to --phi0-min = {} m (in steps of x{}) gives a fold in the range: the hysteresis, if any, lies outside it",
            number(spec.phi0_range.1),
            number(spec.phi0_range.0),
            number(PROBE_FACTOR)
        ),
    });
    Ok(())
}

/// Which edge of the range a fold curve leaves through, and what to try.
fn left_range_text(spec: &FoldSpec, curve: &FoldCurve) -> String {
    let Some(last) = curve.points.last() else {
        return CurveEnd::LeftRange.describe().to_string();
    };
    let near = |a: f64, b: f64| (a / b - 1.0).abs() <= 1e-6;
    let (f, phi0) = (last.excitation.f, last.excitation.phi0);
    let (f_min, f_max) = spec.f_range;
    let (phi0_min, phi0_max) = spec.phi0_range;
    if near(phi0, phi0_min) && curve.cusps.is_empty() {
        format!(
            "leaves the range at --phi0-min = {} m without a cusp: its cusp lies lower; try --phi0-min {}",
            number(phi0_min),
            super::two_digits(phi0_min / 2.0, false)
        )
    } else if near(f, f_max) {
        format!(
            "leaves the range at --f-max = {} Hz; try --f-max {} to follow it",
            number(f_max),
            super::two_digits(f_max * 2.0, true)
        )
    } else if near(f, f_min) {
        format!(
            "leaves the range at --f-min = {} Hz; try --f-min {} to follow it",
            number(f_min),
            super::two_digits(f_min / 2.0, false)
        )
    } else if near(phi0, phi0_max) {
        format!("ends at --phi0-max = {} m", number(phi0_max))
    } else {
        CurveEnd::LeftRange.describe().to_string()
    }
}
