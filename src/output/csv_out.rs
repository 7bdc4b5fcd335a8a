//! Atomic CSV writer.

use std::io::BufWriter;
use std::path::{Path, PathBuf};

use tempfile::NamedTempFile;

use super::Provenance;
use crate::error::{QcarError, Result};
use crate::studies::table::{ColumnValues, Table};

/// A CSV file being written. Rows go to a temporary file in the target's folder (or to
/// standard output, for the path `-`);
/// [`CsvOut::finish`] renames it into place and writes its provenance sidecar
/// (`NAME.meta.json`). Dropping it unfinished deletes the temporary file and leaves no
/// output.
pub struct CsvOut {
    path: PathBuf,
    writer: csv::Writer<BufWriter<Sink>>,
    rows: u64,
    meta: Provenance,
}

/// Where a CSV's rows go: a staged file, or standard output for `-`.
enum Sink {
    Staged(NamedTempFile),
    Stdout(std::io::Stdout),
}

impl std::io::Write for Sink {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        match self {
            Sink::Staged(f) => f.write(buf),
            Sink::Stdout(s) => s.write(buf),
        }
    }

    fn flush(&mut self) -> std::io::Result<()> {
        match self {
            Sink::Staged(f) => f.flush(),
            Sink::Stdout(s) => s.flush(),
        }
    }
}

/// The path that means standard output.
pub fn is_stdout(path: &Path) -> bool {
    path.as_os_str() == "-"
}

impl CsvOut {
    /// Starts `path` with the given header line (owned column names).
    pub fn create_owned(path: &Path, header: &[String], meta: &Provenance) -> Result<Self> {
        let header: Vec<&str> = header.iter().map(String::as_str).collect();
        Self::create(path, &header, meta)
    }

    /// Starts `path` with the given header line (its column names must be unique);
    /// `meta` goes to its sidecar.
    pub fn create(path: &Path, header: &[&str], meta: &Provenance) -> Result<Self> {
        if let Some(twice) = header
            .iter()
            .enumerate()
            .find(|(i, c)| header[..*i].contains(c))
        {
            return Err(QcarError::Internal(format!(
                "{}: the column {} appears twice",
                path.display(),
                twice.1
            )));
        }
        let sink = if is_stdout(path) {
            Sink::Stdout(std::io::stdout())
        } else {
            Sink::Staged(super::target::stage(path)?)
        };
        let mut writer = csv::Writer::from_writer(BufWriter::new(sink));
        writer
            .write_record(header)
            .map_err(|source| QcarError::Csv {
                path: path.to_path_buf(),
                source,
            })?;
        Ok(CsvOut {
            path: path.to_path_buf(),
            writer,
            rows: 0,
            meta: meta.clone().with_columns(header),
        })
    }

    /// Appends one row.
    pub fn row<I, S>(&mut self, fields: I) -> Result<()>
    where
        I: IntoIterator<Item = S>,
        S: AsRef<[u8]>,
    {
        self.rows += 1;
        self.writer
            .write_record(fields)
            .map_err(|source| QcarError::Csv {
                path: self.path.clone(),
                source,
            })
    }

    /// Starts `path` with `table`'s header and writes all its rows: the one way a result's
    /// table becomes its CSV (numbers as [`fmt_f64`], absent values as empty cells).
    pub fn table(path: &Path, table: &Table, meta: &Provenance) -> Result<Self> {
        if !table.is_consistent() {
            return Err(QcarError::Internal(format!(
                "{}: a table with columns of different lengths or a name twice",
                path.display()
            )));
        }
        let mut csv = Self::create(path, &table.names(), meta)?;
        let mut row = Vec::with_capacity(table.columns().len());
        for r in 0..table.rows() {
            row.clear();
            row.extend(table.columns().iter().map(|c| cell(&c.values, r)));
            csv.row(&row)?;
        }
        Ok(csv)
    }

    /// Number of rows written so far (without the header).
    pub fn rows(&self) -> u64 {
        self.rows
    }

    /// Flushes, syncs and renames the file into place, then writes its sidecar (standard
    /// output is flushed and has none).
    pub fn finish(self) -> Result<PathBuf> {
        let meta = self.meta;
        let path = self.path;
        let io = |source| QcarError::Io {
            path: path.clone(),
            source,
        };
        let buf = self.writer.into_inner().map_err(|e| io(e.into_error()))?;
        match buf.into_inner().map_err(|e| io(e.into_error()))? {
            Sink::Staged(tmp) => {
                super::target::publish(tmp, &path)?;
                meta.write_for(&path)?;
            }
            Sink::Stdout(mut s) => std::io::Write::flush(&mut s).map_err(io)?,
        }
        Ok(path)
    }
}

/// Row `r` of a table as CSV text, cell by cell (as a CSV file has it).
pub fn row_cells(table: &Table, r: usize) -> Vec<String> {
    table.columns().iter().map(|c| cell(&c.values, r)).collect()
}

/// Row `r` of a column as CSV text.
fn cell(values: &ColumnValues, r: usize) -> String {
    match values {
        ColumnValues::Float(v) => fmt_f64(v[r]),
        ColumnValues::OptionalFloat(v) => v[r].map_or(String::new(), fmt_f64),
        ColumnValues::Int(v) => v[r].to_string(),
        ColumnValues::OptionalInt(v) => v[r].map_or(String::new(), |x| x.to_string()),
        ColumnValues::Text(v) => v[r].clone(),
        ColumnValues::Bool(v) => v[r].to_string(),
    }
}

/// Shortest round-trip text of `x`: plain notation for moderate magnitudes,
/// scientific otherwise (both parse back to exactly `x`).
pub fn fmt_f64(x: f64) -> String {
    if x == 0.0 {
        "0".to_string() // also for -0
    } else {
        crate::error::number(x)
    }
}
