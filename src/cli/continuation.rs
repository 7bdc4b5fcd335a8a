//! `qcar continue`: pseudo-arclength continuation of a periodic orbit in f or in phi0,
//! with its stability and bifurcations.

use std::path::PathBuf;

use clap::Args;

use super::engine::provenance;
use super::flags::with_flags;
use super::study::{IcArgs, PlotArgs};
use super::{Console, VehicleArgs};
use crate::ensemble::Precision;
use crate::error::{QcarError, Result};
use crate::output::continuation::{
    branch_plot, read_sweep_points, with_doubled, write_attractors, write_branch, write_events,
};
use crate::output::prefixed;
use crate::studies::continuation::{
    AttractorSearch, Branch, BranchEnd, ContinuationSpec, Event, EventKind, FoundAttractor,
    Parameter, branch_label, continue_all,
};

/// Arguments of `qcar continue`.
#[derive(Debug, Args)]
pub struct ContinueArgs {
    /// Continue in f at these ground amplitudes, m (comma-separated: one branch each; with
    /// --f-min/--f-max) [default: 1].
    #[arg(
        long,
        value_parser = super::units::length,
        value_name = "M,M,...",
        value_delimiter = ',',
        allow_hyphen_values = true,
        conflicts_with_all = ["f", "phi0_min", "phi0_max"]
    )]
    pub phi0: Vec<f64>,
    /// Lowest frequency, Hz: the branch starts there, on the orbit settled from rest
    /// [default: the body mode / 1.79 to two digits, 0.3 Hz for the paper's vehicle].
    #[arg(long, value_parser = super::units::frequency, value_name = "HZ", conflicts_with = "f")]
    pub f_min: Option<f64>,
    /// Highest frequency, Hz [default: 2.54 times the wheel mode to two digits, 30 Hz for
    /// the paper's vehicle].
    #[arg(long, value_parser = super::units::frequency, value_name = "HZ", conflicts_with = "f")]
    pub f_max: Option<f64>,
    /// Continue in phi0 at this frequency, Hz (with --phi0-min/--phi0-max).
    #[arg(long, value_parser = super::units::frequency, value_name = "HZ")]
    pub f: Option<f64>,
    /// Smallest amplitude, m: the branch starts there.
    #[arg(long, value_parser = super::units::length, value_name = "M", default_value_t = 0.01, requires = "f")]
    pub phi0_min: f64,
    /// Largest amplitude, m.
    #[arg(long, value_parser = super::units::length, value_name = "M", default_value_t = 2.0, requires = "f")]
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
    /// Also continue the branch of every periodic attractor a multistart ensemble finds at
    /// these values of the continued parameter (Hz in f, m with --f), e.g. 13,24: each
    /// both ways from its orbit, unless it lies on a branch drawn already (detached
    /// branches and other periods included). Writes <prefix>_attractors.csv.
    #[arg(long, value_name = "P1,P2,...", value_delimiter = ',', num_args = 1..)]
    pub from_attractors: Option<Vec<f64>>,
    /// With --from-attractors: initial conditions per value [default: 16].
    #[arg(long, value_name = "K")]
    pub ics: Option<usize>,
    #[command(flatten)]
    pub ic: IcArgs,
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

