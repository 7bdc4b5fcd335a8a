//! `qcar sweep`: transmission functions with jumps and hysteresis.

use std::path::PathBuf;

use clap::{Args, ValueEnum};

use super::engine::{EngineArgs, StudyBar, provenance};
use super::flags::with_flags;
use super::study::{IcArgs, PlotArgs, SteadyArgs, prefix_of};
use super::{Console, Scale, VehicleArgs};
use crate::ensemble::axis;
use crate::error::{Result, number};
use crate::output::prefixed;
use crate::output::sweep::{jumps_csv, sweep_csv, sweep_plot};
use crate::studies::explain::{
    BranchEndEvent, ExplainedJump, Explanation, explain_jumps, jump_branches,
};
use crate::studies::sweep::{
    Direction, Jump, SweepPart, SweepResult, SweepSpec, assemble_sweep, chunk_amplitudes,
    members_per_amplitude, run_sweep_parts,
};

/// `--direction` values.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum DirectionArg {
    /// Up from the lowest frequency.
    Up,
    /// Down from the highest frequency.
    Down,
    /// Both.
    Both,
}

/// Arguments of `qcar sweep`.
#[derive(Debug, Args)]
pub struct SweepArgs {
    /// Lowest frequency, Hz [default: the body mode / 1.79 to two digits, 0.3 Hz for the
    /// paper's vehicle].
    #[arg(long, value_parser = super::units::frequency, value_name = "HZ")]
    pub f_min: Option<f64>,
    /// Highest frequency, Hz [default: 2.54 times the wheel mode to two digits, 30 Hz for
    /// the paper's vehicle].
    #[arg(long, value_parser = super::units::frequency, value_name = "HZ")]
    pub f_max: Option<f64>,
    /// Number of frequencies.
    #[arg(long, value_name = "COUNT", default_value_t = 150, alias = "n")]
    pub nf: usize,
    /// Spacing of the frequencies.
    #[arg(long, value_enum, default_value_t = Scale::Log)]
    pub f_scale: Scale,
    /// Old spelling of --f-scale log.
    #[arg(long, hide = true, conflicts_with = "linear")]
    pub log: bool,
    /// Old spelling of --f-scale linear.
    #[arg(long, hide = true)]
    pub linear: bool,
    /// Ground amplitudes, m (comma-separated: every amplitude is swept).
    #[arg(
        value_parser = super::units::length,
        long,
        value_name = "M,M,...",
        value_delimiter = ',',
        default_value = "0.05",
        allow_hyphen_values = true
    )]
    pub phi0: Vec<f64>,
    /// Continuation direction.
    #[arg(long, value_enum, default_value_t = DirectionArg::Both)]
    pub direction: DirectionArg,
    /// Also run K initial conditions at every frequency and report every attractor found.
    #[arg(long, value_name = "K", default_value_t = 0, alias = "multistart")]
    pub ics: usize,
    /// Output prefix (several files; `DIR/` puts them in DIR under the command's name):
    /// <prefix>.csv (one row per steady state) and <prefix>_jumps.csv; a trailing .csv is dropped.
    #[arg(long, value_name = "PREFIX", default_value = "sweep")]
    pub out: PathBuf,
    /// Also continue the branches the jumps leave and land on, each through its own orbit
    /// over the swept range at its amplitude (as `continue --from-attractors`): writes
    /// <prefix>_branch.csv and <prefix>_events.csv and names each jump's two branches.
    #[arg(long)]
    pub explain: bool,
    /// Old way to name the jumps CSV (default: <prefix>_jumps.csv).
    #[arg(long, value_name = "FILE.csv", hide = true)]
    pub jumps_out: Option<PathBuf>,
    #[command(flatten)]
    pub plot: PlotArgs,
    #[command(flatten)]
    pub ic: IcArgs,
    #[command(flatten)]
    pub steady: SteadyArgs,
    #[command(flatten)]
    pub engine: EngineArgs,
    #[command(flatten)]
    pub checkpoints: super::resume::ResumeArgs,
    #[command(flatten)]
    pub vehicle: VehicleArgs,
}

