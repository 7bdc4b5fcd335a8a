//! The studies as data, for programs: a command's flags in, its result tables out, no
//! file written. The Python package calls this, so that its keyword arguments are the
//! command's own flags, read by the same definitions, with the same defaults, the same
//! checks and the same messages; the run itself is the library's [`Engine`], and the
//! tables are the ones the command's CSVs are written from.

use clap::Parser;

use super::flags::with_flags;
use super::{Cli, Command, Console};
use crate::error::{Cancel, QcarError};
use crate::model::VehicleParams;
use crate::studies::table::{ColumnValues, Table};
use crate::studies::{Engine, StudyProgress};

/// The commands [`run_tables`] runs.
pub const TABLE_COMMANDS: [&str; 11] = [
    "modes", "ensemble", "simulate", "sweep", "map", "basin", "strobe", "orbit", "continue",
    "folds", "road",
];

/// What a study gave: its tables, main one first, each named as its CSV's suffix
/// (`sweep`, `jumps`; `cells`, `attractors`), and the engine that ran it.
#[derive(Debug, Clone)]
pub struct StudyTables {
    /// `(name, table)`, the main table first.
    pub tables: Vec<(&'static str, Table)>,
    /// The engine, in words (`cpu avx2 f64, 2 threads`).
    pub backend: String,
    /// The vehicle it ran (a parameter map's base vehicle).
    pub vehicle: VehicleParams,
    /// What the command would print beside its summary: `warning: ...` lines (a smooth
    /// tyre pulling on the road) and notes (where the wheel lifted off).
    pub notes: Vec<String>,
}

impl StudyTables {
    /// Adds the contact report the command prints: over the first table with a
    /// `contact_lost_fraction` column, by its `f_hz` or `speed_m_s`.
    fn with_notes(mut self) -> Self {
        let values = |c: &crate::studies::table::Column| -> Option<Vec<f64>> {
            match &c.values {
                ColumnValues::Float(v) => Some(v.clone()),
                ColumnValues::OptionalFloat(v) => {
                    Some(v.iter().map(|x| x.unwrap_or(f64::NAN)).collect())
                }
                _ => None,
            }
        };
        for (_, table) in &self.tables {
            let Some(lost) = table.column("contact_lost_fraction").and_then(values) else {
                continue;
            };
            let over = [("f_hz", "Hz"), ("speed_m_s", "m/s")]
                .into_iter()
                .find_map(|(name, unit)| table.column(name).and_then(values).map(|x| (x, unit)));
            if let Some((x, unit)) = over {
                let mut points: Vec<(f64, f64)> = x.into_iter().zip(lost).collect();
                // A map's attractors: each cell once, with its largest share (as the
                // command counts cells).
                if let Some(ColumnValues::Int(cells)) = table.column("cell").map(|c| &c.values) {
                    let mut by_cell = std::collections::BTreeMap::new();
                    for (cell, (f, lost)) in cells.iter().zip(points) {
                        let e = by_cell.entry(*cell).or_insert((f, f64::NAN));
                        e.1 = e.1.max(lost);
                    }
                    points = by_cell.into_values().collect();
                }
                self.notes
                    .extend(super::contact_line(&self.vehicle, points, unit));
                break;
            }
        }
        self
    }
}

/// Why a study did not run.
#[derive(Debug)]
pub enum ApiError {
    /// The flags do not parse: an unknown one, a missing value, a malformed number
    /// (clap's message, without its usage lines).
    Usage(String),
    /// The library refused the input or failed at run time.
    Study(QcarError),
}

impl ApiError {
    /// The message the command line prints for it (without `error: `).
    pub fn message(&self) -> String {
        match self {
            ApiError::Usage(m) => m.clone(),
            ApiError::Study(e) => super::explain(e),
        }
    }

    /// Whether the input was at fault (the command line's exit status 2).
    pub fn is_input_error(&self) -> bool {
        match self {
            ApiError::Usage(_) => true,
            ApiError::Study(e) => e.is_input_error(),
        }
    }

