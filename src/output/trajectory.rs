//! Files of one integrated trajectory (`qcar simulate`): every K-th step with the ground
//! input and the derived outputs, and the stroboscopic points.

use std::path::Path;

use super::{CsvOut, Provenance, fmt_f64};
use crate::error::{QcarError, Result};
use crate::integrate::Observer;
use crate::model::{Coefficients, State};

/// Header of the trajectory CSV.
pub const TRAJECTORY_HEADER: [&str; 9] = [
    "t_s",
    "x1_m",
    "v1_m_s",
    "x2_m",
    "v2_m_s",
    "phi_m",
    "travel_m",
    "tyre_force_n",
    "body_acc_m_s2",
];

/// Header of the stroboscopic CSV.
pub const STROBE_HEADER: [&str; 5] = ["k", "x1_m", "v1_m_s", "x2_m", "v2_m_s"];

/// An observer that writes every `every`-th step of a run to a trajectory CSV as it goes
/// and keeps the stroboscopic points.
pub struct TrajectoryWriter {
    csv: CsvOut,
    coeffs: Coefficients,
    every: u64,
    /// Seconds per step.
    h: f64,
    strobe: Vec<State>,
    error: Option<QcarError>,
}

impl TrajectoryWriter {
    /// Starts `path` with the state `y0` at `t = 0` (ground velocity `phid0`, m/s), for a
    /// run with steps of `h` seconds.
    pub fn create(
        path: &Path,
        coeffs: Coefficients,
        every: u64,
        h: f64,
        y0: &State,
        phid0: f64,
        meta: &Provenance,
    ) -> Result<Self> {
        let mut w = TrajectoryWriter {
            csv: CsvOut::create(path, &TRAJECTORY_HEADER, meta)?,
            coeffs,
            every: every.max(1),
            h,
            strobe: vec![*y0],
            error: None,
        };
        w.write(0.0, y0, 0.0, phid0);
        Ok(w)
    }

    fn write(&mut self, t: f64, y: &State, phi: f64, phid: f64) {
        if self.error.is_some() {
            return;
        }
        let f = self.coeffs.forces(y, phi, phid);
        let row = [
            t,
            y[0],
            y[1],
            y[2],
            y[3],
            phi,
            f.travel,
            f.tyre_force,
            f.body_acc,
        ];
        if let Err(e) = self.csv.row(row.iter().map(|v| fmt_f64(*v))) {
            self.error = Some(e);
        }
    }

    /// Rows written so far.
    pub fn rows(&self) -> u64 {
        self.csv.rows()
    }

    /// The stroboscopic points `y(kT)` seen so far, `k = 0..`.
    pub fn strobe(&self) -> &[State] {
        &self.strobe
    }

    /// The first write error, or the finished trajectory file (not yet renamed into
    /// place) and the stroboscopic points.
    pub fn finish(self) -> Result<(CsvOut, Vec<State>)> {
        match self.error {
            Some(e) => Err(e),
            None => Ok((self.csv, self.strobe)),
        }
    }
}

impl Observer for TrajectoryWriter {
    fn step(&mut self, n: u64, y: &State, phi: f64, phid: f64) {
        if (n + 1).is_multiple_of(self.every) {
            self.write((n + 1) as f64 * self.h, y, phi, phid);
        }
    }

    fn period_end(&mut self, _k: u64, y: &State) {
        self.strobe.push(*y);
    }
}

/// Writes stroboscopic points `k,x1_m,v1_m_s,x2_m,v2_m_s`, not yet renamed into place.
pub fn strobe_points_csv(path: &Path, points: &[State], meta: &Provenance) -> Result<CsvOut> {
    let mut csv = CsvOut::create(path, &STROBE_HEADER, meta)?;
    for (k, p) in points.iter().enumerate() {
        csv.row(std::iter::once(k.to_string()).chain(p.iter().map(|v| fmt_f64(*v))))?;
    }
    Ok(csv)
}
