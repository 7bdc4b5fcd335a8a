//! The `qcar` command line: argument definitions and one handler per subcommand. This is
//! the only layer that knows flags: it turns them into the library's specifications,
//! renames the library's field names in errors back into the flags the user typed, and
//! phrases errors with what to do about them.

pub mod api;
mod basin;
mod bench;
mod continuation;
mod devices;
pub mod docs;
mod engine;
mod ensemble;
mod examples;
mod flags;
mod folds;
mod info;
mod map;
mod merge;
mod orbit;
mod paper;
mod progress;
mod rerun;
mod resume;
mod road;
mod simulate;
mod strobe;
mod study;
mod sweep;
mod units;

use std::fmt::Display;
use std::path::PathBuf;

use clap::{Args, Parser, Subcommand, ValueEnum};

use crate::error::{QcarError, Result};
use crate::model::{Contact, State, VehicleParams};

/// The `--help` heading of the options every command takes.
const GLOBAL: &str = "Global options";

/// qcar: nonlinear quarter-car ensembles (transmission functions, maps, basins,
/// stroboscopic maps).
#[derive(Debug, Parser)]
#[command(name = "qcar", version, about, long_about = None)]
pub struct Cli {
    /// Print nothing but errors: no progress bar, no summary, no note on stderr.
    #[arg(short, long, global = true, help_heading = GLOBAL)]
    pub quiet: bool,
    /// Print more on stderr: the vehicle the run uses, each phase of a long run with its
    /// count, time and rate as it ends, and the run's time and peak memory at the end.
    #[arg(short, long, global = true, help_heading = GLOBAL, conflicts_with = "quiet")]
    pub verbose: bool,
    /// When stderr is not a terminal (a batch log), print a progress line every SECONDS
    /// during long runs (0: never). On a terminal a progress bar shows instead.
    #[arg(long, global = true, help_heading = GLOBAL, value_name = "SECONDS", default_value_t = progress::DEFAULT_HEARTBEAT_S)]
    pub heartbeat: f64,
    /// Exit with status 3 when the run finished but some members diverged or did not
    /// converge, or a result is unknown (a jump whose cause was not found, a study that
    /// found nothing in its range); the results are written all the same.
    #[arg(long, global = true, help_heading = GLOBAL)]
    pub strict: bool,
    /// Refuse a run whose estimated host memory exceeds SIZE (bytes, or with K, M, G, T:
    /// binary units, e.g. 8G, 512MiB). Without it the limit is the memory available (on
    /// Linux MemAvailable, and a container's or Slurm job's cgroup limit).
    #[arg(long, global = true, help_heading = GLOBAL, value_name = "SIZE", value_parser = parse_size)]
    pub max_memory: Option<u64>,
    /// What to do.
    #[command(subcommand)]
    pub command: Command,
}

