//! `qcar._qcar`: the native half of the Python package. It runs a command's study from
//! that command's own flags (`qcar::cli::api`), off the GIL on a thread of its own, and
//! hands back each result table as numpy columns. The calling thread waits with the GIL
//! released, wakes ten times a second to report progress and to look for Ctrl-C, which
//! cancels the run through its token: the study stops at its next chunk boundary and
//! nothing of it is kept.

use std::sync::{Condvar, Mutex};
use std::time::{Duration, Instant};

use pyo3::exceptions::{PyException, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyByteArray, PyDict, PyList};

use qcar::cli::api::{self, ApiError, StudyTables};
use qcar::error::{Cancel, QcarError};
use qcar::studies::StudyProgress;
use qcar::studies::table::{ColumnValues, Table};

pyo3::create_exception!(
    _qcar,
    Error,
    PyException,
    "A qcar run failed (not its input)."
);
pyo3::create_exception!(
    _qcar,
    EngineError,
    Error,
    "The engine failed: no GPU adapter, a device lost or out of memory, a thread pool."
);
pyo3::create_exception!(
    _qcar,
    StudyError,
    Error,
    "A study failed at run time: an integration, an output, an internal check."
);

/// How often the waiting thread reports progress and looks for Ctrl-C.
const POLL: Duration = Duration::from_millis(100);

/// Progress as the study reports it, read by the waiting thread: the phase, the steps
/// done in it and its total, changed together (a reader never sees one phase's count
/// with another's total).
#[derive(Default)]
struct Watch(Mutex<(String, u64, u64)>);

impl Watch {
    fn with(&self, change: impl FnOnce(&mut (String, u64, u64))) {
        if let Ok(mut state) = self.0.lock() {
            change(&mut state);
        }
    }

    fn snapshot(&self) -> (String, u64, u64) {
        self.0.lock().map(|s| s.clone()).unwrap_or_default()
    }
}

impl StudyProgress for Watch {
    fn settled(&self, members: u64) {
        self.with(|s| s.1 += members);
    }
    fn total(&self, members: u64) {
        self.with(|s| s.2 = members);
    }
    fn phase(&self, what: &str, total: u64) {
        self.with(|s| *s = (what.to_string(), 0, total));
    }
    fn advance(&self, steps: u64) {
        self.with(|s| s.1 += steps);
    }
}

/// Marks the run ended when the worker's closure ends, by return or by panic, so that
/// the waiting thread never waits for a run that is gone.
struct Ended<'a>(&'a (Mutex<bool>, Condvar));

impl Drop for Ended<'_> {
    fn drop(&mut self) {
        // A poisoned lock still holds the flag.
        let mut ended = self.0.0.lock().unwrap_or_else(|p| p.into_inner());
        *ended = true;
        self.0.1.notify_all();
    }
}

/// The Python exception of a failure: bad input is a `ValueError` with the command
/// line's message, a cancelled run a `KeyboardInterrupt`, the rest a `qcar.Error`.
fn py_error(e: ApiError) -> PyErr {
    let message = e.message();
    if e.is_interrupted() {
        return pyo3::exceptions::PyKeyboardInterrupt::new_err(message);
    }
    if e.is_input_error() {
        return PyValueError::new_err(message);
    }
    match e {
        ApiError::Study(
            QcarError::NoAdapter
            | QcarError::Gpu { .. }
            | QcarError::DeviceMemory { .. }
            | QcarError::DeviceLimit { .. }
            | QcarError::Threads { .. }
            | QcarError::UnsupportedTangents { .. },
        ) => EngineError::new_err(message),
        _ => StudyError::new_err(message),
    }
}

/// One table as `[(name, unit, dtype, values)]`, every column a bytearray that numpy
/// reads in place (one copy in all, from the table into the bytearray): numbers as
/// native-endian `f8` or `i8`, yes/no as `?` bytes, and labels as fixed-width UCS-4
/// (`U{width}`, the longest label's length, shorter ones padded with NUL as numpy pads
/// them). A list of a million str objects would cost more than the run it reports.
/// Absent numbers (an empty CSV cell) are NaN.
fn columns<'py>(py: Python<'py>, table: Table) -> PyResult<Bound<'py, PyList>> {
    let out = PyList::empty(py);
    let floats = |v: &[f64]| PyByteArray::new(py, bytemuck::cast_slice(v)).into_any();
    for column in table.into_columns() {
        let (dtype, values): (&str, Bound<'py, PyAny>) = match column.values {
            ColumnValues::Float(v) => ("f8", floats(&v)),
            ColumnValues::OptionalFloat(v) => {
                let v: Vec<f64> = v.into_iter().map(|x| x.unwrap_or(f64::NAN)).collect();
                ("f8", floats(&v))
            }
            ColumnValues::Int(v) => (
                "i8",
                PyByteArray::new(py, bytemuck::cast_slice(&v)).into_any(),
            ),
            ColumnValues::OptionalInt(v) => {
                let v: Vec<f64> = v
                    .into_iter()
                    .map(|x| x.map_or(f64::NAN, |i| i as f64))
                    .collect();
                ("f8", floats(&v))
            }
            ColumnValues::Text(v) => {
                let (dtype, chars) = ucs4(&v);
                let bytes = PyByteArray::new(py, bytemuck::cast_slice(&chars)).into_any();
                out.append((column.name, column.unit, dtype, bytes))?;
                continue;
            }
            ColumnValues::Bool(v) => {
                let bytes: Vec<u8> = v.into_iter().map(u8::from).collect();
                ("?", PyByteArray::new(py, &bytes).into_any())
            }
        };
        out.append((column.name, column.unit, dtype, values))?;
    }
    Ok(out)
}

