//! `qcar rerun NAME.meta.json`: a study again, from the sidecar of one of its CSVs.
//!
//! The sidecar's command line gives the study and its options (outputs, plots, which
//! tables); its recorded settings replace what this build's flags would resolve to, so a
//! default changed since does not change the rerun: the vehicle (every command), and for
//! `sweep`, `map`, `basin` and `road` the study's whole specification (grid, amplitudes,
//! tolerances, step rule, transient, seeds). The engine is the recorded one (backend,
//! adapter, precision) unless the rerun names another. Input files the command line names
//! (`road --profile`, `map --folds`, `continue --over`, `merge`'s shards) are read where
//! the study ran: relative paths are taken from its working directory.

use std::path::{Path, PathBuf};

use clap::{Args, Parser};

use super::engine::{BackendArg, EngineArgs, PrecisionArg};
use super::{Cli, Command, Console, VehicleArgs};
use crate::error::{QcarError, Result};
use crate::output::meta::{Recorded, RerunOf, read_sidecar, set_rerun_of};

/// Arguments of `qcar rerun`.
#[derive(Debug, Args)]
pub struct RerunArgs {
    /// The sidecar of one of the study's CSVs (`NAME.meta.json`, beside `NAME.csv`).
    #[arg(value_name = "NAME.meta.json")]
    pub sidecar: PathBuf,
    /// Where the rerun writes: the study's --out (a prefix, a file or a folder, as the
    /// study takes it) [default: the recorded --out, in the current directory].
    #[arg(long, value_name = "PREFIX")]
    pub out: Option<PathBuf>,
    /// Another engine than the recorded one.
    #[arg(long, value_enum)]
    pub backend: Option<BackendArg>,
    /// Another GPU adapter (with --backend gpu or auto).
    #[arg(long, value_name = "NAME|INDEX")]
    pub adapter: Option<String>,
    /// Another precision than the recorded one.
    #[arg(long, value_enum)]
    pub precision: Option<PrecisionArg>,
    /// CPU worker threads (they do not change the results).
    #[arg(long, value_name = "T")]
    pub threads: Option<usize>,
}

/// The flag that names the sidecar in messages.
const SIDECAR: &str = "NAME.meta.json";

/// The spec a study runs: `recorded` (a sidecar's, `qcar rerun`), checked with `validate`,
/// in place of `spec`, the one its flags resolve to.
pub(crate) fn recorded_or<S>(
    spec: S,
    recorded: Option<S>,
    validate: impl Fn(&S) -> Result<()>,
) -> Result<S> {
    match recorded {
        Some(r) => {
            validate(&r)?;
            Ok(r)
        }
        None => Ok(spec),
    }
}

