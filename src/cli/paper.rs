//! `qcar paper`: regenerates the paper's study for a vehicle into one folder.

use std::path::PathBuf;

use clap::Args;

use super::engine::{EngineArgs, StudyBar, provenance};
use super::flags::with_flags;
use super::study::PlotArgs;
use super::{Console, VehicleArgs};
use crate::error::Result;
use crate::model::Excitation;
use crate::output::paper::write_paper;
use crate::studies::paper::{PaperSpec, run_paper, settled_members};

/// Arguments of `qcar paper`.
#[derive(Debug, Args)]
pub struct PaperArgs {
    /// Output folder (several files, created if missing): the figures, their CSV,
    /// claims.csv and report.md.
    #[arg(long, value_name = "DIR", default_value = "paper")]
    pub out: PathBuf,
    /// Ground amplitude of the case study, m.
    #[arg(long, value_parser = super::units::length, value_name = "M", default_value_t = 0.05)]
    pub phi0: f64,
    #[command(flatten)]
    pub plot: PlotArgs,
    #[command(flatten)]
    pub engine: EngineArgs,
    #[command(flatten)]
    pub vehicle: VehicleArgs,
}

const FLAGS: [(&str, &str); 1] = [("phi0", "--phi0")];

/// Runs `qcar paper`.
pub fn paper(args: &PaperArgs, out: &Console) -> Result<()> {
    let spec = with_flags(&FLAGS, || {
        let spec = PaperSpec {
            vehicle: args.vehicle.resolve()?,
            case: Excitation {
                phi0: args.phi0,
                ..Excitation::case_study()
            },
            precision: args.engine.precision(),
        };
        spec.case.validate()?;
        crate::studies::positive_amplitude("phi0", spec.case.phi0)?;
        args.engine.validate()?;
        Ok(spec)
    })?;
    // Figures are named fig2_transmission_x1.png, ... in the folder unless --plot says.
    let figures = with_flags(&FLAGS, || args.plot.figures(&args.out.join("fig"), "fig"))?;
    super::check_prefix("--out", &args.out)?;
    crate::output::target::check_folder("--out", &args.out)?;
    if let Some(f) = &figures {
        crate::output::target::check_folder(
            "--plot",
            crate::output::target::parent_of(&f.path("")),
        )?;
    }
    // Every file the study writes, checked before it runs (a user's report.md stays).
    let tables = crate::output::paper::paper_tables(&args.out, spec.vehicle.contact);
    let plots = figures
        .as_ref()
        .map(crate::output::paper::paper_figures)
        .unwrap_or_default();
    // (The folders are made by the study, checked above: where one is not there yet,
    // there is nothing in it to keep.)
    let in_existing_folder = |p: &std::path::PathBuf| {
        p.parent()
            .is_none_or(|d| d.as_os_str().is_empty() || d.is_dir())
    };
    super::check_outputs(
        tables
            .into_iter()
            .map(|p| ("--out", p))
            .chain(plots.into_iter().map(|p| (args.plot.origin(), p)))
            .filter(|(_, p)| in_existing_folder(p)),
    )?;
    let selected = args.engine.open(out)?;
    let backend = selected.backend.as_ref();
    let start = std::time::Instant::now();
    let bar = StudyBar::new(out, settled_members());
    let r = run_paper(backend, &spec, &bar)?;
    bar.finish();
    let meta = provenance(
        Some(&spec.vehicle),
        Some(backend),
        Some(spec.precision),
        None,
    );
    let files = write_paper(&args.out, &r, figures.as_ref(), &meta)?;
    super::flag_kinds(r.sweep.points.iter().map(|p| p.steady.features.kind));
    out.say(format!(
        "body peak {:.4} Hz (amp x1/phi0 {:.3}), wheel peak {:.3} Hz (amp x2/phi0 {:.3})",
        r.body_peak.f, r.body_peak.height, r.wheel_peak.f, r.wheel_peak.height
    ));
    out.say(format!(
        "phi0 = {} m: {} jumps, up and down sweeps agree to {:.1e}",
        spec.case.phi0,
        r.sweep.jumps.len(),
        r.up_down_difference
    ));
    out.say(format!(
        "{} Hz: stroboscopic period {}, transient {} periods to 1e-3 (the paper: 4T; off-grid sampling gives {})",
        spec.case.f,
        r.strobe
            .summary
            .period
            .map_or("none".into(), |p| p.to_string()),
        r.transient.0.map_or("-".into(), |t| t.to_string()),
        r.off_grid_period.map_or("none".into(), |p| p.to_string())
    ));
    for h in &r.hysteresis {
        match h.onset {
            Some((a, lo, hi)) => out.say(format!(
                "{} resonance: hysteresis from phi0 = {a:.3} m (window {}); {}",
                h.name,
                crate::output::paper::window_text(lo, hi),
                h.exact
                    .as_ref()
                    .map_or("the exact onset not located".into(), |x| format!(
                        "exactly from phi0 = {:.4} m (cusp at {:.4} Hz)",
                        x.cusp.1, x.cusp.0
                    ))
            )),
            None => out.say(format!(
                "{} resonance: no hysteresis in the scanned amplitudes",
                h.name
            )),
        }
    }
    for c in &r.claims {
        out.say(format!("claim {}: {}", c.id, c.verdict.label()));
    }
    // Each CSV has its sidecar beside it: every file in the folder is counted.
    let sidecars = files
        .files
        .iter()
        .filter(|p| p.extension().is_some_and(|e| e == "csv"))
        .count();
    out.say(format!(
        "wrote {} files ({} results and the CSVs' {sidecars} sidecars), {} and {} among them, in {:.0} s",
        files.files.len() + sidecars,
        files.files.len(),
        files.claims.display(),
        files.report.display(),
        start.elapsed().as_secs_f64()
    ));
    Ok(())
}
