//! `qcar paper`: regenerates the paper's study into one folder.

use std::path::PathBuf;

use clap::Args;

use super::engine::EngineArgs;
use super::study::StudyBar;
use crate::error::Result;
use crate::studies::paper::run_paper;

/// Arguments of `qcar paper`.
#[derive(Debug, Args)]
pub struct PaperArgs {
    /// Folder for the figures, their CSV and report.md (created if missing).
    #[arg(long, value_name = "DIR", default_value = "paper")]
    pub out: PathBuf,
    #[command(flatten)]
    pub engine: EngineArgs,
}

/// Runs `qcar paper`.
pub fn paper(args: &PaperArgs) -> Result<()> {
    let selected = args.engine.open()?;
    let start = std::time::Instant::now();
    // Sweeps, peak refinements and the hysteresis scans, in settled members.
    let bar = StudyBar::new(2 * 150 * 2 + 2 * 33 * 2 + 2 * 36 * 2 * (14 + 12));
    let s = run_paper(selected.backend.as_ref(), &args.out, &bar)?;
    bar.finish();
    println!(
        "body peak {:.4} Hz (amp x1/phi0 {:.3}), wheel peak {:.3} Hz (amp x2/phi0 {:.3})",
        s.body_peak.f, s.body_peak.height, s.wheel_peak.f, s.wheel_peak.height
    );
    println!(
        "phi0 = 0.05 m: {} jumps, up and down sweeps agree to {:.1e}",
        s.jumps, s.up_down_difference
    );
    println!(
        "1 Hz: stroboscopic period {}, transient {} periods to 1e-3 (the paper: 4T; off-grid sampling gives {})",
        s.period.map_or("none".into(), |p| p.to_string()),
        s.transient.0.map_or("-".into(), |t| t.to_string()),
        s.off_grid_period.map_or("none".into(), |p| p.to_string())
    );
    for h in &s.hysteresis {
        match h.onset {
            Some((a, lo, hi)) => println!(
                "{} resonance: hysteresis from phi0 = {a:.3} m (window {lo:.3}-{hi:.3} Hz)",
                h.name
            ),
            None => println!(
                "{} resonance: no hysteresis in the scanned amplitudes",
                h.name
            ),
        }
    }
    println!(
        "wrote {} files and {} in {:.0} s",
        s.files.len(),
        s.report.display(),
        start.elapsed().as_secs_f64()
    );
    Ok(())
}