/// The subcommands.
#[derive(Debug, Subcommand)]
pub enum Command {
    /// Print the modes of the linearised model (natural frequencies, damping ratios, shapes).
    #[command(allow_negative_numbers = true, after_help = examples::MODES)]
    Modes(info::ModesArgs),
    /// Print the SI parameters and, with --f, the dimensionless groups.
    #[command(allow_negative_numbers = true, after_help = examples::PARAMS)]
    Params(info::ParamsArgs),
    /// Integrate one quarter car and write its trajectory and stroboscopic points.
    #[command(allow_negative_numbers = true, after_help = examples::SIMULATE)]
    Simulate(simulate::SimulateArgs),
    /// Integrate a frequency-spread ensemble on the CPU or GPU backend.
    #[command(allow_negative_numbers = true, after_help = examples::ENSEMBLE)]
    Ensemble(ensemble::EnsembleArgs),
    /// Transmission functions: continuation sweeps up/down, jumps, hysteresis, multistart.
    #[command(allow_negative_numbers = true, after_help = examples::SWEEP)]
    Sweep(sweep::SweepArgs),
    /// Regenerate the paper's study (Figs. 2-9, claims.csv, report.md) for a vehicle.
    #[command(allow_negative_numbers = true, after_help = examples::PAPER)]
    Paper(paper::PaperArgs),
    /// Stroboscopic maps of one or a few members, with period and transient.
    #[command(allow_negative_numbers = true, after_help = examples::STROBE)]
    Strobe(strobe::StrobeArgs),
    /// Frequency x amplitude (or parameter) maps of coexisting attractors.
    #[command(allow_negative_numbers = true, after_help = examples::MAP)]
    Map(map::MapArgs),
    /// Basins of attraction in a plane of initial states.
    #[command(allow_negative_numbers = true, after_help = examples::BASIN)]
    Basin(basin::BasinArgs),
    /// A periodic orbit by Newton's method: fixed point, Floquet multipliers, stability.
    #[command(allow_negative_numbers = true, after_help = examples::ORBIT)]
    Orbit(orbit::OrbitArgs),
    /// Continue a periodic orbit in f or phi0: stability, folds, period doublings, tori.
    #[command(allow_negative_numbers = true, after_help = examples::CONTINUE)]
    Continue(continuation::ContinueArgs),
    /// Fold curves in the (f, phi0) plane and their cusps: where hysteresis begins.
    #[command(allow_negative_numbers = true, after_help = examples::FOLDS)]
    Folds(folds::FoldsArgs),
    /// Ride comfort and road holding on ISO 8608 roads, an obstacle or a measured profile.
    #[command(allow_negative_numbers = true, after_help = examples::ROAD)]
    Road(road::RoadArgs),
    /// Merge the shard files of a map or basin into the outputs of a whole run.
    #[command(after_help = examples::MERGE)]
    Merge(merge::MergeArgs),
    /// List the GPU adapters wgpu reaches.
    #[command(after_help = examples::DEVICES)]
    Devices(devices::DevicesArgs),
    /// Measure member-steps per second of each backend and precision.
    #[command(after_help = examples::BENCH)]
    Bench(bench::BenchArgs),
    /// Run a study again from the sidecar of one of its CSVs (NAME.meta.json).
    #[command(after_help = examples::RERUN)]
    Rerun(rerun::RerunArgs),
    /// Print the shell completion script (bash, zsh, fish, elvish, powershell).
    #[command(after_help = examples::COMPLETIONS)]
    Completions(docs::CompletionsArgs),
    /// Write the man pages (qcar.1, qcar-COMMAND.1) into a folder.
    #[command(after_help = examples::MAN)]
    Man(docs::ManArgs),
}

/// Options that choose the vehicle, shared by every command.
#[derive(Debug, Clone, Args)]
pub struct VehicleArgs {
    /// TOML file with a [vehicle] table (keys m_body, m_wheel, k_s, b_s, e_s, k_t, b_t, e_t,
    /// g, contact).
    #[arg(long, value_name = "FILE.toml")]
    pub config: Option<PathBuf>,
    /// Override one vehicle parameter, SI units (repeatable), e.g. --param e_s=250 or
    /// --param g=9.81.
    #[arg(long = "param", value_name = "NAME=VALUE", allow_hyphen_values = true)]
    pub params: Vec<String>,
    /// Tyre contact: smooth (the paper's model, the tyre may pull the wheel down) or
    /// unilateral (the tyre force is at most the wheel load (M + m) g: the wheel lifts off).
    /// [default: smooth, or the config file's]
    #[arg(long, value_name = "MODEL", value_parser = clap::builder::PossibleValuesParser::new(["smooth", "unilateral"]))]
    pub contact: Option<String>,
    /// The vehicle a sidecar recorded (`qcar rerun`): it replaces the three options.
    #[arg(skip)]
    pub recorded: Option<VehicleParams>,
}

impl VehicleArgs {
    /// The validated vehicle these options describe.
    pub fn resolve(&self) -> Result<VehicleParams> {
        if let Some(v) = self.recorded {
            v.validate()?;
            return Ok(v);
        }
        let mut vehicle = self.resolve_parameters()?;
        if let Some(label) = &self.contact {
            // clap admits only the labels.
            vehicle.contact = Contact::from_label(label).unwrap_or_default();
        }
        Ok(vehicle)
    }

    fn resolve_parameters(&self) -> Result<VehicleParams> {
        crate::model::config::resolve_vehicle(self.config.as_deref(), &self.params).map_err(|e| {
            let flag = match &e {
                // An override is named by the flag that gave it.
                QcarError::Config { source_name, .. } if self.params.contains(source_name) => {
                    Some("--param")
                }
                // And the file by its flag.
                QcarError::Config { source_name, .. }
                    if self
                        .config
                        .as_ref()
                        .is_some_and(|p| p.display().to_string() == *source_name) =>
                {
                    Some("--config")
                }
                _ => None,
            };
            match flag {
                Some(flag) => input_flag(flag)(e),
                None => e,
            }
        })
    }
}