/// Labels as numpy's `U{width}`: the dtype and the code points, `width` per label (at
/// least 1), padded with 0.
fn ucs4(labels: &[String]) -> (String, Vec<u32>) {
    let width = labels
        .iter()
        .map(|l| l.chars().count())
        .max()
        .unwrap_or(0)
        .max(1);
    let mut chars = vec![0u32; width * labels.len()];
    for (label, cell) in labels.iter().zip(chars.chunks_exact_mut(width)) {
        for (c, slot) in label.chars().zip(cell) {
            *slot = u32::from(c);
        }
    }
    (format!("U{width}"), chars)
}

/// Runs `command` with `flags` (the command line's, as strings); `progress`, if given,
/// is called as `progress(phase, done, total)` from the calling thread. Returns
/// `(backend, seconds, [(table_name, columns)])`, `seconds` the Rust side's own time
/// (flags to tables), for measuring what the binding costs beside it.
#[pyfunction]
#[pyo3(signature = (command, flags, progress=None))]
fn run<'py>(
    py: Python<'py>,
    command: String,
    flags: Vec<String>,
    progress: Option<Bound<'py, PyAny>>,
) -> PyResult<Bound<'py, PyAny>> {
    let watch = Watch::default();
    let cancel = Cancel::new();
    let done = (Mutex::new(false), Condvar::new());
    let outcome: Result<(StudyTables, f64), PyErr> = std::thread::scope(|scope| {
        let worker = {
            let (watch, cancel, done) = (&watch, &cancel, &done);
            let (command, flags) = (&command, &flags);
            scope.spawn(move || {
                let _ended = Ended(done);
                let start = Instant::now();
                let tables = api::run_tables(command, flags, None, watch, cancel);
                tables.map(|t| (t, start.elapsed().as_secs_f64()))
            })
        };
        // Whether the run has ended, after waiting up to POLL for it.
        let wait = || match done.0.lock() {
            Ok(guard) => done
                .1
                .wait_timeout_while(guard, POLL, |d| !*d)
                .map_or(true, |(d, _)| *d),
            Err(_) => true,
        };
        let mut last = None;
        let mut interrupted = None;
        loop {
            let finished = py.detach(wait);
            if let Err(e) = py.check_signals() {
                // Ctrl-C (or another signal's Python handler raising): stop the run,
                // wait for it to unwind, and raise what Python raised.
                cancel.cancel();
                interrupted = Some(e);
            }
            if let Some(callback) = &progress {
                let now = watch.snapshot();
                if last.as_ref() != Some(&now) && interrupted.is_none() {
                    if let Err(e) = callback.call1((now.0.clone(), now.1, now.2)) {
                        cancel.cancel();
                        interrupted = Some(e);
                    }
                    last = Some(now);
                }
            }
            if interrupted.is_some() || finished {
                break;
            }
        }
        let result = py.detach(|| worker.join());
        match (interrupted, result) {
            (Some(e), _) => Err(e),
            (None, Ok(r)) => r.map_err(py_error),
            (None, Err(_)) => Err(StudyError::new_err(format!(
                "qcar.{command}: the run panicked (a bug: please report it)"
            ))),
        }
    });
    let (tables, seconds) = outcome?;
    let list = PyList::empty(py);
    for (name, table) in tables.tables {
        list.append((name, columns(py, table)?))?;
    }
    Ok((tables.backend, seconds, list, tables.notes)
        .into_pyobject(py)?
        .into_any())
}

/// The vehicle the vehicle flags describe, checked, as a dict of its parameters (SI
/// units) and `contact`.
#[pyfunction]
fn vehicle<'py>(py: Python<'py>, flags: Vec<String>) -> PyResult<Bound<'py, PyDict>> {
    let v = api::vehicle(&flags).map_err(py_error)?;
    let json = serde_json::to_string(&v).map_err(|e| StudyError::new_err(e.to_string()))?;
    let module = py.import("json")?;
    Ok(module
        .call_method1("loads", (json,))?
        .cast_into::<PyDict>()?)
}

/// The native module.
#[pymodule]
fn _qcar(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(run, m)?)?;
    m.add_function(wrap_pyfunction!(vehicle, m)?)?;
    m.add("Error", m.py().get_type::<Error>())?;
    m.add("EngineError", m.py().get_type::<EngineError>())?;
    m.add("StudyError", m.py().get_type::<StudyError>())?;
    m.add("TABLE_COMMANDS", api::TABLE_COMMANDS.to_vec())?;
    Ok(())
}
