//! `qcar road`: ride comfort and road holding over (road realisation, speed) members.

use std::path::PathBuf;

use clap::Args;

use super::engine::{Bar, EngineArgs, provenance};
use super::flags::with_flags;
use super::study::{PlotArgs, prefix_of};
use super::{Console, VehicleArgs};
use crate::error::{QcarError, Result, number};
use crate::model::comfort::comfort_words;
use crate::model::road::{DEFAULT_SPACING, class_gd0};
use crate::output::prefixed;
use crate::output::road::{RoadFiles, SpeedUnit, read_profile, write_road};
use crate::studies::road::{RoadSource, RoadSpec, RunLength, prepare_road, run_road};

/// Arguments of `qcar road`.
#[derive(Debug, Args)]
pub struct RoadArgs {
    /// ISO 8608 road class, A (best) to H (worst).
    #[arg(long, value_name = "A-H", default_value = "C", conflicts_with_all = ["gd0", "bump", "profile"])]
    pub class: String,
    /// A custom road level instead of a class: Gd(n0) at n0 = 0.1 cycles/m, m^3.
    #[arg(long, value_name = "M3", conflicts_with_all = ["bump", "profile"])]
    pub gd0: Option<f64>,
    /// Seed of the random roads' phases: the same seed draws the same roads everywhere.
    #[arg(long, default_value_t = 1, conflicts_with_all = ["bump", "profile"])]
    pub seed: u64,
    /// Independent road realisations (members per speed).
    #[arg(long, value_name = "R", default_value_t = 8, conflicts_with_all = ["bump", "profile"])]
    pub realizations: usize,
    /// Harmonics per realisation, on bins of equal width in ln n over 0.011..2.83
    /// cycles/m (2048 resolve the body mode's half-power band at every speed).
    #[arg(long, value_name = "K", default_value_t = 2048, conflicts_with_all = ["bump", "profile"])]
    pub harmonics: usize,
    /// A half-sine obstacle instead of a random road: height H (m; negative: a pothole)
    /// and length L (m), met 2 m after the start.
    #[arg(
        long,
        value_name = "H,L",
        allow_hyphen_values = true,
        conflicts_with = "profile"
    )]
    pub bump: Option<String>,
    /// A measured profile instead: a CSV with columns x_m, z_m (x rising, points at most
    /// 0.5 m apart).
    #[arg(long, value_name = "FILE.csv")]
    pub profile: Option<PathBuf>,
    /// Speeds, m/s or with a unit: a list (10,20,30, or 36km/h,72km/h) or a range
    /// FROM:TO:COUNT (5:30:6, or 20km/h:120km/h:6).
    #[arg(long, value_name = "V,V,...|FROM:TO:COUNT", default_value = "10,20,30")]
    pub speed: String,
    /// Recorded distance per member, m [default: 1000; an obstacle: 30].
    #[arg(long, value_parser = super::units::length, value_name = "M", conflicts_with = "duration")]
    pub distance: Option<f64>,
    /// Recorded duration per member instead, s.
    #[arg(long, value_parser = super::units::duration, value_name = "S")]
    pub duration: Option<f64>,
    /// Seconds skipped before recording [default: five decay times of the vehicle's
    /// slowest-decaying mode (25 s for the case study); 0 for an obstacle].
    #[arg(long, value_parser = super::units::duration, value_name = "S")]
    pub transient: Option<f64>,
    /// Road table spacing, m.
    #[arg(long, value_parser = super::units::length, value_name = "M", default_value_t = DEFAULT_SPACING)]
    pub spacing: f64,
    /// Output prefix: <prefix>_members.csv, <prefix>_summary.csv and the plot <prefix>.png.
    #[arg(long, value_name = "PREFIX", default_value = "road")]
    pub out: PathBuf,
    #[command(flatten)]
    pub plot: PlotArgs,
    #[command(flatten)]
    pub vehicle: VehicleArgs,
    #[command(flatten)]
    pub engine: EngineArgs,
}

pub(super) const FLAGS: [(&str, &str); 11] = [
    ("class", "--class"),
    ("gd0", "--gd0"),
    ("realizations", "--realizations"),
    ("harmonics", "--harmonics"),
    ("bump", "--bump"),
    ("speed", "--speed"),
    ("distance", "--distance"),
    ("duration", "--duration"),
    ("transient", "--transient"),
    ("spacing", "--spacing"),
    ("profile", "--profile"),
];

