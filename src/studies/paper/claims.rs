//! The paper's claims checked against the numbers: each verdict by a stated rule.

use super::scans::{has_peak, peak_of};
use super::spec::*;
use crate::analysis::PeriodOptions;
use crate::model::Contact;
use crate::studies::sweep::{Direction, SweepResult};

pub(super) fn fmt_opt(v: Option<usize>) -> String {
    v.map_or("none".into(), |x| x.to_string())
}

/// The verdicts, from the numbers.
pub(super) fn claims(
    r: &PaperResult,
    body_window: (f64, f64),
    wheel_window: (f64, f64),
) -> Vec<Claim> {
    let phi0 = r.spec.case.phi0;
    let (f_body, f_wheel) = (
        r.modes[0].f_undamped_hz,
        r.modes[r.modes.len() - 1].f_undamped_hz,
    );
    let body = has_peak(&r.sweep, 0, body_window);
    let wheel = has_peak(&r.sweep, 1, wheel_window);
    let two_peaks = Claim {
        id: "two_peaks",
        paper: "the transmission function has two peaks, body and wheel (Figs. 2, 3)".into(),
        measured: format!(
            "body peak {} ({:.4} Hz, amp(x1)/phi0 = {:.3}); wheel peak {} ({:.3} Hz, amp(x2)/phi0 = {:.3}); linear modes {:.4} Hz and {:.3} Hz",
            if body { "found" } else { "not found" },
            r.body_peak.f,
            r.body_peak.height,
            if wheel { "found" } else { "not found" },
            r.wheel_peak.f,
            r.wheel_peak.height,
            f_body,
            f_wheel
        ),
        value: f64::from(u8::from(body) + u8::from(wheel)),
        unit: "peaks",
        rule: format!(
            "a peak is an interior maximum of the up sweep's transmissibility within a factor {MODE_WINDOW} of its linear mode, {PEAK_PROMINENCE} times above both ends of that window; confirmed with both peaks, partly with one"
        ),
        verdict: match (body, wheel) {
            (true, true) => Verdict::Confirmed,
            (false, false) => Verdict::NotReproduced,
            _ => Verdict::Partly,
        },
    };

    let in_window = |f: f64| f >= wheel_window.0 && f <= wheel_window.1;
    let jumps_at_wheel = r
        .sweep
        .jumps
        .iter()
        .filter(|j| in_window(j.f_from) || in_window(j.f_to))
        .count();
    let jumps = r.sweep.jumps.len();
    let onsets: Vec<String> = r
        .hysteresis
        .iter()
        .filter_map(|h| {
            h.exact
                .as_ref()
                .map(|x| format!("{} resonance from phi0 = {:.4} m", h.name, x.cusp.1))
        })
        .collect();
    let onsets = if onsets.is_empty() {
        String::new()
    } else {
        format!(
            "; hysteresis exactly begins (cusps of the fold curves) at the {}",
            onsets.join(", the ")
        )
    };
    let jump = Claim {
        id: "jump_at_upper_peak",
        paper: format!("the higher peak has a discontinuity (jump) at phi0 = {phi0} m"),
        measured: format!(
            "{jumps} jumps in the up and down sweeps over {SWEEP_FREQUENCIES} frequencies, {jumps_at_wheel} of them within a factor {MODE_WINDOW} of the wheel mode; the two sweeps agree to {:.1e} (relative){onsets}",
            r.up_down_difference
        ),
        value: jumps_at_wheel as f64,
        unit: "jumps",
        rule: format!(
            "confirmed when a sweep leaves its branch within a factor {MODE_WINDOW} of the wheel mode ({:.2}-{:.2} Hz), partly when sweeps jump elsewhere only, not reproduced without any jump",
            wheel_window.0, wheel_window.1
        ),
        verdict: if jumps_at_wheel > 0 {
            Verdict::Confirmed
        } else if jumps > 0 {
            Verdict::Partly
        } else {
            Verdict::NotReproduced
        },
    };

    let period = r.strobe.summary.period;
    let floquet = match &r.case_orbit {
        Some(o) => format!(
            "; Newton shooting from the last point gives a period-{} orbit with Floquet multipliers of modulus {} ({})",
            o.period,
            o.multipliers
                .iter()
                .map(|m| if m.norm() >= 1e-3 {
                    format!("{:.4}", m.norm())
                } else {
                    format!("{:.2e}", m.norm())
                })
                .collect::<Vec<_>>()
                .join(", "),
            if o.is_stable() { "stable" } else { "unstable" }
        ),
        None => "; Newton shooting from the last point did not converge".into(),
    };
    let period_claim = Claim {
        id: "period_4t_at_1hz",
        paper: format!(
            "at {} Hz the steady state has period 4T (Fig. 7: 4800 points on 4 points)",
            r.spec.case.f
        ),
        measured: format!(
            "stroboscopic period {} over the last {} of {} points (tolerance {:e}); points 200..{} lie within {:.1e} of the last{floquet}; sampling off the grid (T/h = {OFF_GRID_RATIO}) gives period {}",
            fmt_opt(period),
            PeriodOptions::default().window,
            STROBE_PERIODS,
            r.spec.precision.period_tolerance(),
            STROBE_PERIODS,
            r.spread_after_200,
            fmt_opt(r.off_grid_period)
        ),
        value: period.map_or(f64::NAN, |p| p as f64),
        unit: "periods",
        rule: "confirmed when the detected stroboscopic period is 4, not reproduced otherwise"
            .into(),
        verdict: if period == Some(4) {
            Verdict::Confirmed
        } else {
            Verdict::NotReproduced
        },
    };

    let t = r.transient.0;
    let deviation = t.map(|t| (t as f64 - PAPER_TRANSIENT).abs() / PAPER_TRANSIENT);
    let transient = Claim {
        id: "transient_34_periods",
        paper: "the first 34 stroboscopic points are transient (Fig. 6)".into(),
        measured: format!(
            "the transient to 1e-3 of the final orbit lasts {} periods (to 1e-6: {})",
            fmt_opt(t),
            fmt_opt(r.transient.1)
        ),
        value: t.map_or(f64::NAN, |t| t as f64),
        unit: "periods",
        rule: format!(
            "confirmed within {:.0} % of {PAPER_TRANSIENT} periods ({}..{}), partly within a factor 2 ({}..{}), not reproduced otherwise or without a period",
            100.0 * TRANSIENT_CONFIRMED,
            (PAPER_TRANSIENT * (1.0 - TRANSIENT_CONFIRMED)).ceil(),
            (PAPER_TRANSIENT * (1.0 + TRANSIENT_CONFIRMED)).floor(),
            PAPER_TRANSIENT / 2.0,
            PAPER_TRANSIENT * 2.0
        ),
        verdict: match (t, deviation) {
            (Some(t), Some(d)) if d <= TRANSIENT_CONFIRMED && t > 0 => Verdict::Confirmed,
            (Some(t), _)
                if (t as f64) >= PAPER_TRANSIENT / 2.0 && (t as f64) <= 2.0 * PAPER_TRANSIENT =>
            {
                Verdict::Partly
            }
            _ => Verdict::NotReproduced,
        },
    };
    let onset_claim = |name: &str| -> Option<Claim> {
        let h = r.hysteresis.iter().find(|h| h.name == name)?;
        let wheel = name == "wheel";
        let (id, paper) = if wheel {
            (
                "hysteresis_onset_wheel_m",
                format!("the higher (wheel) peak shows a jump at phi0 = {phi0} m"),
            )
        } else {
            (
                "hysteresis_onset_body_m",
                format!("only the higher peak shows a jump at phi0 = {phi0} m, not the body peak"),
            )
        };
        // Hysteresis at the paper's amplitude: from the cusp where located, else from the
        // sweeps at that amplitude.
        let window = if wheel { wheel_window } else { body_window };
        let swept = r.sweep.jumps.iter().any(|j| {
            (window.0..=window.1).contains(&j.f_from) || (window.0..=window.1).contains(&j.f_to)
        });
        let (measured, at_case) = match &h.exact {
            Some(x) => (
                format!(
                    "hysteresis begins at the cusp phi0 = {:.6} m (f = {:.4} Hz){}",
                    x.cusp.1,
                    x.cusp.0,
                    x.windows
                        .iter()
                        .map(|(a, lo, hi)| format!(
                            "; exact window at {a:.3} m: {lo:.4}-{hi:.4} Hz"
                        ))
                        .collect::<String>()
                ),
                x.cusp.1 <= phi0,
            ),
            None => (
                format!(
                    "the cusp was not located; the sweeps at {phi0} m {} jump near the {name} mode",
                    if swept { "do" } else { "do not" }
                ),
                swept,
            ),
        };
        Some(Claim {
            id,
            paper,
            measured,
            value: h.exact.as_ref().map_or(f64::NAN, |x| x.cusp.1),
            unit: "m",
            rule: format!(
                "hysteresis exists at phi0 = {phi0} m when the cusp amplitude is at most {phi0} m (without a located cusp: when the sweeps at {phi0} m jump within a factor {MODE_WINDOW} of the mode); confirmed when that agrees with the paper ({} here), not reproduced otherwise",
                if wheel { "hysteresis" } else { "none" }
            ),
            verdict: if at_case == wheel {
                Verdict::Confirmed
            } else {
                Verdict::NotReproduced
            },
        })
    };
    let mut all = vec![two_peaks, jump, period_claim, transient];
    all.extend(onset_claim("body"));
    all.extend(onset_claim("wheel"));
    all.push(contact_claim(r, wheel_window));
    all
}