pub(super) const FLAGS: [(&str, &str); 8] = [
    ("ics", "--ics"),
    ("f_min", "--f-min"),
    ("f_max", "--f-max"),
    ("f", "--f-min"),
    ("nf", "--nf"),
    ("phi0", "--phi0"),
    ("direction", "--direction"),
    ("member.f", "--f-min"),
];

/// The sweep the flags (or a sidecar's `recorded` settings) describe, checked, and within
/// the memory: everything before any file or engine is touched.
pub(crate) fn checked(
    args: &SweepArgs,
    recorded: Option<SweepSpec>,
    out: &Console,
) -> Result<SweepSpec> {
    let spec = with_flags(&FLAGS, || {
        let vehicle = args.vehicle.resolve()?;
        let scale = args.f_scale.resolve(args.log, args.linear);
        let (f_min, f_max) = super::scan_range(&vehicle, args.f_min, args.f_max)?;
        let frequencies = axis("f", "nf", f_min, f_max, args.nf, scale.is_log())?;
        let (ic_mode, ic_box) = args.ic.resolve(
            args.ics > 0,
            "--ics K > 0",
            "without it the sweep starts from its branch alone",
        )?;
        let spec = SweepSpec {
            vehicle,
            frequencies,
            amplitudes: args.phi0.clone(),
            directions: match args.direction {
                DirectionArg::Up => vec![Direction::Up],
                DirectionArg::Down => vec![Direction::Down],
                DirectionArg::Both => vec![Direction::Up, Direction::Down],
            },
            multistart: args.ics,
            ic_mode,
            ic_box,
            mapper: args.steady.mapper(args.engine.precision())?,
        };
        spec.validate()?;
        args.engine.validate()?;
        args.checkpoints.validate()?;
        super::rerun::recorded_or(spec, recorded, SweepSpec::validate)
    })?;
    // One amplitude's ensemble at a time at the least.
    let per_amplitude = members_per_amplitude(&spec);
    let per_member = spec.mapper.converge.host_bytes_per_member();
    out.check_memory(
        (per_amplitude as u64).saturating_mul(per_member),
        format!(
            "{per_amplitude} members per amplitude x {}",
            crate::error::bytes(per_member)
        ),
    )?;
    Ok(spec)
}