/// `10,20,30` or `FROM:TO:COUNT`, each speed a number in m/s or with its unit
/// (`80km/h`, `22.2m/s`, `50mph`; `60km/h:120km/h:7`). Returns the speeds, m/s, and
/// the first unit written (none where every one is a plain number).
fn parse_speeds(text: &str) -> Result<(Vec<f64>, Option<SpeedUnit>)> {
    let bad = |why: String| QcarError::invalid("speed", text, why);
    let mut written = None;
    let mut speed = |v: &str| -> Result<f64> {
        let (v, unit) = super::units::speed(v)
            .map_err(|why| bad(format!("a list or a range of speeds, each {why}")))?;
        if let (None, Some((name, m_s))) = (written, unit) {
            written = Some(SpeedUnit { name, m_s });
        }
        Ok(v)
    };
    if let Some((from, rest)) = text.split_once(':') {
        let (to, count) = rest.split_once(':').ok_or_else(|| {
            bad("a list V,V,... or a range FROM:TO:COUNT (m/s, or e.g. 80km/h)".into())
        })?;
        let (from, to) = (speed(from)?, speed(to)?);
        let count: usize = count
            .trim()
            .parse()
            .map_err(|_| bad("FROM:TO:COUNT with a whole COUNT >= 2".into()))?;
        if !(2..=10_000).contains(&count) || from.is_nan() || to.is_nan() || to <= from {
            return Err(bad("FROM < TO and 2 <= COUNT <= 10000".into()));
        }
        let speeds = (0..count)
            .map(|i| from + (to - from) * i as f64 / (count - 1) as f64)
            .collect();
        return Ok((speeds, written));
    }
    let speeds = text.split(',').map(&mut speed).collect::<Result<_>>()?;
    Ok((speeds, written))
}

/// Plain speeds above this, m/s (144 km/h), are noted as read in m/s: `--speed 80` is
/// 288 km/h, more likely meant as 80 km/h.
const PLAIN_SPEED_NOTE: f64 = 40.0;

/// `H,L`.
fn parse_bump(text: &str) -> Result<(f64, f64)> {
    let bad = || QcarError::invalid("bump", text, "H,L: height and length, m");
    let (h, l) = text.split_once(',').ok_or_else(bad)?;
    Ok((
        h.trim().parse().map_err(|_| bad())?,
        l.trim().parse().map_err(|_| bad())?,
    ))
}

/// The road study the flags (or a sidecar's `recorded` settings) describe, checked, and
/// the unit its speeds were given in (for the figure's axis; m/s for plain numbers).
pub(crate) fn checked(
    args: &RoadArgs,
    recorded: Option<RoadSpec>,
    out: &Console,
) -> Result<(RoadSpec, SpeedUnit)> {
    // The figure's speed axis in the unit the speeds were given in (m/s for plain numbers).
    let mut speed_unit = SpeedUnit::default();
    let spec = with_flags(&FLAGS, || {
        let source = match (&args.bump, &args.profile, args.gd0) {
            (Some(b), _, _) => {
                let (height, length) = parse_bump(b)?;
                RoadSource::Bump { height, length }
            }
            (None, Some(path), _) => {
                let (xs, zs) = read_profile(path).map_err(super::input_flag("--profile"))?;
                RoadSource::Profile { xs, zs }
            }
            (None, None, gd0) => RoadSource::Iso {
                gd0: match gd0 {
                    Some(g) => g,
                    None => class_gd0(&args.class)?,
                },
                class: gd0
                    .is_none()
                    .then(|| args.class.trim().to_ascii_uppercase().chars().next())
                    .flatten(),
                seed: args.seed,
                realizations: args.realizations,
                harmonics: args.harmonics,
            },
        };
        let obstacle = matches!(source, RoadSource::Bump { .. });
        let (speeds, written) = parse_speeds(&args.speed)?;
        let fastest = speeds.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        speed_unit = written.unwrap_or_default();
        if written.is_none() && fastest > PLAIN_SPEED_NOTE {
            out.note(format!(
                "note: --speed is in m/s without a unit: {} m/s is {} km/h (write {}km/h for km/h)",
                number(fastest),
                number(fastest * 3.6),
                number(fastest)
            ));
        }
        let spec = RoadSpec {
            vehicle: args.vehicle.resolve()?,
            source,
            speeds: speeds.clone(),
            length: match (args.distance, args.duration) {
                (_, Some(t)) => RunLength::Duration(t),
                (Some(d), None) => RunLength::Distance(d),
                (None, None) => RunLength::Distance(if obstacle { 30.0 } else { 1000.0 }),
            },
            transient_s: args.transient,
            spacing: args.spacing,
        };
        spec.validate()?;
        let recorded = recorded.map(|mut r| {
            if let (
                RoadSource::Profile { xs, zs },
                RoadSource::Profile {
                    xs: read_xs,
                    zs: read_zs,
                },
            ) = (&mut r.source, &spec.source)
            {
                (*xs, *zs) = (read_xs.clone(), read_zs.clone());
            }
            r
        });
        super::rerun::recorded_or(spec, recorded, RoadSpec::validate)
    })?;
    Ok((spec, speed_unit))
}

