//! Files of one integrated trajectory (`qcar simulate`): every K-th step with the ground
//! input and the derived outputs ([`crate::studies::simulate::Recorder`] over a CSV file),
//! and the stroboscopic points.

use std::path::Path;

use super::{CsvOut, Provenance, fmt_f64};
use crate::error::Result;
use crate::model::State;
use crate::studies::simulate::{
    Recorder, RowSink, SimulateSpec, TRAJECTORY_COLUMNS, TrajectoryRow, strobe_points_table,
};

/// A trajectory CSV as its rows are made, not yet renamed into place.
pub type TrajectoryWriter = Recorder<CsvOut>;

impl RowSink for CsvOut {
    fn row(&mut self, row: &TrajectoryRow) -> Result<()> {
        CsvOut::row(self, row.iter().map(|v| fmt_f64(*v)))
    }
}

/// Starts the trajectory CSV of `spec`'s run in steps of `steps_per_period`, its first
/// row the start.
pub fn trajectory_csv(
    path: &Path,
    spec: &SimulateSpec,
    steps_per_period: u32,
    meta: &Provenance,
) -> Result<TrajectoryWriter> {
    let csv = CsvOut::create(path, &TRAJECTORY_COLUMNS, meta)?;
    Ok(Recorder::new(csv, spec, steps_per_period))
}

/// Writes stroboscopic points `k,x1_m,v1_m_s,x2_m,v2_m_s`, not yet renamed into place.
pub fn strobe_points_csv(path: &Path, points: &[State], meta: &Provenance) -> Result<CsvOut> {
    CsvOut::table(path, &strobe_points_table(points), meta)
}