/// Where a command's messages go: the summary to stdout, notes and progress to stderr,
/// nothing but errors with `--quiet`.
#[derive(Debug, Clone, Copy)]
pub struct Console {
    quiet: bool,
    /// `--verbose`: the details go to stderr too.
    verbose: bool,
    /// A CSV goes to stdout (`--out -`): the summary goes to stderr instead.
    stdout_taken: bool,
    /// How often long runs print a progress line when stderr is not a terminal.
    heartbeat: Option<std::time::Duration>,
    /// `--max-memory`, bytes.
    max_memory: Option<u64>,
}

/// The first failure to write the summary to stdout other than a closed pipe (a full
/// disk): the run then fails with it, as coreutils do, instead of losing lines silently.
static STDOUT_FAILURE: std::sync::Mutex<Option<std::io::ErrorKind>> = std::sync::Mutex::new(None);

impl Console {
    /// A console that prints unless `quiet`.
    pub fn new(quiet: bool) -> Self {
        Console {
            quiet,
            verbose: false,
            stdout_taken: false,
            heartbeat: None,
            max_memory: None,
        }
    }

    /// The same console printing details with `verbose` (`--verbose`).
    pub fn with_verbose(self, verbose: bool) -> Self {
        Console { verbose, ..self }
    }

    /// Whether it prints details.
    pub fn verbose(&self) -> bool {
        self.verbose && !self.quiet
    }

    /// A detail on stderr, printed only with `--verbose`.
    pub fn detail(&self, line: impl Display) {
        if self.verbose() {
            self.note(line);
        }
    }

    /// The same console with the `--max-memory` limit.
    pub fn with_max_memory(self, max_memory: Option<u64>) -> Self {
        Console { max_memory, ..self }
    }

    /// Refuses a run whose host memory estimate `needed` (bytes; `what` says of what)
    /// exceeds `--max-memory`, or without it the memory available.
    pub fn check_memory(&self, needed: u64, what: impl Into<String>) -> Result<()> {
        let (limit, limit_from) = match self.max_memory {
            Some(m) => (m, format!("--max-memory {}", crate::error::bytes(m))),
            None => match crate::backend::host::available_memory() {
                Some(a) => (a, format!("the {} available", crate::error::bytes(a))),
                None => return Ok(()),
            },
        };
        if needed > limit {
            return Err(QcarError::Memory {
                needed,
                what: what.into(),
                limit,
                limit_from,
            });
        }
        Ok(())
    }

    /// The same console with a heartbeat every `every` off a terminal.
    pub fn with_heartbeat(self, every: Option<std::time::Duration>) -> Self {
        Console {
            heartbeat: every,
            ..self
        }
    }

    /// How often long runs print a progress line off a terminal (`None`: never).
    pub fn heartbeat(&self) -> Option<std::time::Duration> {
        self.heartbeat
    }

    /// The same console for a run that writes its CSV to stdout when `taken`.
    pub fn with_stdout_taken(self, taken: bool) -> Self {
        Console {
            stdout_taken: self.stdout_taken || taken,
            ..self
        }
    }

    /// Whether it prints.
    pub fn quiet(&self) -> bool {
        self.quiet
    }

    /// A line of the summary (stdout). A closed pipe (`qcar ... | head`) is not an error:
    /// the reader has what it wanted.
    pub fn say(&self, line: impl Display) {
        if self.stdout_taken {
            self.note(line);
        } else if !self.quiet {
            use std::io::Write as _;
            if let Err(e) = writeln!(std::io::stdout().lock(), "{line}")
                && e.kind() != std::io::ErrorKind::BrokenPipe
                && let Ok(mut first) = STDOUT_FAILURE.lock()
            {
                first.get_or_insert(e.kind());
            }
        }
    }

    /// A note on stderr (which backend runs, warnings).
    pub fn note(&self, line: impl Display) {
        if !self.quiet {
            use std::io::Write as _;
            let _ = writeln!(std::io::stderr().lock(), "{line}");
        }
    }
}