/// Runs `qcar rerun`.
pub fn rerun(args: &RerunArgs, out: &Console) -> Result<()> {
    let recorded = read_sidecar(&args.sidecar).map_err(super::input_flag(SIDECAR))?;
    let bad = |message: String| QcarError::Config {
        source_name: format!("{SIDECAR} {}", args.sidecar.display()),
        message,
    };
    let (line, working_directory) = recorded.study_run();
    let parsed = Cli::try_parse_from(line).map_err(|e| {
        let first = e.to_string();
        let first = first
            .lines()
            .next()
            .unwrap_or("")
            .trim_start_matches("error: ");
        bad(format!(
            "its command line `{}` does not parse here: {first}",
            line.join(" ")
        ))
    })?;
    let from = working_directory.map(Path::new);
    let mut command = parsed.command;
    let engine = |e: &mut EngineArgs| pin_engine(e, &recorded, args);
    let vehicle = |v: &mut VehicleArgs| {
        if let Some(r) = recorded.vehicle {
            v.recorded = Some(r);
        }
    };
    retarget(&mut command, args.out.as_deref(), from);
    match &mut command {
        Command::Simulate(a) => vehicle(&mut a.vehicle),
        Command::Ensemble(a) => {
            vehicle(&mut a.vehicle);
            engine(&mut a.engine);
        }
        Command::Sweep(a) => {
            vehicle(&mut a.vehicle);
            engine(&mut a.engine);
            a.checkpoints.resume = false;
        }
        Command::Paper(a) => {
            vehicle(&mut a.vehicle);
            engine(&mut a.engine);
        }
        Command::Strobe(a) => {
            vehicle(&mut a.vehicle);
            engine(&mut a.engine);
        }
        Command::Map(a) => {
            vehicle(&mut a.vehicle);
            engine(&mut a.engine);
            a.checkpoints.resume = false;
        }
        Command::Basin(a) => {
            vehicle(&mut a.vehicle);
            engine(&mut a.engine);
            a.checkpoints.resume = false;
        }
        Command::Orbit(a) => vehicle(&mut a.vehicle),
        Command::Continue(a) => vehicle(&mut a.vehicle),
        Command::Folds(a) => vehicle(&mut a.vehicle),
        Command::Road(a) => {
            vehicle(&mut a.vehicle);
            engine(&mut a.engine);
        }
        Command::Merge(_) | Command::Bench(_) => {}
        Command::Modes(_)
        | Command::Params(_)
        | Command::Devices(_)
        | Command::Rerun(_)
        | Command::Completions(_)
        | Command::Man(_) => {
            return Err(bad(format!(
                "it records `{}`, which writes no results to rerun",
                line.get(1..).unwrap_or_default().join(" ")
            )));
        }
    }
    out.note(format!(
        "rerun: {} (in {}, built from {})",
        line.get(1..).unwrap_or_default().join(" "),
        working_directory.unwrap_or("an unrecorded directory"),
        recorded
            .git_commit
            .as_deref()
            .unwrap_or("an unrecorded commit")
    ));
    let this_build = option_env!("QCAR_GIT_COMMIT").filter(|c| !c.is_empty());
    if recorded.git_commit.is_some() && recorded.git_commit.as_deref() != this_build {
        out.note(format!(
            "note: this qcar was built from {}: where the engines changed since, the results may differ",
            this_build.unwrap_or("an unrecorded commit")
        ));
    }
    set_rerun_of(RerunOf {
        sidecar: args.sidecar.display().to_string(),
        command_line: line.to_vec(),
        working_directory: working_directory.map(str::to_string),
    });
    match command {
        Command::Sweep(a) => {
            super::sweep::sweep(&a, recorded_study(&recorded, "sweep", &bad)?, out)
        }
        Command::Map(a) => super::map::map(&a, recorded_study(&recorded, "map", &bad)?, out),
        Command::Basin(a) => {
            super::basin::basin(&a, recorded_study(&recorded, "basin", &bad)?, out)
        }
        Command::Road(a) => super::road::road(&a, recorded_study(&recorded, "road", &bad)?, out),
        other => super::dispatch(other, out),
    }
}

/// The study's recorded settings, read as this build's `name` specification; `None` for a
/// sidecar that records none (its flags then resolve with this build's defaults).
fn recorded_study<S: serde::de::DeserializeOwned>(
    recorded: &Recorded,
    name: &str,
    bad: &impl Fn(String) -> QcarError,
) -> Result<Option<S>> {
    recorded
        .study
        .clone()
        .map(|v| {
            serde_json::from_value(v).map_err(|e| {
                bad(format!(
                    "its recorded settings are not a {name} study of this build: {e}"
                ))
            })
        })
        .transpose()
}

/// The recorded engine, unless the rerun names another: the GPU adapter that ran it, the
/// reference or the CPU engine, and its precision.
fn pin_engine(engine: &mut EngineArgs, recorded: &Recorded, args: &RerunArgs) {
    let backend = recorded.backend.as_deref().unwrap_or("");
    let was = if recorded.adapter.is_some() {
        Some(BackendArg::Gpu)
    } else if backend.starts_with("reference") {
        Some(BackendArg::Reference)
    } else if backend.starts_with("cpu") {
        Some(BackendArg::Cpu)
    } else {
        None
    };
    match (args.backend, was) {
        (Some(b), _) => {
            engine.backend = b;
            engine.adapter = args.adapter.clone();
        }
        (None, Some(b)) => {
            engine.backend = b;
            engine.adapter = match b {
                BackendArg::Gpu => args.adapter.clone().or_else(|| recorded.adapter.clone()),
                _ => None,
            };
        }
        (None, None) => {}
    }
    if engine.backend == BackendArg::Gpu {
        engine.threads = None;
    }
    if args.threads.is_some() {
        engine.threads = args.threads;
    }
    let precision = match recorded.precision.as_deref() {
        Some("f32") => Some(PrecisionArg::F32),
        Some("f64") => Some(PrecisionArg::F64),
        _ => None,
    };
    if let Some(p) = args.precision.or(precision) {
        engine.precision = p;
    }
}

