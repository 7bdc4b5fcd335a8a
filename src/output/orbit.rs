//! The file of `qcar orbit`: one CSV row with the fixed point, the amplitudes and the
//! Floquet multipliers of a periodic orbit ([`Orbit::table`]).

use std::path::{Path, PathBuf};

use super::{CsvOut, Provenance};
use crate::error::Result;
use crate::studies::orbit::Orbit;

/// Writes the one-row orbit CSV.
pub fn write_orbit(path: &Path, orbit: &Orbit, meta: &Provenance) -> Result<PathBuf> {
    CsvOut::table(path, &orbit.table(), meta)?.finish()
}