/// Refuses a road study whose tables would not fit in memory, and engine options that do
/// not fit: the checks after the outputs' and before any work.
pub(crate) fn check_size(args: &RoadArgs, spec: &RoadSpec, out: &Console) -> Result<()> {
    let tables = with_flags(&FLAGS, || spec.table_bytes())?;
    let members = spec.member_count();
    // While the roads are laid out side by side the realisations' own tables exist too,
    // and an engine keeps one more copy in its precision (the CPU in f32, the GPU's
    // upload): three times the tables at the peak, and the speeds' weights.
    let weights = with_flags(&FLAGS, || spec.weight_bytes())?;
    out.check_memory(
        tables
            .saturating_mul(3)
            .saturating_add(weights)
            .saturating_add(members as u64 * 256),
        format!(
            "{} of road tables (three copies at the peak), {} of interpolation weights, {members} members",
            crate::error::bytes(tables),
            crate::error::bytes(weights)
        ),
    )?;
    args.engine.validate()
}

/// Runs `qcar road`; with the settings a sidecar `recorded` (`qcar rerun`) instead of the
/// flags' own (a measured profile's points are read from its file again).
pub fn road(args: &RoadArgs, recorded: Option<RoadSpec>, out: &Console) -> Result<()> {
    let (spec, speed_unit) = checked(args, recorded, out)?;
    let prefix = prefix_of(&args.out);
    super::check_prefix("--out", &args.out)?;
    let figures = with_flags(&FLAGS, || args.plot.figures(&prefix, "road"))?;
    let files = RoadFiles {
        members: prefixed(&prefix, "road", "_members.csv"),
        summary: prefixed(&prefix, "road", "_summary.csv"),
        plot: figures.as_ref().map(|f| f.path("")),
        speed_unit,
    };
    super::check_outputs(files.all().into_iter().map(|p| ("--out", p)))?;
    check_size(args, &spec, out)?;
    let members = spec.member_count();
    let work = with_flags(&FLAGS, || spec.member_steps())?;
    // The members themselves are in the summary on stdout: here only the work ahead.
    out.note(format!("road: {work:.3e} RK4 member-steps to run"));
    let precision = args.engine.precision();
    let selected = args.engine.open(out)?;
    let backend = selected.backend.as_ref();
    let start = std::time::Instant::now();
    let prepared = with_flags(&FLAGS, || prepare_road(&spec, precision))?;
    let bar = Bar::new(out, prepared.plan.member_steps());
    let result = with_flags(&FLAGS, || run_road(&spec, &prepared, backend, &bar))?;
    bar.finish();
    let seed = match spec.source {
        RoadSource::Iso { seed, .. } => Some(seed),
        _ => None,
    };
    let meta =
        provenance(Some(&spec.vehicle), Some(backend), Some(precision), seed).with_study(&spec);
    write_road(&files, &result, &meta)?;
    let diverged: usize = result.summary.iter().map(|s| s.diverged).sum();
    super::flag_members(diverged as u64, 0);
    out.say(format!(
        "{members} members ({} realisation(s) x {} speed(s)), {:.0} s transient skipped, road tables {} in {:.1} s",
        spec.realizations(),
        spec.speeds.len(),
        result.transient_s,
        crate::error::bytes(result.table_bytes),
        start.elapsed().as_secs_f64()
    ));
    if let Some(rms) = result.road_rms_m {
        out.say(format!(
            "road: RMS height {:.2} mm over 0.011-2.83 cycles/m (ISO 8608)",
            1e3 * rms
        ));
    }
    for s in &result.summary {
        out.say(format!(
            "v = {} m/s: a_w = {:.3} m/s^2 ({}), body acc RMS {:.3} m/s^2, dlc {:.3}, travel RMS {:.1} mm (peak {:.1} mm), contact lost {:.1} %",
            s.speed,
            s.mean[2],
            comfort_words(s.mean[2]),
            s.mean[0],
            s.mean[4],
            1e3 * s.mean[5],
            1e3 * s.mean[6],
            100.0 * s.mean[7]
        ));
        if s.diverged > 0 {
            out.say(format!(
                "v = {} m/s: {} of {} members diverged (|x1| or |x2| beyond {} m or not finite; \
                 their rows say diverged, the means are of the {} others)",
                s.speed,
                s.diverged,
                s.diverged + s.finished,
                crate::error::number(spec.vehicle.runaway_limit()),
                s.finished
            ));
        }
    }
    super::report_contact_over(
        out,
        &spec.vehicle,
        result
            .members
            .iter()
            .map(|m| (m.speed, m.metrics.contact_lost_fraction)),
        "m/s",
    );
    for f in files.all() {
        out.say(format!("wrote {}", f.display()));
    }
    Ok(())
}