/// Where the up sweep's tyre force exceeds the wheel load: the lowest and highest such
/// frequency (Hz) and the largest share of the window; `None` where it never does.
pub(super) fn contact_lost_range(sweep: &SweepResult) -> Option<(f64, f64, f64)> {
    sweep
        .points
        .iter()
        .filter(|p| p.direction == Some(Direction::Up))
        .filter(|p| p.steady.features.contact_lost_fraction > 0.0)
        .fold(None, |acc, p| {
            let (f, share) = (p.f, p.steady.features.contact_lost_fraction);
            Some(match acc {
                None => (f, f, share),
                Some((lo, hi, m)) => (lo.min(f), hi.max(f), m.max(share)),
            })
        })
}

/// `tyre_contact_at_case_study`: the paper's model lets the tyre pull the wheel down; does
/// the case study need that, and what does lift-off make of the upper peak?
pub(super) fn contact_claim(r: &PaperResult, wheel_window: (f64, f64)) -> Claim {
    let phi0 = r.spec.case.phi0;
    let vehicle = r.spec.vehicle;
    let w = vehicle.wheel_load();
    let (smooth, unilateral) = match vehicle.contact {
        Contact::Smooth => (&r.sweep, &r.lift_off),
        Contact::Unilateral => (&r.lift_off, &r.sweep),
    };
    let smooth_peak = peak_of(smooth, 1, wheel_window);
    let lifted_peak = peak_of(unilateral, 1, wheel_window);
    let largest_force = smooth
        .points
        .iter()
        .filter(|p| p.direction == Some(Direction::Up))
        .map(|p| p.steady.features.max[3])
        .fold(f64::NAN, f64::max);
    let lost = contact_lost_range(smooth);
    let airborne = contact_lost_range(unilateral);
    // The smooth peak is physical when the tyre stays on the road at it.
    let at_peak = smooth
        .points
        .iter()
        .filter(|p| p.direction == Some(Direction::Up))
        .min_by(|a, b| {
            (a.f / smooth_peak.f)
                .ln()
                .abs()
                .total_cmp(&(b.f / smooth_peak.f).ln().abs())
        })
        .is_some_and(|p| p.steady.features.contact_lost_fraction > 0.0);
    let measured = match lost {
        None => format!(
            "with smooth contact the dynamic tyre force stays below the wheel load W = (M + m) g = {w:.1} N over the whole sweep (largest {largest_force:.1} N)"
        ),
        Some((lo, hi, share)) => format!(
            "with smooth contact the dynamic tyre force exceeds the wheel load W = (M + m) g = {w:.1} N from {lo:.3} to {hi:.3} Hz (largest {largest_force:.1} N, up to {:.1} % of each period): there the tyre pulls the wheel down. With unilateral contact the wheel lifts off{}; the wheel peak moves from {:.3} Hz (amp(x2)/phi0 = {:.3}) to {:.3} Hz ({:.3})",
            100.0 * share,
            airborne.map_or(String::new(), |(a, b, s)| format!(
                " from {a:.3} to {b:.3} Hz (airborne up to {:.1} % of each period)",
                100.0 * s
            )),
            smooth_peak.f,
            smooth_peak.height,
            lifted_peak.f,
            lifted_peak.height
        ),
    };
    Claim {
        id: "tyre_contact_at_case_study",
        paper: format!(
            "the transmission functions at phi0 = {phi0} m (Figs. 2, 3) are those of a tyre that stays on the road (the model's tyre force acts both ways)"
        ),
        measured,
        value: largest_force,
        unit: "N",
        rule: "confirmed when the smooth model's tyre force never exceeds the wheel load; partly when it does only away from the wheel peak; not reproduced when it does at the wheel peak (that peak is then not physical; the unilateral model's is)".into(),
        verdict: match (lost, at_peak) {
            (None, _) => Verdict::Confirmed,
            (Some(_), false) => Verdict::Partly,
            (Some(_), true) => Verdict::NotReproduced,
        },
    }
}