    /// Whether the run was cancelled.
    pub fn is_interrupted(&self) -> bool {
        matches!(self, ApiError::Study(QcarError::Interrupted { .. }))
    }
}

impl From<QcarError> for ApiError {
    fn from(e: QcarError) -> Self {
        ApiError::Study(e)
    }
}

/// clap's message without its `error: ` and its usage lines.
fn usage_text(e: &clap::Error) -> String {
    let text = e.render().to_string();
    let text = text.strip_prefix("error: ").unwrap_or(&text);
    let text = text.split("\n\nUsage:").next().unwrap_or(text);
    let text = text
        .split("\n\nFor more information")
        .next()
        .unwrap_or(text);
    text.trim_end().to_string()
}

/// Runs `command` (one of [`TABLE_COMMANDS`]) with `flags` as the command line would
/// (`["--nf", "200", "--phi0", "0.05,0.1"]`), on `vehicle` instead of `--config` and
/// `--param` where one is given, and returns its tables. `progress` hears of its phases;
/// `cancel` stops it at the next chunk boundary with [`QcarError::Interrupted`].
pub fn run_tables(
    command: &str,
    flags: &[String],
    vehicle: Option<VehicleParams>,
    progress: &dyn StudyProgress,
    cancel: &Cancel,
) -> Result<StudyTables, ApiError> {
    if !TABLE_COMMANDS.contains(&command) {
        return Err(ApiError::Usage(format!(
            "no study called {command:?} runs as data (the ones that do: {})",
            TABLE_COMMANDS.join(", ")
        )));
    }
    let argv = ["qcar", "--quiet", command]
        .into_iter()
        .map(String::from)
        .chain(flags.iter().cloned());
    let cli = Cli::try_parse_from(argv).map_err(|e| ApiError::Usage(usage_text(&e)))?;
    let out = Console::new(true).with_max_memory(cli.max_memory);
    let open = |engine: &super::engine::EngineArgs| -> Result<Engine, ApiError> {
        engine.validate()?;
        Ok(with_flags(&[], || Engine::open(&engine.options()))?)
    };
    let tables = match cli.command {
        Command::Ensemble(mut args) => {
            args.vehicle.recorded = vehicle.or(args.vehicle.recorded);
            let (ens, run) = crate::cli::ensemble::checked(&args, &out)?;
            let engine = open(&args.engine)?;
            let result = with_flags(&crate::cli::ensemble::FLAGS, || {
                engine.ensemble(&ens, &run, progress, cancel)
            })?;
            use crate::studies::ensemble::{members_table, strobe_points_table};
            Ok(StudyTables {
                tables: vec![
                    ("members", members_table(&ens, &result, run.tangents)),
                    ("strobe", strobe_points_table(&result)),
                ],
                backend: engine.backend().describe(),
                vehicle: ens.vehicles[0],
                notes: Vec::new(),
            })
        }
        Command::Sweep(mut args) => {
            args.vehicle.recorded = vehicle.or(args.vehicle.recorded);
            let spec = super::sweep::checked(&args, None, &out)?;
            let engine = open(&args.engine)?;
            let result = with_flags(&super::sweep::FLAGS, || {
                engine.sweep(&spec, progress, cancel)
            })?;
            let explained = super::sweep::explained(&spec, &result)?;
            let mut tables = vec![
                ("sweep", result.table()),
                (
                    "jumps",
                    crate::studies::explain::jumps_table(&result.jumps, &explained),
                ),
            ];
            if args.explain {
                // The branches the jumps leave and land on, as the command's _branch.csv
                // and _events.csv.
                cancel.check()?;
                let (branches, _) = with_flags(&super::sweep::FLAGS, || {
                    crate::studies::explain::jump_branches(&spec, &result)
                })?;
                let refs: Vec<&crate::studies::continuation::Branch> = branches.iter().collect();
                use crate::studies::continuation::{branch_table, events_table};
                tables.push(("branch", branch_table(&refs)));
                tables.push(("events", events_table(&refs)));
            }
            Ok(StudyTables {
                tables,
                backend: engine.backend().describe(),
                vehicle: spec.vehicle,
                notes: Vec::new(),
            })
        }
        Command::Map(mut args) => {
            args.vehicle.recorded = vehicle.or(args.vehicle.recorded);
            let (spec, cells) = super::map::checked(&args, None, &out)?;
            let engine = open(&args.engine)?;
            let result = with_flags(&super::map::FLAGS, || {
                engine.map(&spec, cells, progress, cancel)
            })?;
            use crate::studies::map::{attractors_table, cells_table};
            Ok(StudyTables {
                tables: vec![
                    ("cells", cells_table(&spec, &result)),
                    ("attractors", attractors_table(&spec, &result)),
                ],
                backend: engine.backend().describe(),
                vehicle: spec.vehicle,
                notes: Vec::new(),
            })
        }
        Command::Basin(mut args) => {
            args.vehicle.recorded = vehicle.or(args.vehicle.recorded);
            let (spec, pixels) = super::basin::checked(&args, None, &out)?;
            if pixels.len() != spec.pixel_count() {
                return Err(ApiError::Usage(
                    "a basin runs as data whole (no --shard)".into(),
                ));
            }
            let engine = open(&args.engine)?;
            let result = with_flags(&super::basin::FLAGS, || {
                engine.basin(&spec, progress, cancel)
            })?;
            Ok(StudyTables {
                tables: vec![
                    ("pixels", result.pixels_table(&spec)),
                    ("attractors", result.attractors_table()),
                ],
                backend: engine.backend().describe(),
                vehicle: spec.vehicle,
                notes: Vec::new(),
            })
        }
        Command::Road(mut args) => {
            args.vehicle.recorded = vehicle.or(args.vehicle.recorded);
            let (spec, _) = super::road::checked(&args, None, &out)?;
            super::road::check_size(&args, &spec, &out)?;
            let engine = open(&args.engine)?;
            let result = with_flags(&super::road::FLAGS, || engine.road(&spec, progress, cancel))?;
            Ok(StudyTables {
                tables: vec![
                    ("members", result.members_table()),
                    ("summary", result.summary_table()),
                ],
                backend: engine.backend().describe(),
                vehicle: spec.vehicle,
                notes: Vec::new(),
            })
        }
        Command::Folds(mut args) => {
            args.vehicle.recorded = vehicle.or(args.vehicle.recorded);
            let spec = crate::cli::folds::checked(&args)?;
            let engine = Engine::cpu()?;
            let result = with_flags(&crate::cli::folds::FLAGS, || {
                engine.folds(&spec, progress, cancel)
            })?;
            Ok(StudyTables {
                tables: vec![
                    ("curves", result.curves_table()),
                    ("cusps", result.cusps_table()),
                ],
                backend: "reference (continuation)".into(),
                vehicle: spec.vehicle,
                notes: Vec::new(),
            })
        }
        Command::Modes(mut args) => {
            args.vehicle.recorded = vehicle.or(args.vehicle.recorded);
            let params = args.vehicle.resolve()?;
            let modes = crate::model::linear::modes(&params)?;
            Ok(StudyTables {
                tables: vec![("modes", crate::studies::table::modes_table(&modes))],
                backend: "closed form".into(),
                vehicle: params,
                notes: Vec::new(),
            })
        }
        Command::Strobe(mut args) => {
            args.vehicle.recorded = vehicle.or(args.vehicle.recorded);
            let (spec, _) = crate::cli::strobe::checked(&args)?;
            let engine = open(&args.engine)?;
            let members = with_flags(&crate::cli::strobe::FLAGS, || {
                engine.strobe(&spec, progress, cancel)
            })?;
            Ok(StudyTables {
                tables: vec![(
                    "strobe",
                    crate::studies::strobe::strobe_table(&members, args.skip),
                )],
                backend: engine.backend().describe(),
                vehicle: spec.vehicle,
                notes: Vec::new(),
            })
        }
        Command::Simulate(mut args) => {
            args.vehicle.recorded = vehicle.or(args.vehicle.recorded);
            let spec = crate::cli::simulate::checked(&args)?;
            check_rows(&out, &spec)?;
            let engine = Engine::cpu()?;
            let run = with_flags(&crate::cli::simulate::FLAGS, || {
                engine.simulate(&spec, progress, cancel)
            })?;
            use crate::studies::simulate::{strobe_points_table, summary_table};
            Ok(StudyTables {
                tables: vec![
                    ("trajectory", run.table),
                    ("strobe", strobe_points_table(&run.strobe)),
                    ("summary", summary_table(&spec, &run.simulation)),
                ],
                backend: "reference (f64)".into(),
                vehicle: spec.vehicle,
                notes: Vec::new(),
            })
        }
        Command::Orbit(mut args) => {
            args.vehicle.recorded = vehicle.or(args.vehicle.recorded);
            let spec = crate::cli::orbit::checked(&args)?;
            let orbit = with_flags(&crate::cli::orbit::FLAGS, || {
                Engine::cpu()?.orbit(&spec, cancel)
            })?;
            Ok(StudyTables {
                tables: vec![("orbit", orbit.table())],
                backend: "reference (f64)".into(),
                vehicle: spec.vehicle,
                notes: Vec::new(),
            })
        }
        Command::Continue(mut args) => {
            args.vehicle.recorded = vehicle.or(args.vehicle.recorded);
            let (specs, search) = crate::cli::continuation::checked(&args)?;
            // As the command does: the multistart on the CPU engine.
            let engine = Engine::cpu()?;
            let (continued, found) = with_flags(&crate::cli::continuation::FLAGS, || {
                engine.continuation(&specs, search.as_ref(), progress, cancel)
            })?;
            let branches: Vec<&crate::studies::continuation::Branch> = continued
                .iter()
                .flat_map(crate::output::continuation::with_doubled)
                .collect();
            use crate::studies::continuation::{attractors_table, branch_table, events_table};
            let mut tables = vec![
                ("branch", branch_table(&branches)),
                ("events", events_table(&branches)),
            ];
            if search.is_some() {
                let parameter = &specs[0].parameter;
                tables.push(("attractors", attractors_table(&found, parameter)));
            }
            Ok(StudyTables {
                tables,
                backend: engine.backend().describe(),
                vehicle: specs[0].vehicle,
                notes: Vec::new(),
            })
        }
        _ => Err(ApiError::Usage(format!(
            "no study called {command:?} runs as data"
        ))),
    };
    tables.map(StudyTables::with_notes)
}

/// Checks that a simulation's trajectory, kept in memory (9 numbers a row) with its
/// stroboscopic points, fits the memory limit: the command streams its rows to a file.
fn check_rows(
    out: &Console,
    spec: &crate::studies::simulate::SimulateSpec,
) -> Result<(), ApiError> {
    let rows = with_flags(&crate::cli::simulate::FLAGS, || spec.rows())?;
    let bytes = rows.saturating_mul(9 * 8).saturating_add(spec.kept_bytes());
    out.check_memory(
        bytes,
        format!("{rows} trajectory rows x 72 B, and the stroboscopic points (raise every=)"),
    )?;
    Ok(())
}

/// The vehicle that the vehicle flags `flags` (`--config`, `--param`, `--contact`)
/// describe, checked as every command checks it.
pub fn vehicle(flags: &[String]) -> Result<VehicleParams, ApiError> {
    let argv = ["qcar", "params"]
        .into_iter()
        .map(String::from)
        .chain(flags.iter().cloned());
    let cli = Cli::try_parse_from(argv).map_err(|e| ApiError::Usage(usage_text(&e)))?;
    match cli.command {
        Command::Params(args) => Ok(args.vehicle.resolve()?),
        _ => Err(ApiError::Usage("not the params command".into())),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn parsed(argv: &[&str]) -> Command {
        match Cli::try_parse_from(argv) {
            Ok(cli) => cli.command,
            Err(e) => panic!("{argv:?}: {e}"),
        }
    }

    /// Each specification's `Default` is what its command builds from no flags: the
    /// library's defaults and the command line's cannot drift apart.
    #[test]
    fn the_specs_defaults_are_the_commands_without_flags() {
        let out = Console::new(true);
        let Command::Sweep(a) = parsed(&["qcar", "sweep"]) else {
            unreachable!()
        };
        let sweep = crate::cli::sweep::checked(&a, None, &out).map_err(|e| e.to_string());
        assert_eq!(sweep, Ok(crate::studies::sweep::SweepSpec::default()));
        let Command::Map(a) = parsed(&["qcar", "map"]) else {
            unreachable!()
        };
        let map = crate::cli::map::checked(&a, None, &out).map_err(|e| e.to_string());
        let whole = 0..crate::studies::map::MapSpec::default().cell_count();
        assert_eq!(map, Ok((crate::studies::map::MapSpec::default(), whole)));
        let Command::Basin(a) = parsed(&["qcar", "basin"]) else {
            unreachable!()
        };
        let basin = crate::cli::basin::checked(&a, None, &out).map_err(|e| e.to_string());
        let spec = crate::studies::basin::BasinSpec::default();
        assert_eq!(basin, Ok((spec.clone(), 0..spec.pixel_count())));
        let Command::Folds(a) = parsed(&["qcar", "folds"]) else {
            unreachable!()
        };
        let folds = crate::cli::folds::checked(&a).map_err(|e| e.to_string());
        assert_eq!(folds, Ok(crate::studies::folds::FoldSpec::default()));
        let Command::Road(a) = parsed(&["qcar", "road"]) else {
            unreachable!()
        };
        let road = crate::cli::road::checked(&a, None, &out).map(|(spec, _)| spec);
        assert_eq!(
            road.map_err(|e| e.to_string()),
            Ok(crate::studies::road::RoadSpec::default())
        );
        let Command::Ensemble(a) = parsed(&["qcar", "ensemble"]) else {
            unreachable!()
        };
        let ensemble = crate::cli::ensemble::checked(&a, &out).map_err(|e| e.to_string());
        let spec = crate::studies::ensemble::EnsembleSpec::default();
        let members = spec.members().map_err(|e| e.to_string());
        // (Not assert_eq: 4096 members would fill the log.)
        assert!(
            ensemble == members.map(|m| (m, spec.run)),
            "ensemble defaults"
        );
        let Command::Simulate(a) = parsed(&["qcar", "simulate"]) else {
            unreachable!()
        };
        let simulate = crate::cli::simulate::checked(&a).map_err(|e| e.to_string());
        assert_eq!(
            simulate,
            Ok(crate::studies::simulate::SimulateSpec::default())
        );
        let Command::Strobe(a) = parsed(&["qcar", "strobe"]) else {
            unreachable!()
        };
        let strobe = crate::cli::strobe::checked(&a).map(|(spec, _)| spec);
        assert_eq!(
            strobe.map_err(|e| e.to_string()),
            Ok(crate::studies::strobe::StrobeSpec::default())
        );
        let Command::Orbit(a) = parsed(&["qcar", "orbit"]) else {
            unreachable!()
        };
        let orbit = crate::cli::orbit::checked(&a).map_err(|e| e.to_string());
        assert_eq!(orbit, Ok(crate::studies::orbit::OrbitSpec::default()));
        let Command::Continue(a) = parsed(&["qcar", "continue"]) else {
            unreachable!()
        };
        let continued = crate::cli::continuation::checked(&a).map_err(|e| e.to_string());
        let spec = crate::studies::continuation::ContinuationSpec::default();
        assert_eq!(
            continued.map(|(specs, search)| (specs, search.is_none())),
            Ok((vec![spec], true))
        );
    }

    /// Flags in, tables out: the same rows as the library's own run, and bad flags refused
    /// with the command line's message before any work.
    #[test]
    fn a_sweep_runs_as_tables_and_bad_flags_are_refused() {
        let flags: Vec<String> = ["--nf", "12", "--phi0", "0.05", "--backend", "cpu"]
            .map(String::from)
            .to_vec();
        let cancel = Cancel::new();
        let progress = crate::backend::NoProgress;
        let got = run_tables("sweep", &flags, None, &progress, &cancel).map_err(|e| e.message());
        let Ok(got) = got else { panic!("{got:?}") };
        let names: Vec<&str> = got.tables.iter().map(|(n, _)| *n).collect();
        assert_eq!(names, ["sweep", "jumps"]);
        let spec = crate::studies::sweep::SweepSpec {
            frequencies: crate::ensemble::axis("f", "nf", 0.3, 30.0, 12, true).unwrap_or_default(),
            ..Default::default()
        };
        let engine = Engine::cpu().map_err(|e| e.to_string());
        let Ok(engine) = engine else {
            panic!("{engine:?}")
        };
        let own = engine.sweep(&spec, &progress, &cancel).map(|r| r.table());
        assert_eq!(own.map_err(|e| e.to_string()), Ok(got.tables[0].1.clone()));

        let bad = ["--nf", "0"].map(String::from);
        let e = run_tables("sweep", &bad, None, &progress, &cancel);
        assert!(
            matches!(&e, Err(e) if e.is_input_error() && e.message() == "invalid --nf = 0: must be >= 1")
        );
        let e = run_tables("sweep", &["--bogus".to_string()], None, &progress, &cancel);
        assert!(matches!(&e, Err(ApiError::Usage(m)) if m.contains("'--bogus'")));
        // A cancelled token stops the run before its first chunk.
        cancel.cancel();
        let e = run_tables("sweep", &flags, None, &progress, &cancel);
        assert!(matches!(&e, Err(e) if e.is_interrupted()), "{e:?}");
    }
}
