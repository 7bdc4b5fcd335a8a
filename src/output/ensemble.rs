//! Files of an ensemble run: one CSV row per member, and the kept stroboscopic points.

use std::path::Path;

use super::{CsvOut, Provenance, fmt_f64};
use crate::analysis::floquet::multipliers;
use crate::ensemble::{Ensemble, EnsembleResult, Tangents};
use crate::error::Result;
use crate::integrate::MemberStatus;
use crate::model::OBSERVABLE_COLUMNS;

/// Header of the per-member CSV: `member,f_hz,phi0_m,status`, the minimum and maximum
/// of each observable (`x1_min_m, x1_max_m, ...`), the final state, the member's steps
/// per period, the period it diverged in and `contact_lost_fraction` (the share of the
/// recorded window with the tyre force over the wheel load, `F_t > W`: airborne with
/// unilateral contact; NaN for a diverged member); with the monodromy carried, the eigenvalues
/// of the monodromy of the last K periods by falling modulus (`mu1_re,mu1_im,...,mu4_im`) and the
/// largest modulus `max_abs_mu`; with the Lyapunov vector, `lyapunov_1_s` (1/s).
pub fn member_header(tangents: Tangents) -> Vec<String> {
    let mut h: Vec<String> = ["member", "f_hz", "phi0_m", "status"]
        .map(String::from)
        .to_vec();
    for (name, unit) in OBSERVABLE_COLUMNS {
        h.push(format!("{name}_min_{unit}"));
        h.push(format!("{name}_max_{unit}"));
    }
    h.extend(
        [
            "x1_m",
            "v1_m_s",
            "x2_m",
            "v2_m_s",
            "steps_per_period",
            "diverged_in_period",
            "contact_lost_fraction",
        ]
        .map(String::from),
    );
    if tangents.monodromy {
        for k in 1..=4 {
            h.push(format!("mu{k}_re"));
            h.push(format!("mu{k}_im"));
        }
        h.push("max_abs_mu".into());
    }
    if tangents.lyapunov {
        h.push("lyapunov_1_s".into());
    }
    h
}

/// Header of the stroboscopic CSV.
pub const STROBE_HEADER: [&str; 6] = ["member", "k", "x1_m", "v1_m_s", "x2_m", "v2_m_s"];

/// Writes one row per member, not yet renamed into place. A diverged member's tangent
/// columns are empty, like its `diverged_in_period` of a member that did not diverge.
pub fn members_csv(
    path: &Path,
    ens: &Ensemble,
    result: &EnsembleResult,
    tangents: Tangents,
    meta: &Provenance,
) -> Result<CsvOut> {
    let mut csv = CsvOut::create_owned(path, &member_header(tangents), meta)?;
    for (i, (m, o)) in ens.members.iter().zip(&result.members).enumerate() {
        let mut row = vec![
            i.to_string(),
            fmt_f64(m.excitation.f),
            fmt_f64(m.excitation.phi0),
            o.status.label().to_string(),
        ];
        for c in 0..o.min.len() {
            row.push(fmt_f64(o.min[c]));
            row.push(fmt_f64(o.max[c]));
        }
        row.extend(o.final_state.iter().map(|v| fmt_f64(*v)));
        row.push(o.steps_per_period.to_string());
        row.push(match o.status {
            MemberStatus::Ok => String::new(),
            MemberStatus::Diverged { period } => period.to_string(),
        });
        row.push(fmt_f64(result.contact_lost_fraction(i)));
        if tangents.monodromy {
            match result.monodromy(i) {
                Some(m) => {
                    let mu = multipliers(m);
                    for z in &mu {
                        row.push(fmt_f64(z.re));
                        row.push(fmt_f64(z.im));
                    }
                    row.push(fmt_f64(mu[0].norm()));
                }
                None => row.extend(std::iter::repeat_n(String::new(), 9)),
            }
        }
        if tangents.lyapunov {
            row.push(result.lyapunov(i).map(fmt_f64).unwrap_or_default());
        }
        csv.row(&row)?;
    }
    Ok(csv)
}

/// Writes the kept stroboscopic points `member,k,x1_m,v1_m_s,x2_m,v2_m_s`, not yet
/// renamed into place.
pub fn strobe_points_csv(
    path: &Path,
    result: &EnsembleResult,
    meta: &Provenance,
) -> Result<CsvOut> {
    let mut csv = CsvOut::create(path, &STROBE_HEADER, meta)?;
    for (i, o) in result.members.iter().enumerate() {
        for (j, p) in result.strobe(i).iter().enumerate() {
            csv.row(super::strobe::point_row(i, o.strobe_first + j as u64, p))?;
        }
    }
    Ok(csv)
}
