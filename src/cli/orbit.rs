//! `qcar orbit`: a periodic orbit by Newton's method, and its Floquet multipliers.

use std::path::PathBuf;

use clap::Args;

use super::engine::provenance;
use super::flags::with_flags;
use super::{Console, VehicleArgs, parse_state};
use crate::ensemble::Precision;
use crate::error::Result;
use crate::model::{Excitation, OBSERVABLE_COLUMNS, State};
use crate::output::orbit::write_orbit;
use crate::studies::orbit::{OrbitSpec, find_orbit};

/// Arguments of `qcar orbit`.
#[derive(Debug, Args)]
pub struct OrbitArgs {
    /// Forcing frequency, Hz [default: 1.86 times the body mode to two digits, 1 Hz for the
    /// paper's vehicle].
    #[arg(long, value_parser = super::units::frequency, value_name = "HZ")]
    pub f: Option<f64>,
    /// Ground amplitude, m.
    #[arg(long, value_parser = super::units::length, value_name = "M", default_value_t = 0.05)]
    pub phi0: f64,
    /// Where Newton's method starts, x1,v1,x2,v2 (m, m/s); default: the state settled by
    /// integrating from rest.
    #[arg(long, value_name = "X1,V1,X2,V2", value_parser = parse_state, allow_hyphen_values = true)]
    pub y0: Option<State>,
    /// Period of the orbit, in forcing periods (a fixed point of P^K).
    #[arg(long, value_name = "K", default_value_t = 1)]
    pub period: usize,
    /// RK4 steps per forcing period (default: max(400, ceil(60 f_fast / f)) with f_fast the
    /// fastest mode of the orbit's tangent stiffness).
    #[arg(long, value_name = "N")]
    pub steps_per_period: Option<u64>,
    /// Output file (one file, one row): the fixed point, amplitudes and multipliers (`-`:
    /// standard output).
    #[arg(long, value_name = "FILE.csv")]
    pub out: Option<PathBuf>,
    #[command(flatten)]
    pub vehicle: VehicleArgs,
}

pub(super) const FLAGS: [(&str, &str); 5] = [
    ("f", "--f"),
    ("phi0", "--phi0"),
    ("y0", "--y0"),
    ("period", "--period"),
    ("steps_per_period", "--steps-per-period"),
];

/// The orbit `args` ask for, checked: every check of the command, before any work.
pub(crate) fn checked(args: &OrbitArgs) -> Result<OrbitSpec> {
    with_flags(&FLAGS, || {
        let vehicle = args.vehicle.resolve()?;
        let spec = OrbitSpec {
            vehicle,
            excitation: Excitation {
                phi0: args.phi0,
                f: match args.f {
                    Some(f) => f,
                    None => super::mode_frequency(
                        &vehicle,
                        super::ModeOf::Body,
                        super::ORBIT_OVER_BODY,
                    )?,
                },
            },
            period: args.period,
            y0: args.y0,
            steps_per_period: args
                .steps_per_period
                .map(|n| crate::integrate::checked_steps_per_period("steps_per_period", n))
                .transpose()?,
        };
        spec.validate()?;
        Ok(spec)
    })
}

/// Runs `qcar orbit`.
pub fn orbit(args: &OrbitArgs, out: &Console) -> Result<()> {
    let outputs: Vec<_> = args.out.iter().map(|p| ("--out", p.clone())).collect();
    let out = &out.with_stdout_taken(super::writes_stdout(&outputs));
    let spec = checked(args)?;
    super::check_outputs(outputs)?;
    let o = with_flags(&FLAGS, || find_orbit(&spec))?;
    let y = o.fixed_point;
    out.say(format!(
        "period-{} orbit at f = {} Hz, phi0 = {} m (N = {} steps per period, {} Newton iterations, residual {:.1e})",
        o.period, o.excitation.f, o.excitation.phi0, o.steps_per_period, o.iterations, o.residual
    ));
    out.say(format!(
        "fixed point: x1 = {:.9e} m, v1 = {:.9e} m/s, x2 = {:.9e} m, v2 = {:.9e} m/s",
        y[0], y[1], y[2], y[3]
    ));
    let amps = o.amplitudes();
    let names: Vec<String> = OBSERVABLE_COLUMNS
        .iter()
        .zip(amps)
        .map(|((n, u), a)| {
            let unit = crate::output::meta::column_unit(&format!("{n}_{u}"));
            format!("{n} {a:.6e} {unit}")
        })
        .collect();
    out.say(format!("amplitudes: {}", names.join(", ")));
    for (k, m) in o.multipliers.iter().enumerate() {
        out.say(format!(
            "mu{} = {:+.9e} {:+.9e}i   |mu| = {:.9e}, arg = {:+.3} deg",
            k + 1,
            m.re,
            m.im,
            m.norm(),
            m.arg().to_degrees()
        ));
    }
    use crate::studies::orbit::Stability;
    out.say(match o.stability() {
        Stability::Stable => format!("stable: max |mu| = {:.9e}", o.max_abs_multiplier()),
        Stability::Unstable => format!("unstable: max |mu| = {:.9e}", o.max_abs_multiplier()),
        Stability::Neutral => format!(
            "neutral: max |mu| = {:.9e}, within {:.1e} of 1 (the integration's error, from Liouville's formula below): neither stable nor unstable to this accuracy",
            o.max_abs_multiplier(),
            o.neutral_tolerance()
        ),
    });
    let airborne =
        spec.vehicle.contact == crate::model::Contact::Unilateral && o.contact_lost_fraction > 0.0;
    out.say(format!(
        "Liouville: det DP = {:.9e}, {} = {:.9e} (relative difference {:.1e}, {})",
        o.det_monodromy,
        if airborne {
            "exp(integral of the trace; bt counts only in contact)"
        } else {
            "exp(-(bs/M + (bs+bt)/m) K T)"
        },
        o.liouville,
        (o.det_monodromy / o.liouville - 1.0).abs(),
        if airborne {
            "RK4 truncation and the airborne time sampled at the steps"
        } else {
            "RK4 truncation"
        }
    ));
    if airborne {
        // The flow is piecewise smooth: the monodromy is the product of the pieces'
        // flows (the right-hand side is continuous, so no saltation at the switches).
        out.say(
            "with lift-off the Jacobian jumps at each switch: the multipliers are those of the \
             piecewise flow (continuous right-hand side, no saltation term), and RK4 is second \
             order across the switches (raise --steps-per-period to check them)",
        );
    }
    super::report_contact(
        out,
        &spec.vehicle,
        [(o.excitation.f, o.contact_lost_fraction)],
    );
    if let Some(path) = &args.out {
        let meta = provenance(Some(&spec.vehicle), None, Some(Precision::F64), None);
        let written = write_orbit(path, &o, &meta)?;
        out.say(format!("wrote {}", written.display()));
    }
    Ok(())
}