pub(super) const FLAGS: [(&str, &str); 12] = [
    ("from_attractors", "--from-attractors"),
    ("ics", "--ics"),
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

/// The default amplitude of a continuation in f, m: where the case study's hysteresis
/// window is.
const DEFAULT_PHI0: f64 = 1.0;

/// One specification per amplitude of `--phi0` (one alone for a continuation in phi0).
fn specs_of(args: &ContinueArgs) -> Result<Vec<ContinuationSpec>> {
    if args.phi0.is_empty() || args.f.is_some() {
        return Ok(vec![spec_of(args, DEFAULT_PHI0)?]);
    }
    args.phi0.iter().map(|&phi0| spec_of(args, phi0)).collect()
}

/// The specification at amplitude `phi0` (a continuation in f), or in phi0 at `--f`.
fn spec_of(args: &ContinueArgs, phi0: f64) -> Result<ContinuationSpec> {
    let vehicle = args.vehicle.resolve()?;
    let (parameter, range) = match args.f {
        Some(f) => (Parameter::Amplitude { f }, (args.phi0_min, args.phi0_max)),
        None => (
            Parameter::Frequency { phi0 },
            super::scan_range(&vehicle, args.f_min, args.f_max)?,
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
        vehicle,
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
        follow_beyond: crate::studies::continuation::FOLLOW_BEYOND,
    };
    spec.validate()?;
    Ok(spec)
}

/// Initial conditions per value of `--from-attractors` unless `--ics` gives them.
const DEFAULT_ICS: usize = 16;

/// The multistart search of `--from-attractors`, checked; `None` without it.
fn search_of(args: &ContinueArgs) -> Result<Option<AttractorSearch>> {
    let used = args.from_attractors.is_some();
    let why = "no ensemble runs without it";
    super::refuse_unused("--ics", args.ics, used, "--from-attractors", why)?;
    let (ic_mode, ic_box) = args.ic.resolve(used, "--from-attractors", why)?;
    let Some(at) = &args.from_attractors else {
        return Ok(None);
    };
    let ics = args.ics.unwrap_or(DEFAULT_ICS);
    if ics == 0 {
        return Err(QcarError::invalid("--ics", 0, ">= 1"));
    }
    let mapper = crate::studies::AttractorMapper::default();
    mapper.validate()?;
    Ok(Some(AttractorSearch {
        at: at.clone(),
        ics,
        ic_mode,
        ic_box,
        mapper,
    }))
}

/// Prints the attractors found and the branch each lies on (numbered as printed); returns
/// how many periodic ones have none.
fn say_attractors(out: &Console, found: &[FoundAttractor], p: &Parameter, ids: &[usize]) -> u64 {
    let (name, unit) = match p {
        Parameter::Frequency { .. } => ("f", "Hz"),
        Parameter::Amplitude { .. } => ("phi0", "m"),
    };
    let mut unknown = 0;
    for a in found {
        let what = match a.kind.period() {
            Some(k) => format!("period {k}"),
            None => a.kind.label().to_string(),
        };
        let on = match (a.branch, &a.note) {
            (Some(b), _) => format!("on branch {}", ids.get(b).copied().unwrap_or(b)),
            (None, Some(note)) => {
                if a.kind.period().is_some() {
                    unknown += 1;
                }
                format!("no branch: {note}")
            }
            (None, None) => "no branch".into(),
        };
        out.say(format!(
            "attractor {} at {name} = {} {unit}: {what}, amp x1 {:.4e} m, x2 {:.4e} m, from {} starts; {on}",
            a.label,
            to_12_digits(a.at),
            a.amplitudes[0],
            a.amplitudes[1],
            a.count
        ));
    }
    unknown
}

/// `x` rounded to 12 significant digits, as the shortest text of that value: the ends of
/// a branch continued in the log of the parameter come back as 30.000000000000004.
fn to_12_digits(x: f64) -> String {
    super::to_digits(x, 12)
}

/// `x` rounded to 6 significant digits (see [`to_digits`]): where a branch was followed
/// to, an end no user typed.
fn to_6_digits(x: f64) -> String {
    super::to_digits(x, 6)
}

/// The error of a located event, in words.
fn error_text(e: &Event, unit: &str) -> String {
    match (e.error_estimate(), e.refinement.as_slice()) {
        (Some(err), [.., (n, _)]) => format!(
            "error <= {err:.1e} {unit} (its move from {} to {n} steps per period)",
            n / 2
        ),
        _ => "error unknown (no finer count of steps per period found it again)".into(),
    }
}

/// Prints branch `id`, its events and why it ends; returns how many of its results are
/// unknown (events whose error is unknown, a range with no fold that the branch did not
/// leave, or whose fold lies beyond it).
pub(crate) fn say_branch(out: &Console, id: usize, b: &Branch) -> u64 {
    let p = &b.spec.parameter;
    let (name, unit) = match p {
        Parameter::Frequency { .. } => ("f", "Hz"),
        Parameter::Amplitude { .. } => ("phi0", "m"),
    };
    let (low_flag, high_flag) = match p {
        Parameter::Frequency { .. } => ("--f-min", "--f-max"),
        Parameter::Amplitude { .. } => ("--phi0-min", "--phi0-max"),
    };
    let stable = b.points.iter().filter(|q| q.is_stable()).count();
    let last = b.points.last().map_or(f64::NAN, |q| p.value(&q.excitation));
    let followed = if b.reached.0 < b.spec.range.0 || b.reached.1 > b.spec.range.1 {
        format!(
            ", followed over {} .. {} {unit}",
            to_6_digits(b.reached.0),
            to_6_digits(b.reached.1)
        )
    } else {
        String::new()
    };
    let end_text = |end: BranchEnd| match end {
        BranchEnd::LeftRange => "it leaves the range",
        BranchEnd::MaxPoints => "after --max-points",
        BranchEnd::Stalled => "the corrector stalled",
        BranchEnd::Closed => "it closed on itself (an isola)",
        BranchEnd::LostStability => "it lost stability",
    };
    // A branch continued both ways from an attractor: its extent, and both its ends.
    let (extent, end) = match b.start {
        None => (
            format!(
                "from {name} = {} to {} {unit}",
                to_12_digits(p.value(&b.points[0].excitation)),
                to_12_digits(last)
            ),
            end_text(b.end).to_string(),
        ),
        Some(start) => {
            let inside = b
                .points
                .iter()
                .map(|q| p.value(&q.excitation))
                .filter(|&v| b.spec.in_range(v));
            let lo = inside.clone().fold(f64::INFINITY, f64::min);
            let hi = inside.fold(f64::NEG_INFINITY, f64::max);
            let end = match (start, b.end) {
                (BranchEnd::Closed, _) => end_text(BranchEnd::Closed).to_string(),
                (s, e) if s == e => format!("{} at both ends", end_text(e)),
                (s, e) => format!("{} at one end, {} at the other", end_text(s), end_text(e)),
            };
            (
                format!(
                    "over {name} = {} .. {} {unit} (through an attractor)",
                    to_6_digits(lo),
                    to_6_digits(hi)
                ),
                end,
            )
        }
    };
    out.say(format!(
        "branch {id}, period {}: {} orbits ({stable} stable) {extent}{followed}; ends: {end}",
        b.points[0].period,
        b.points.len(),
    ));
    let mut unknown = 0;
    let on = b
        .events
        .iter()
        .map(|e| (e, b.spec.in_range(e.value()), false));
    let off = b.beyond.iter().map(|e| (e, false, true));
    for (e, inside, beyond) in on.chain(off) {
        let a = e.point.amplitudes();
        let where_ = match (inside, beyond) {
            (true, _) => "",
            (false, false) => " (outside the range, where the branch turns back into it)",
            (false, true) => " (beyond the range, where the branch goes on)",
        };
        if inside && !e.refined() && e.error_estimate().is_none() {
            unknown += 1;
        }
        out.say(format!(
            "{} at f = {:.9} Hz, phi0 = {:.9} m (amp x1 {:.4e} m, x2 {:.4e} m){where_}; {}",
            e.kind.label(),
            e.point.excitation.f,
            e.point.excitation.phi0,
            a[0],
            a[1],
            error_text(e, unit)
        ));
    }
    let folds_inside = b
        .events
        .iter()
        .any(|e| e.kind == EventKind::Fold && b.spec.in_range(e.value()));
    if !folds_inside {
        let (lo, hi) = b.spec.range;
        let range = format!(
            "{name} = {} .. {} {unit}",
            to_12_digits(lo),
            to_12_digits(hi)
        );
        let next = b
            .events
            .iter()
            .chain(&b.beyond)
            .find(|e| e.kind == EventKind::Fold);
        let end_state = match b.points.last() {
            Some(q) if q.is_stable() => "still stable",
            _ => "unstable",
        };
        let why = match (next, b.end) {
            (Some(e), _) => {
                unknown += 1;
                let up = e.value() > hi;
                format!(
                    "its fold lies beyond, at {name} = {:.6} {unit}: try {} {}",
                    e.value(),
                    if up { high_flag } else { low_flag },
                    super::two_digits(if up { e.value() * 1.2 } else { e.value() / 1.2 }, up)
                )
            }
            (None, BranchEnd::MaxPoints) => {
                unknown += 1;
                format!(
                    "it ends {end_state} at {name} = {} {unit} after {} points: try --max-points {}",
                    to_12_digits(last),
                    b.points.len(),
                    2 * b.spec.max_points
                )
            }
            (None, BranchEnd::Stalled) => {
                unknown += 1;
                format!(
                    "it stalls {end_state} at {name} = {} {unit}: try more --steps-per-period (this ran at {})",
                    to_12_digits(last),
                    b.points.last().map_or(0, |q| q.steps_per_period)
                )
            }
            (None, BranchEnd::LeftRange) => format!(
                "the branch is single-valued there and leaves it {end_state}, with no fold within {}x the range",
                to_12_digits(b.spec.follow_beyond)
            ),
            (None, BranchEnd::Closed) => "the branch is a closed curve without a fold".into(),
            (None, BranchEnd::LostStability) => "it lost stability first".into(),
        };
        out.say(format!("no fold in {range}: {why}"));
    }
    unknown
}

/// The continuation the flags describe, checked: one spec per amplitude, and the
/// multistart search of `--from-attractors` (`None` without it).
pub(crate) fn checked(
    args: &ContinueArgs,
) -> Result<(Vec<ContinuationSpec>, Option<AttractorSearch>)> {
    let specs = with_flags(&FLAGS, || specs_of(args))?;
    let search = with_flags(&FLAGS, || search_of(args))?;
    Ok((specs, search))
}

/// Runs `qcar continue`.
pub fn continuation(args: &ContinueArgs, out: &Console) -> Result<()> {
    let (specs, search) = checked(args)?;
    let figures = with_flags(&FLAGS, || args.plot.figures(&args.out, "continue"))?;
    let over = match &args.over {
        Some(path) => read_sweep_points(path).map_err(super::input_flag("--over"))?,
        None => Vec::new(),
    };
    super::check_prefix("--out", &args.out)?;
    let branch_path = prefixed(&args.out, "continue", "_branch.csv");
    let events_path = prefixed(&args.out, "continue", "_events.csv");
    let attractors_path = prefixed(&args.out, "continue", "_attractors.csv");
    super::check_outputs(
        [
            ("--out", branch_path.clone()),
            ("--out", events_path.clone()),
        ]
        .into_iter()
        .chain(search.is_some().then(|| ("--out", attractors_path.clone())))
        .chain(super::plot_outputs(
            figures.as_ref(),
            args.plot.origin(),
            &[""],
        )),
    )?;
    let start = std::time::Instant::now();
    // One bar for the run; with several amplitudes each phase names its branch. The
    // multistart runs on the CPU engine: a few hundred members at most.
    let bar = super::engine::StudyBar::new(out, 0);
    let cpu = crate::backend::CpuBackend::new(None);
    let (continued, found) = with_flags(&FLAGS, || {
        continue_all(&cpu, &specs, search.as_ref(), |i| {
            super::progress::ChunkProgress {
                bar: &bar,
                label: branch_label(i, specs.len()),
            }
        })
    })?;
    bar.finish();
    let seconds = start.elapsed().as_secs_f64();
    // Every branch, each followed by the period-doubled branch switched onto; `ids[i]`
    // is the printed number of `continued[i]`.
    let mut branches: Vec<&Branch> = Vec::new();
    let mut ids = Vec::with_capacity(continued.len());
    for b in &continued {
        ids.push(branches.len());
        branches.extend(with_doubled(b));
    }
    let mut unknown: u64 = branches
        .iter()
        .enumerate()
        .map(|(id, b)| say_branch(out, id, b))
        .sum();
    if args.switch && continued.iter().all(|b| b.doubled.is_none()) {
        out.say("no period doubling to switch at");
    }
    let spec = &specs[0];
    unknown += say_attractors(out, &found, &spec.parameter, &ids);
    super::flag_unexplained(unknown);
    super::report_contact(
        out,
        &spec.vehicle,
        branches.iter().flat_map(|b| {
            b.points
                .iter()
                .map(|p| (p.excitation.f, p.contact_lost_fraction))
        }),
    );
    out.say(format!("continued in {seconds:.2} s"));
    let meta = provenance(Some(&spec.vehicle), None, Some(Precision::F64), None);
    let b = write_branch(&branch_path, &branches, &meta)?;
    let e = write_events(&events_path, &branches, &meta)?;
    out.say(format!("wrote {}", b.display()));
    out.say(format!("wrote {}", e.display()));
    if search.is_some() {
        let a = write_attractors(&attractors_path, &found, &spec.parameter, &meta)?;
        out.say(format!("wrote {}", a.display()));
    }
    if let Some(fig) = figures {
        let p = fig.path("");
        branch_plot(&p, &branches, &over)?;
        out.say(format!("wrote {}", p.display()));
    }
    Ok(())
}
