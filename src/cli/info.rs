//! `qcar modes` and `qcar params`: information about the model, no integration.

use clap::Args;

use super::{Console, VehicleArgs};
use crate::error::Result;
use crate::integrate::{DEFAULT_MIN_STEPS_PER_PERIOD, default_steps_per_period};
use crate::model::dimensionless::GROUP_NAMES;
use crate::model::{Dimensionless, Excitation, VEHICLE_PARAM_NAMES, VEHICLE_PARAM_UNITS, linear};

/// Arguments of `qcar modes`.
#[derive(Debug, Args)]
pub struct ModesArgs {
    /// Print CSV (mode,f_undamped_hz,f_damped_hz,zeta) instead of a table.
    #[arg(long)]
    pub csv: bool,
    #[command(flatten)]
    pub vehicle: VehicleArgs,
}

/// Arguments of `qcar params`.
#[derive(Debug, Args)]
pub struct ParamsArgs {
    /// Forcing frequency, Hz: also print the dimensionless groups at this frequency.
    #[arg(long, value_parser = super::units::frequency, value_name = "HZ")]
    pub f: Option<f64>,
    /// Ground amplitude, m (enters the group I).
    #[arg(long, value_parser = super::units::length, value_name = "M", default_value_t = 0.05, requires = "f")]
    pub phi0: f64,
    #[command(flatten)]
    pub vehicle: VehicleArgs,
}

const PARAM_MEANINGS: [&str; 9] = [
    "body (quarter-vehicle) mass",
    "wheel mass",
    "suspension linear stiffness",
    "suspension damping",
    "suspension cubic stiffness",
    "tyre linear stiffness",
    "tyre damping",
    "tyre cubic stiffness",
    "gravitational acceleration (sets the wheel load (M + m) g)",
];

/// Prints the linear modes.
pub fn modes(args: &ModesArgs, out: &Console) -> Result<()> {
    let params = args.vehicle.resolve()?;
    let modes = linear::modes(&params)?;
    if args.csv {
        let table = crate::studies::table::modes_table(&modes);
        out.say(table.names().join(","));
        for r in 0..table.rows() {
            out.say(crate::output::csv_out::row_cells(&table, r).join(","));
        }
        return Ok(());
    }
    out.say(format!(
        "{:<6} {:>15} {:>15} {:>9}   mode shape |x1| : |x2| (phase of x2 vs x1)",
        "mode", "f_undamped [Hz]", "f_damped [Hz]", "zeta"
    ));
    for m in &modes {
        let [x1, x2] = m.shape;
        let phase = (x2 / x1).arg().to_degrees();
        out.say(format!(
            "{:<6} {:>15.6} {:>15.6} {:>9.6}   {:.4} : {:.4} ({:+.1} deg)",
            m.name,
            m.f_undamped_hz,
            m.f_damped_hz,
            m.zeta,
            x1.norm(),
            x2.norm(),
            phase
        ));
    }
    Ok(())
}

/// Prints the SI parameters and, with `--f`, the dimensionless groups.
pub fn params(args: &ParamsArgs, out: &Console) -> Result<()> {
    super::flags::with_flags(&[("f", "--f"), ("phi0", "--phi0")], || {
        print_params(args, out)
    })
}

fn print_params(args: &ParamsArgs, out: &Console) -> Result<()> {
    let params = args.vehicle.resolve()?;
    let exc = args.f.map(|f| Excitation { phi0: args.phi0, f });
    if let Some(e) = &exc {
        e.validate()?;
    }
    out.say(format!(
        "{:<8} {:>14} {:<7} meaning",
        "name", "value", "unit"
    ));
    for ((name, value), (unit, meaning)) in VEHICLE_PARAM_NAMES
        .iter()
        .zip(params.values())
        .zip(VEHICLE_PARAM_UNITS.iter().zip(PARAM_MEANINGS))
    {
        out.say(format!("{name:<8} {value:>14} {unit:<7} {meaning}"));
    }
    out.say(format!(
        "{:<8} {:>14} {:<7} tyre contact (--contact smooth|unilateral)",
        "contact",
        params.contact.label(),
        ""
    ));
    out.say("");
    out.say(format!(
        "static wheel load W = (m_body + m_wheel) g = {:.6} N",
        params.wheel_load()
    ));
    let f_fast = linear::fastest_mode_hz(&params)?;
    out.say("");
    out.say(format!("fastest linear mode f_fast = {f_fast:.6} Hz"));
    out.say(format!(
        "default steps per period: N = max({DEFAULT_MIN_STEPS_PER_PERIOD}, ceil(60 f_fast / f))"
    ));
    let Some(exc) = exc else {
        return Ok(());
    };
    let dimless = Dimensionless::from_si(&params, &exc)?;
    let n = default_steps_per_period(&params, exc.f, DEFAULT_MIN_STEPS_PER_PERIOD)?;
    out.say("");
    out.say(format!(
        "at f = {} Hz, phi0 = {} m: N = {n}, T = {} s, L = sqrt(k_s/|e_s|) = {} m",
        exc.f, exc.phi0, dimless.period, dimless.length
    ));
    for (name, value) in GROUP_NAMES.iter().zip(dimless.groups.values()) {
        out.say(format!("{name:<6} {value:>16.8}"));
    }
    Ok(())
}