/// Runs a parsed command line.
pub fn run(cli: Cli) -> Result<()> {
    watch_signals();
    let started = std::time::Instant::now();
    let out = Console::new(cli.quiet)
        .with_verbose(cli.verbose)
        .with_heartbeat(heartbeat(cli.heartbeat)?)
        .with_max_memory(cli.max_memory);
    if out.verbose()
        && let Some(vehicle) = vehicle_args(&cli.command).and_then(|v| v.resolve().ok())
    {
        out.detail(vehicle_line(&vehicle));
    }
    // Every file a command writes appears together when it succeeds, or none does.
    crate::output::target::all_or_nothing(|| dispatch(cli.command, &out))
        .inspect_err(|_| resume::note_kept_work(&out))?;
    let flagged = *FLAGGED.lock().unwrap_or_else(|p| p.into_inner());
    if cli.strict
        && (flagged.diverged > 0
            || flagged.unconverged > 0
            || flagged.stalled > 0
            || flagged.unexplained > 0)
    {
        return Err(QcarError::Flagged {
            diverged: flagged.diverged,
            unconverged: flagged.unconverged,
            stalled: flagged.stalled,
            unexplained: flagged.unexplained,
        });
    }
    use std::io::Write as _;
    let flushed = std::io::stdout().flush();
    let failed = STDOUT_FAILURE
        .lock()
        .ok()
        .and_then(|f| *f)
        .or(match flushed {
            Err(e) if e.kind() != std::io::ErrorKind::BrokenPipe => Some(e.kind()),
            _ => None,
        });
    if out.verbose() {
        let peak = crate::backend::host::peak_memory().map_or(String::new(), |b| {
            format!(", peak memory {}", crate::error::bytes(b))
        });
        out.detail(format!(
            "done in {:.2} s{peak}",
            started.elapsed().as_secs_f64()
        ));
    }
    match failed {
        Some(kind) => Err(QcarError::Io {
            path: PathBuf::from("standard output"),
            source: kind.into(),
        }),
        None => Ok(()),
    }
}

/// The vehicle options of a command that has them.
fn vehicle_args(command: &Command) -> Option<&VehicleArgs> {
    Some(match command {
        Command::Modes(a) => &a.vehicle,
        Command::Params(a) => &a.vehicle,
        Command::Simulate(a) => &a.vehicle,
        Command::Ensemble(a) => &a.vehicle,
        Command::Sweep(a) => &a.vehicle,
        Command::Paper(a) => &a.vehicle,
        Command::Strobe(a) => &a.vehicle,
        Command::Map(a) => &a.vehicle,
        Command::Basin(a) => &a.vehicle,
        Command::Orbit(a) => &a.vehicle,
        Command::Continue(a) => &a.vehicle,
        Command::Folds(a) => &a.vehicle,
        Command::Road(a) => &a.vehicle,
        Command::Merge(_)
        | Command::Devices(_)
        | Command::Bench(_)
        | Command::Rerun(_)
        | Command::Completions(_)
        | Command::Man(_) => return None,
    })
}

/// `--verbose`'s line on the vehicle a run uses, in SI units: every parameter by the
/// names and units `qcar params` prints, then the contact model.
fn vehicle_line(v: &VehicleParams) -> String {
    let params: Vec<String> = crate::model::VEHICLE_PARAM_NAMES
        .iter()
        .zip(v.values())
        .zip(crate::model::VEHICLE_PARAM_UNITS)
        .map(|((name, value), unit)| format!("{name} = {value} {unit}"))
        .collect();
    format!(
        "vehicle: {}, contact {}",
        params.join(", "),
        v.contact.label()
    )
}

/// `--heartbeat SECONDS`: 0 for none, else at least a tenth of a second and at most a day.
fn heartbeat(seconds: f64) -> Result<Option<std::time::Duration>> {
    if seconds == 0.0 {
        Ok(None)
    } else if seconds.is_finite() && (0.1..=86400.0).contains(&seconds) {
        Ok(Some(std::time::Duration::from_secs_f64(seconds)))
    } else {
        Err(QcarError::invalid(
            "--heartbeat",
            seconds,
            "0 (none) or 0.1 to 86400 seconds",
        ))
    }
}