/// The rerun's outputs at `out` where given (a plot named by the study follows it, in its
/// format), and its input files read from `from`, the study's working directory.
fn retarget(command: &mut Command, out: Option<&Path>, from: Option<&Path>) {
    let input = |p: &mut PathBuf| {
        if let Some(dir) = from.filter(|_| p.is_relative()) {
            *p = dir.join(&*p);
        }
    };
    let beside = |p: &mut Option<PathBuf>, new: &Path, suffix: &str| {
        if p.is_some() {
            let mut name = new.file_stem().unwrap_or_default().to_os_string();
            name.push(suffix);
            *p = Some(new.with_file_name(name));
        }
    };
    let plot = |plot: &mut super::study::PlotArgs, new: &Path| {
        if let Some(p) = &plot.plot {
            let ext = p.extension().unwrap_or_default().to_os_string();
            plot.plot = Some(new.with_extension(ext));
        }
    };
    match command {
        Command::Simulate(a) => {
            if let Some(o) = out {
                beside(&mut a.strobe_out, o, "_strobe.csv");
                a.out = o.to_path_buf();
            }
        }
        Command::Ensemble(a) => {
            if let Some(o) = out {
                beside(&mut a.strobe_out, o, "_strobe.csv");
                a.out = o.to_path_buf();
            }
        }
        Command::Sweep(a) => {
            if let Some(o) = out {
                a.jumps_out = None;
                plot(&mut a.plot, o);
                a.out = o.to_path_buf();
            }
        }
        Command::Paper(a) => {
            if let Some(o) = out {
                a.out = o.to_path_buf();
            }
        }
        Command::Strobe(a) => {
            if let Some(o) = out {
                plot(&mut a.plot, o);
                a.out = o.to_path_buf();
            }
        }
        Command::Map(a) => {
            if let Some(f) = &mut a.folds {
                input(f);
            }
            if let Some(o) = out {
                plot(&mut a.plot, o);
                a.out = o.to_path_buf();
            }
        }
        Command::Basin(a) => {
            if let Some(o) = out {
                plot(&mut a.plot, o);
                a.out = o.to_path_buf();
            }
        }
        Command::Orbit(a) => {
            if let Some(o) = out {
                a.out = Some(o.to_path_buf());
            }
        }
        Command::Continue(a) => {
            if let Some(f) = &mut a.over {
                input(f);
            }
            if let Some(o) = out {
                plot(&mut a.plot, o);
                a.out = o.to_path_buf();
            }
        }
        Command::Folds(a) => {
            if let Some(o) = out {
                plot(&mut a.plot, o);
                a.out = o.to_path_buf();
            }
        }
        Command::Road(a) => {
            if let Some(f) = &mut a.profile {
                input(f);
            }
            if let Some(o) = out {
                plot(&mut a.plot, o);
                a.out = o.to_path_buf();
            }
        }
        Command::Merge(a) => {
            a.shards.iter_mut().for_each(input);
            if let Some(o) = out {
                plot(&mut a.plot, o);
                a.out = Some(o.to_path_buf());
            }
        }
        Command::Bench(a) => {
            if let Some(o) = out {
                a.csv = Some(o.to_path_buf());
            }
        }
        Command::Modes(_)
        | Command::Params(_)
        | Command::Devices(_)
        | Command::Rerun(_)
        | Command::Completions(_)
        | Command::Man(_) => {}
    }
}