/// Runs `qcar sweep`; with the settings a sidecar `recorded` (`qcar rerun`) instead of the
/// flags' own.
pub fn sweep(args: &SweepArgs, recorded: Option<SweepSpec>, out: &Console) -> Result<()> {
    let spec = checked(args, recorded, out)?;
    super::check_prefix("--out", &args.out)?;
    let per_amplitude = members_per_amplitude(&spec);
    let prefix = prefix_of(&args.out);
    let csv_path = prefixed(&prefix, "sweep", ".csv");
    let jumps_path = args
        .jumps_out
        .clone()
        .unwrap_or_else(|| prefixed(&prefix, "sweep", "_jumps.csv"));
    let figures = with_flags(&FLAGS, || args.plot.figures(&prefix, "sweep"))?;
    let branch_path = prefixed(&prefix, "sweep", "_branch.csv");
    let events_path = prefixed(&prefix, "sweep", "_events.csv");
    let explain_outputs = [
        ("--out", branch_path.clone()),
        ("--out", events_path.clone()),
    ];
    super::check_outputs(
        [("--out", csv_path.clone()), ("--out", jumps_path.clone())]
            .into_iter()
            .chain(explain_outputs.into_iter().filter(|_| args.explain))
            .chain(super::plot_outputs(
                figures.as_ref(),
                args.plot.origin(),
                &[""],
            )),
    )?;

    let partial = crate::output::partial::partial_dir(&prefix, "sweep");
    let amplitudes = 0..spec.amplitudes.len();
    super::resume::check_resumable(&args.checkpoints, &partial, "sweep", &spec, amplitudes)?;
    let selected = args.engine.open(out)?;
    let backend = selected.backend.as_ref();
    let sweeps = spec.amplitudes.len() * spec.directions.len();
    let members = spec.frequencies.len() * (2 * sweeps + spec.amplitudes.len() * spec.multistart);
    let bar = StudyBar::new(out, members as u64);
    let start = std::time::Instant::now();
    // Checkpointed by amplitude (each amplitude's sweeps are independent of the others').
    let parts = super::resume::run_resumable(
        out,
        &args.checkpoints,
        &partial,
        "sweep",
        &spec,
        0..spec.amplitudes.len(),
        chunk_amplitudes(spec.amplitudes.len(), per_amplitude),
        |kept: &[SweepPart]| {
            crate::studies::StudyProgress::settled(&bar, (kept.len() * per_amplitude) as u64)
        },
        |chunk| run_sweep_parts(backend, &spec, chunk, &bar),
    )?;
    let result = assemble_sweep(&spec, parts);
    bar.finish();
    let explained = explained(&spec, &result)?;
    let (branches, landed) = if args.explain {
        with_flags(&FLAGS, || jump_branches(&spec, &result))?
    } else {
        (Vec::new(), Vec::new())
    };

    let meta = provenance(
        Some(&spec.vehicle),
        Some(backend),
        Some(spec.mapper.converge.precision),
        (spec.multistart > 0).then(|| args.ic.seed()).flatten(),
    )
    .with_study(&spec);
    let csv = sweep_csv(&csv_path, &result, &meta)?;
    let jumps = jumps_csv(&jumps_path, &result, &explained, &meta)?;
    let plot_path = figures.as_ref().map(|f| f.path(""));
    if let Some(p) = &plot_path {
        sweep_plot(p, &result)?;
    }
    let written = csv.finish()?;
    let jumps_file = jumps.finish()?;
    out.say(format!(
        "{} frequencies x {} amplitude(s), {} sweep(s){} in {:.1} s",
        spec.frequencies.len(),
        spec.amplitudes.len(),
        sweeps,
        if spec.multistart > 0 {
            format!(", {} initial conditions per frequency", spec.multistart)
        } else {
            String::new()
        },
        start.elapsed().as_secs_f64()
    ));
    if result.jumps.is_empty() {
        out.say("jumps: none");
    }
    for (j, x) in result.jumps.iter().zip(&explained) {
        out.say(format!(
            "jump: phi0 = {} m, {} sweep leaves its branch between {:.5} and {:.5} Hz (amp x1 {:.4e} -> {}); {}",
            number(j.phi0),
            j.direction.label(),
            j.f_from,
            j.f_to,
            j.amp_x1_before,
            match j.attractor_after {
                Some(crate::analysis::attractors::Kind::Diverged) => "diverged".to_string(),
                _ => format!("{:.4e} m", j.amp_x1_after),
            },
            explanation_text(j, &x.explanation)
        ));
    }
    super::flag_unexplained(
        explained
            .iter()
            .filter(|x| x.explanation.is_unknown())
            .count() as u64,
    );
    let mut explain_files = Vec::new();
    if args.explain {
        let unknown: u64 = branches
            .iter()
            .enumerate()
            .map(|(id, b)| super::continuation::say_branch(out, id, b))
            .sum();
        super::flag_unexplained(unknown);
        let name = |b: Option<usize>| {
            b.map_or("no branch (not on a periodic orbit)".to_string(), |b| {
                format!("branch {b}")
            })
        };
        for (j, l) in result.jumps.iter().zip(&landed) {
            out.say(format!(
                "jump: phi0 = {} m, {} sweep {:.5} -> {:.5} Hz leaves {} and lands on {}",
                number(j.phi0),
                j.direction.label(),
                j.f_from,
                j.f_to,
                name(l.from),
                name(l.to)
            ));
        }
        let refs: Vec<&crate::studies::continuation::Branch> = branches.iter().collect();
        explain_files.push(crate::output::continuation::write_branch(
            &branch_path,
            &refs,
            &meta,
        )?);
        explain_files.push(crate::output::continuation::write_events(
            &events_path,
            &refs,
            &meta,
        )?);
    }
    for w in &result.windows {
        out.say(format!(
            "hysteresis: phi0 = {} m, up and down sweeps differ from {:.5} to {:.5} Hz",
            number(w.phi0),
            w.f_lo,
            w.f_hi
        ));
    }
    if spec.multistart > 0 {
        out.say(format!(
            "multistart: {} of {} (frequency, amplitude) pairs have coexisting attractors",
            result.multistable_pairs(),
            result.multistart.len()
        ));
    }
    super::report_contact(
        out,
        &spec.vehicle,
        result
            .points
            .iter()
            .map(|p| (p.f, p.steady.features.contact_lost_fraction)),
    );
    let unsettled = result.unsettled();
    super::flag_kinds(result.points.iter().map(|p| p.steady.features.kind));
    if unsettled > 0 {
        out.say(format!(
            "{unsettled} steady states unconverged or diverged (see the attractor column)"
        ));
    }
    out.say(format!("wrote {}", written.display()));
    out.say(format!("wrote {}", jumps_file.display()));
    for f in &explain_files {
        out.say(format!("wrote {}", f.display()));
    }
    if let Some(p) = plot_path {
        out.say(format!("wrote {}", p.display()));
    }
    Ok(())
}