/// `--max-memory SIZE`: bytes, or a number with K, M, G or T (binary: 1K = 1024 B),
/// optionally followed by `iB` or `B`.
pub(crate) fn parse_size(text: &str) -> std::result::Result<u64, String> {
    let t = text.trim();
    let split = t
        .find(|c: char| !(c.is_ascii_digit() || c == '.'))
        .unwrap_or(t.len());
    let (number, unit) = t.split_at(split);
    let value: f64 = number
        .parse()
        .map_err(|_| format!("`{text}` is not a size (bytes, or e.g. 512M, 8G)"))?;
    let unit = unit.trim().to_ascii_uppercase();
    let unit = unit
        .strip_suffix("IB")
        .or_else(|| unit.strip_suffix('B'))
        .unwrap_or(&unit);
    let scale = match unit {
        "" => 1u64,
        "K" => 1 << 10,
        "M" => 1 << 20,
        "G" => 1 << 30,
        "T" => 1 << 40,
        _ => return Err(format!("`{text}`: the unit must be K, M, G or T (binary)")),
    };
    let bytes = value * scale as f64;
    if !(bytes >= 1.0 && bytes < 2f64.powi(63)) {
        return Err(format!("`{text}`: a size from 1 byte to 8 EiB"));
    }
    Ok(bytes as u64)
}

/// Members of this run flagged diverged or unconverged, for `--strict`.
#[derive(Debug, Clone, Copy, Default)]
struct Flagged {
    diverged: u64,
    unconverged: u64,
    /// Fold curves that stalled.
    stalled: u64,
    /// Results the study could not give (see `QcarError::Flagged`).
    unexplained: u64,
}

static FLAGGED: std::sync::Mutex<Flagged> = std::sync::Mutex::new(Flagged {
    diverged: 0,
    unconverged: 0,
    stalled: 0,
    unexplained: 0,
});

pub(crate) use crate::studies::defaults::{
    FOLDS_HIGH_OVER_BODY, LOW_OVER_BODY, ModeOf, ORBIT_OVER_BODY, mode_frequency, scan_range,
};

/// `x` in two significant digits, rounded up or down: a value to suggest for a flag.
pub(crate) fn two_digits(x: f64, up: bool) -> String {
    let scale = 10f64.powi(x.abs().log10().floor() as i32 - 1);
    let r = if up {
        (x / scale).ceil() * scale
    } else {
        (x / scale).floor() * scale
    };
    crate::error::number(format!("{r:.2e}").parse().unwrap_or(r))
}

/// Counts results a study could not give (a jump without its event or reason, a study
/// that found nothing in its range): with `--strict` the run then ends with status 3 once
/// its files are written.
pub(crate) fn flag_unexplained(count: u64) {
    FLAGGED
        .lock()
        .unwrap_or_else(|p| p.into_inner())
        .unexplained += count;
}

/// Counts fold curves whose corrector stalled: with `--strict` the run then ends with
/// status 3 once its files are written.
pub(crate) fn flag_stalled_curves(stalled: u64) {
    FLAGGED.lock().unwrap_or_else(|p| p.into_inner()).stalled += stalled;
}

/// Counts members the run flags as diverged or not converged: with `--strict` the run
/// then ends with status 3 once its files are written.
pub(crate) fn flag_members(diverged: u64, unconverged: u64) {
    let mut f = FLAGGED.lock().unwrap_or_else(|p| p.into_inner());
    f.diverged += diverged;
    f.unconverged += unconverged;
}

/// Counts the diverged and unconverged members among these kinds of motion (see
/// [`flag_members`]).
pub(crate) fn flag_kinds(kinds: impl IntoIterator<Item = crate::analysis::attractors::Kind>) {
    use crate::analysis::attractors::Kind;
    let (mut diverged, mut unconverged) = (0, 0);
    for k in kinds {
        match k {
            Kind::Diverged => diverged += 1,
            Kind::Unconverged => unconverged += 1,
            Kind::Periodic(_) | Kind::NonPeriodic => {}
        }
    }
    flag_members(diverged, unconverged);
}

/// Reports where a run's tyre force exceeded the wheel load `W` (`points`: frequency in
/// Hz and contact-lost fraction of each member, point or attractor). With smooth contact
/// that is where a real tyre would have left the road and the model pulls the wheel
/// down instead: a warning on stderr, naming the frequency range and `--contact
/// unilateral`. With unilateral contact it is where the wheel lifts off: a summary line.
pub(crate) fn report_contact(
    out: &Console,
    vehicle: &VehicleParams,
    points: impl IntoIterator<Item = (f64, f64)>,
) {
    report_contact_over(out, vehicle, points, "Hz");
}

