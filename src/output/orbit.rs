//! The file of `qcar orbit`: one CSV row with the fixed point, the amplitudes and the
//! Floquet multipliers of a periodic orbit.

use std::path::{Path, PathBuf};

use super::{CsvOut, Provenance, amp_columns, fmt_f64};
use crate::error::Result;
use crate::studies::orbit::Orbit;

/// Header of the orbit CSV.
pub fn orbit_header() -> Vec<String> {
    let mut h: Vec<String> = [
        "f_hz", "phi0_m", "period", "x1_m", "v1_m_s", "x2_m", "v2_m_s",
    ]
    .map(String::from)
    .to_vec();
    h.extend(amp_columns());
    h.push("stable".into());
    for k in 1..=4 {
        h.push(format!("mu{k}_re"));
        h.push(format!("mu{k}_im"));
    }
    h.extend(
        [
            "det_monodromy",
            "residual",
            "contact_lost_fraction",
            "lift_off_margin",
        ]
        .map(String::from),
    );
    h
}

/// The CSV row of an orbit.
pub fn orbit_row(o: &Orbit) -> Vec<String> {
    let mut row = vec![
        fmt_f64(o.excitation.f),
        fmt_f64(o.excitation.phi0),
        o.period.to_string(),
    ];
    row.extend(o.fixed_point.iter().map(|v| fmt_f64(*v)));
    row.extend(o.amplitudes().iter().map(|v| fmt_f64(*v)));
    row.push(o.is_stable().to_string());
    for m in &o.multipliers {
        row.push(fmt_f64(m.re));
        row.push(fmt_f64(m.im));
    }
    row.push(fmt_f64(o.det_monodromy));
    row.push(fmt_f64(o.residual));
    row.push(fmt_f64(o.contact_lost_fraction));
    row.push(fmt_f64(o.lift_off_margin));
    row
}

/// Writes the one-row orbit CSV.
pub fn write_orbit(path: &Path, orbit: &Orbit, meta: &Provenance) -> Result<PathBuf> {
    let mut csv = CsvOut::create_owned(path, &orbit_header(), meta)?;
    csv.row(orbit_row(orbit))?;
    csv.finish()
}