/// Why each of the sweep's jumps happened (the jumps CSV's `cause` columns).
pub(super) fn explained(spec: &SweepSpec, result: &SweepResult) -> Result<Vec<ExplainedJump>> {
    let before: Vec<_> = result
        .jumps
        .iter()
        .map(|j| result.state_before(j).cloned())
        .collect();
    explain_jumps(spec, &result.jumps, &before)
}

/// What ends a branch, in words: "its fold at f = 2.177446 Hz (error <= 1.2e-9 Hz)".
pub(super) fn branch_end_text(e: &BranchEndEvent) -> String {
    use crate::studies::continuation::EventKind;
    let what = match e.kind {
        EventKind::Fold => "its fold",
        EventKind::PeriodDoubling => "a period doubling",
        EventKind::NeimarkSacker => "a Neimark-Sacker point (a torus)",
        EventKind::BranchPoint => "a symmetry-breaking branch point",
        EventKind::Contact => match e.leaves_road {
            Some(false) => "the point where the wheel lands again (its contact is regained)",
            _ => {
                "the point where the wheel starts to leave the road (the tyre force peaks at the wheel load)"
            }
        },
    };
    let error = e.error.map_or(String::new(), |err| {
        format!(" (error <= {} Hz)", number_2(err))
    });
    if e.located {
        format!("{what} at f = {:.6} Hz{error}", e.f)
    } else {
        format!(
            "{what}, not located: it loses stability within {:.6} +- {} Hz",
            e.f,
            e.error.map_or("?".into(), number_2)
        )
    }
}

/// A small positive number in two significant digits.
fn number_2(x: f64) -> String {
    format!("{x:.1e}")
}

/// Why a sweep left its branch, in words.
pub(super) fn explanation_text(j: &Jump, x: &Explanation) -> String {
    use crate::analysis::attractors::Kind;
    let at = format!("{:.5} Hz", j.f_from);
    match x {
        Explanation::Event(e) => {
            let ends = match e.kind {
                crate::studies::continuation::EventKind::Fold => "the branch ends at",
                crate::studies::continuation::EventKind::Contact => {
                    "the orbit's contact switches at"
                }
                _ => "the branch loses stability at",
            };
            format!("{ends} {}", branch_end_text(e))
        }
        Explanation::NotSettled(Kind::Unconverged) => format!(
            "not settled at {at} (transient longer than the sweep allowed: raise --max-periods)"
        ),
        Explanation::NotSettled(Kind::NonPeriodic) => format!(
            "no periodic orbit to follow at {at}: the sweep was on quasi-periodic or chaotic motion"
        ),
        Explanation::NotSettled(kind) => format!("the sweep was {} at {at}", kind.label()),
        Explanation::NoOrbit => format!(
            "Newton's method finds no periodic orbit next to the sweep's state at {at}: it had not settled"
        ),
        Explanation::UnstableStart { max_abs_mu } => format!(
            "the orbit next to the sweep's state at {at} is unstable (max |mu| = {max_abs_mu:.4}): the sweep had not settled"
        ),
        Explanation::StillStable { max_abs_mu, next } => format!(
            "the branch is still stable at {:.5} Hz (max |mu| = {max_abs_mu:.4}): the sweep's step left the orbit's basin (a finer --nf follows it further); {}",
            j.f_to,
            next.as_ref().map_or(
                "the branch stays stable as far as it was followed".to_string(),
                |e| format!("further on it ends at {}", branch_end_text(e))
            )
        ),
        Explanation::Failed(why) => {
            format!("no explanation: the continuation from {at} failed ({why})")
        }
    }
}