/// [`report_contact`] over another variable than the frequency (`unit`: `m/s` for the
/// speeds of `qcar road`).
pub(crate) fn report_contact_over(
    out: &Console,
    vehicle: &VehicleParams,
    points: impl IntoIterator<Item = (f64, f64)>,
    unit: &str,
) {
    match (vehicle.contact, contact_line(vehicle, points, unit)) {
        (_, None) => {}
        (Contact::Smooth, Some(line)) => out.note(line),
        (Contact::Unilateral, Some(line)) => out.say(line),
    }
}

/// The line [`report_contact_over`] prints, if any: a warning (`warning: ...`) with
/// smooth contact, a summary with unilateral contact.
pub(crate) fn contact_line(
    vehicle: &VehicleParams,
    points: impl IntoIterator<Item = (f64, f64)>,
    unit: &str,
) -> Option<String> {
    let (mut lo, mut hi, mut largest, mut count, mut total) =
        (f64::INFINITY, f64::NEG_INFINITY, 0.0f64, 0usize, 0usize);
    for (f, fraction) in points {
        total += 1;
        if fraction > 0.0 {
            count += 1;
            lo = lo.min(f);
            hi = hi.max(f);
            largest = largest.max(fraction);
        }
    }
    if count == 0 {
        return None;
    }
    let range = if lo == hi {
        format!("at {lo:.4} {unit}")
    } else {
        format!("between {lo:.4} and {hi:.4} {unit}")
    };
    let w = vehicle.wheel_load();
    Some(match vehicle.contact {
        Contact::Smooth => format!(
            "warning: the dynamic tyre force exceeds the static wheel load W = (M + m) g = {w:.1} N \
             {range} ({count} of {total}; up to {} % of the window): a real tyre would leave \
             the road there, while the smooth model pulls the wheel down. --contact unilateral \
             lets it lift off.",
            percent(largest)
        ),
        Contact::Unilateral => format!(
            "lift-off: the wheel leaves the road (tyre force at W = {w:.1} N) {range} ({count} of \
             {total}; airborne up to {} % of the window)",
            percent(largest)
        ),
    })
}

/// A fraction as a percentage: one decimal from 0.1 % up, two significant digits below
/// (never "0.0 %" for a share that is not zero).
fn percent(fraction: f64) -> String {
    let p = 100.0 * fraction;
    if p >= 0.1 || p == 0.0 {
        format!("{p:.1}")
    } else {
        to_digits(p, 2)
    }
}

/// `x` rounded to `digits` significant digits, as the shortest text of that value.
pub(crate) fn to_digits(x: f64, digits: usize) -> String {
    let rounded: f64 = format!("{x:.*e}", digits - 1).parse().unwrap_or(x);
    crate::error::number(rounded)
}

/// Runs one subcommand.
fn dispatch(command: Command, out: &Console) -> Result<()> {
    match command {
        Command::Modes(a) => info::modes(&a, out),
        Command::Params(a) => info::params(&a, out),
        Command::Simulate(a) => simulate::simulate(&a, out),
        Command::Ensemble(a) => ensemble::ensemble(&a, out),
        Command::Sweep(a) => sweep::sweep(&a, None, out),
        Command::Paper(a) => paper::paper(&a, out),
        Command::Road(a) => road::road(&a, None, out),
        Command::Strobe(a) => strobe::strobe(&a, out),
        Command::Map(a) => map::map(&a, None, out),
        Command::Basin(a) => basin::basin(&a, None, out),
        Command::Orbit(a) => orbit::orbit(&a, out),
        Command::Continue(a) => continuation::continuation(&a, out),
        Command::Folds(a) => folds::folds(&a, out),
        Command::Merge(a) => merge::merge(&a, out),
        Command::Devices(a) => devices::devices(&a, out),
        Command::Bench(a) => bench::bench(&a, out),
        Command::Rerun(a) => rerun::rerun(&a, out),
        Command::Completions(a) => docs::completions(&a),
        Command::Man(a) => docs::man(&a, out),
    }
}

/// The exit status of a failed command: 2 for bad input (like a usage error), 3 for a run
/// `--strict` fails for its flagged members, 128 + the signal for a run a signal stopped
/// (130, 143), else 1.
pub fn exit_code(e: &QcarError) -> u8 {
    match e {
        // As a shell reports a process a signal ended: 128 + the signal (130, 143).
        QcarError::Interrupted { signal } => u8::try_from(128 + signal).unwrap_or(1),
        QcarError::Flagged { .. } => 3,
        e if e.is_input_error() => 2,
        _ => 1,
    }
}

