//! Files of an ensemble run: one CSV row per member, and the kept stroboscopic points,
//! each written from its table ([`members_table`], [`strobe_points_table`]).

use std::path::Path;

use super::{CsvOut, Provenance};
use crate::ensemble::{Ensemble, EnsembleResult, Tangents};
use crate::error::Result;
use crate::studies::ensemble::{members_table, strobe_points_table};

/// Writes one row per member ([`members_table`]), not yet renamed into place.
pub fn members_csv(
    path: &Path,
    ens: &Ensemble,
    result: &EnsembleResult,
    tangents: Tangents,
    meta: &Provenance,
) -> Result<CsvOut> {
    CsvOut::table(path, &members_table(ens, result, tangents), meta)
}

/// Writes the kept stroboscopic points `member,k,x1_m,v1_m_s,x2_m,v2_m_s`
/// ([`strobe_points_table`]), not yet renamed into place.
pub fn strobe_points_csv(
    path: &Path,
    result: &EnsembleResult,
    meta: &Provenance,
) -> Result<CsvOut> {
    CsvOut::table(path, &strobe_points_table(result), meta)
}