/// Makes SIGINT and SIGTERM ask the run to stop at the next chunk boundary (the error
/// then unwinds, and every staged file is removed). A second signal at least
/// [`SAME_REQUEST`] after the first ends the process at once, removing the staged files
/// first; one sooner is the same request delivered twice (`timeout` signals the process
/// and then its group, a batch scheduler may do the same), and is ignored.
fn watch_signals() {
    #[cfg(unix)]
    {
        use signal_hook::consts::{SIGINT, SIGTERM};
        // A thread of its own reads the signals, so that the forced exit may take locks
        // and remove files (a signal handler may not).
        let Ok(mut signals) = signal_hook::iterator::Signals::new([SIGINT, SIGTERM]) else {
            return;
        };
        let watcher = move || {
            let mut first: Option<std::time::Instant> = None;
            for signal in signals.forever() {
                match first {
                    None => {
                        first = Some(std::time::Instant::now());
                        crate::error::INTERRUPT
                            .store(signal as usize, std::sync::atomic::Ordering::SeqCst);
                    }
                    Some(at) if at.elapsed() >= SAME_REQUEST => {
                        crate::output::target::abandon();
                        std::process::exit(128 + signal);
                    }
                    Some(_) => {}
                }
            }
        };
        let _ = std::thread::Builder::new()
            .name("signals".into())
            .spawn(watcher);
    }
}

/// A second signal sooner than this after the first is a repeat of the same request.
const SAME_REQUEST: std::time::Duration = std::time::Duration::from_secs(1);

/// The message a user reads for `e`: the error, and what to do about it where that is
/// clear.
pub fn explain(e: &QcarError) -> String {
    match e {
        QcarError::NoAdapter => format!(
            "{e} (no Vulkan, Metal, DX12 or GL device; on Debian, `apt-get install \
             mesa-vulkan-drivers` provides a software one); use --backend cpu"
        ),
        QcarError::UnsupportedPrecision { .. } => {
            format!("{e}; use --precision f32, another --adapter or --backend cpu")
        }
        QcarError::DeviceLimit { what, .. } if what.contains("stroboscopic") => {
            format!("{e}; keep fewer points (--strobe-keep, or --p-max in the studies)")
        }
        QcarError::DeviceMemory { .. } => format!("{e}; use a smaller ensemble or --backend cpu"),
        QcarError::Flagged { .. } => format!("--strict: {e}"),
        QcarError::Memory { .. } => format!(
            "{e}; use fewer members or points, more shards (--shard) for a map or basin, or set the limit with --max-memory"
        ),
        other => other.to_string(),
    }
}

/// Spacing of the values of an axis.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum Scale {
    /// Log-spaced (geometric).
    Log,
    /// Evenly spaced.
    Linear,
}

impl Scale {
    /// The scale of an axis given by `--X-scale`, or by an old flag (`--log`, `--linear`,
    /// `--f-linear`) kept as a hidden alias, which wins when set.
    pub fn resolve(self, log: bool, linear: bool) -> Scale {
        match (log, linear) {
            (true, _) => Scale::Log,
            (_, true) => Scale::Linear,
            _ => self,
        }
    }

    /// True for log spacing.
    pub fn is_log(self) -> bool {
        self == Scale::Log
    }
}

/// Parses `x1,v1,x2,v2` (m, m/s).
pub(crate) fn parse_state(text: &str) -> std::result::Result<State, String> {
    let parts: Vec<&str> = text.split(',').map(str::trim).collect();
    if parts.len() != 4 {
        return Err(format!(
            "expected four comma-separated numbers x1,v1,x2,v2, got `{text}`"
        ));
    }
    let mut y = [0.0; 4];
    for (slot, part) in y.iter_mut().zip(&parts) {
        *slot = part
            .parse::<f64>()
            .map_err(|_| format!("`{part}` is not a number"))?;
    }
    Ok(y)
}

/// The step rule of a `--steps-per-period` option: fixed `N`, or each member's default
/// `max(400, ceil(60 f_fast / f))`.
pub(crate) fn step_rule(steps_per_period: Option<u64>) -> Result<crate::ensemble::StepRule> {
    use crate::ensemble::StepRule;
    Ok(match steps_per_period {
        Some(n) => StepRule::Fixed(crate::integrate::checked_steps_per_period(
            "steps_per_period",
            n,
        )?),
        None => StepRule::default(),
    })
}

/// An input file's error named by its flag as the user gave it (`--folds c.csv`), as
/// `--config` errors are.
pub(crate) fn input_flag(flag: &str) -> impl Fn(QcarError) -> QcarError + '_ {
    move |e| match e {
        QcarError::Config {
            source_name,
            message,
        } => QcarError::Config {
            source_name: format!("{flag} {source_name}"),
            message,
        },
        other => other,
    }
}

/// Checks a command's outputs before any work starts (see [`crate::output::target`]):
/// `(flag, path)` pairs, each CSV with its provenance sidecar (`NAME.meta.json`).
pub(crate) fn check_outputs<'a>(
    outputs: impl IntoIterator<Item = (&'a str, PathBuf)>,
) -> Result<()> {
    use crate::output::{Provenance, Target};
    let mut targets = Vec::new();
    let mut to_stdout: Option<&str> = None;
    for (flag, path) in outputs {
        if crate::output::is_stdout(&path) {
            if let Some(first) = to_stdout {
                return Err(QcarError::invalid(
                    flag,
                    "-",
                    format!("a file: {first} already writes to standard output"),
                ));
            }
            to_stdout = Some(flag);
            continue;
        }
        let csv = path
            .extension()
            .is_some_and(|e| e.eq_ignore_ascii_case("csv"));
        if csv {
            let sidecar = Provenance::sidecar(&path);
            targets.push(Target::new(flag, path));
            targets.push(Target::new(format!("{flag} (its sidecar)"), sidecar));
        } else {
            targets.push(Target::new(flag, path));
        }
    }
    crate::output::check_targets(&targets)
}

/// Whether one of a command's outputs is standard output (`-`): its summary then goes to
/// stderr.
pub(crate) fn writes_stdout(outputs: &[(&str, PathBuf)]) -> bool {
    outputs
        .iter()
        .any(|(_, path)| crate::output::is_stdout(path))
}

/// `--out` and, when given, `--strobe-out`: the outputs of `ensemble` and `simulate`.
pub(crate) fn out_and_strobe_out(
    out: &std::path::Path,
    strobe_out: Option<&std::path::Path>,
) -> Vec<(&'static str, PathBuf)> {
    std::iter::once(("--out", out.to_path_buf()))
        .chain(strobe_out.map(|p| ("--strobe-out", p.to_path_buf())))
        .collect()
}

/// Checks a several-file command's output prefix before work: not standard output, and
/// where it names a folder (`DIR/`, with its separator) that does not exist, creates it
/// (its parent must be a writable directory), as `paper` creates its own; a run that
/// fails removes it again, while empty. A prefix `DIR/name` still needs `DIR` to exist (a
/// mistyped folder is refused, not created).
pub(crate) fn check_prefix(flag: &str, prefix: &std::path::Path) -> Result<()> {
    if crate::output::is_stdout(prefix) {
        return Err(QcarError::invalid(
            flag,
            "-",
            "a file prefix: standard output takes the CSV of a one-file command (ensemble, simulate, orbit, bench --csv), and this one writes several files",
        ));
    }
    if crate::output::names_folder(prefix) && !prefix.exists() {
        crate::output::target::check_folder(flag, prefix)?;
        crate::output::target::create_folder(prefix)?;
    }
    Ok(())
}

/// The figures' files with these suffixes, as `check_outputs` takes them (none without
/// figures), blamed on `origin`, the flag that named them.
pub(crate) fn plot_outputs(
    figures: Option<&crate::output::plot::Figures>,
    origin: &'static str,
    suffixes: &[&str],
) -> Vec<(&'static str, PathBuf)> {
    figures
        .map(|f| suffixes.iter().map(|s| (origin, f.path(s))).collect())
        .unwrap_or_default()
}

/// Refuses `flag`, given as `value`, in a run that would ignore it (`used` false): the user
/// meant something. The message says with what it counts (`only_with`) and `why`.
pub(crate) fn refuse_unused(
    flag: &str,
    value: Option<impl std::fmt::Display>,
    used: bool,
    only_with: &str,
    why: &str,
) -> Result<()> {
    match value {
        Some(v) if !used => Err(QcarError::invalid(
            flag,
            v,
            format!("given with {only_with} only ({why})"),
        )),
        _ => Ok(()),
    }
}
