//! Helpers shared by the integration tests: running the binary, loading the reference
//! data in tests/data, opening a GPU that runs a precision (or skipping with the reason),
//! and comparing results bit for bit.
#![allow(dead_code)]

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

/// Runs the `qcar` binary in `dir` with extra environment variables.
pub fn qcar_env(args: &[&str], dir: &Path, env: &[(&str, &str)]) -> Output {
    let mut cmd = Command::new(env!("CARGO_BIN_EXE_qcar"));
    cmd.args(args).current_dir(dir);
    for (k, v) in env {
        cmd.env(k, v);
    }
    cmd.output().expect("qcar runs")
}

/// Runs the `qcar` binary in `dir`.
pub fn qcar(args: &[&str], dir: &Path) -> Output {
    qcar_env(args, dir, &[])
}

/// Standard output as text.
pub fn stdout(o: &Output) -> String {
    String::from_utf8_lossy(&o.stdout).into_owned()
}

/// Standard error as text.
pub fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// Runs `qcar args` in a fresh folder and checks that it is refused as bad input: exit
/// status 2, `needle` in the message, no panic, and no file left behind.
pub fn assert_refused(args: &[&str], needle: &str) -> Output {
    let dir = tempfile::tempdir().unwrap();
    let o = assert_refused_in(args, needle, dir.path());
    assert!(
        files(dir.path()).is_empty(),
        "{args:?} left {:?}",
        files(dir.path())
    );
    o
}

/// [`assert_refused`] in `dir`, whose files are the caller's to check.
pub fn assert_refused_in(args: &[&str], needle: &str, dir: &Path) -> Output {
    let o = qcar(args, dir);
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(2), "{args:?}: {err}");
    assert!(err.contains(needle), "{args:?}: `{err}` lacks `{needle}`");
    assert!(!err.contains("panicked"), "{args:?}: {err}");
    o
}

/// A CSV file's header and rows, as strings.
pub fn csv_table(path: &Path) -> (Vec<String>, Vec<Vec<String>>) {
    let mut r = csv::Reader::from_path(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let header = r.headers().unwrap().iter().map(String::from).collect();
    let rows = r
        .records()
        .map(|x| x.unwrap().iter().map(String::from).collect())
        .collect();
    (header, rows)
}

/// Names of the files in `dir`, sorted.
pub fn files(dir: &Path) -> Vec<String> {
    let mut v: Vec<String> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    v.sort();
    v
}

/// Path of a file in tests/data.
pub fn data_path(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("tests")
        .join("data")
        .join(name)
}

/// All records of a reference CSV as strings (header skipped).
pub fn read_records(name: &str) -> Vec<Vec<String>> {
    let mut reader = csv::Reader::from_path(data_path(name)).expect("reference CSV opens");
    reader
        .records()
        .map(|r| {
            r.expect("reference CSV parses")
                .iter()
                .map(str::to_string)
                .collect()
        })
        .collect()
}

/// Parses a field as f64.
pub fn num(s: &str) -> f64 {
    s.parse().expect("number")
}

/// One case of trajectories.csv: frequency, amplitude, times and states.
pub struct TrajectoryCase {
    pub f_hz: f64,
    pub phi0: f64,
    pub t: Vec<f64>,
    pub y: Vec<[f64; 4]>,
}

/// Loads case `A` or `B` of trajectories.csv.
pub fn trajectory_case(case: &str) -> TrajectoryCase {
    let rows: Vec<Vec<String>> = read_records("trajectories.csv")
        .into_iter()
        .filter(|r| r[0] == case)
        .collect();
    assert!(!rows.is_empty(), "case {case} present");
    TrajectoryCase {
        f_hz: num(&rows[0][1]),
        phi0: num(&rows[0][2]),
        t: rows.iter().map(|r| num(&r[3])).collect(),
        y: rows
            .iter()
            .map(|r| [num(&r[4]), num(&r[5]), num(&r[6]), num(&r[7])])
            .collect(),
    }
}

/// Largest absolute value of each state component over a trajectory.
pub fn component_max(y: &[[f64; 4]]) -> [f64; 4] {
    let mut m = [0.0f64; 4];
    for s in y {
        for c in 0..4 {
            m[c] = m[c].max(s[c].abs());
        }
    }
    m
}

/// Largest error relative to each component's maximum of the reference.
pub fn max_rel_error(got: &[[f64; 4]], want: &[[f64; 4]]) -> f64 {
    assert_eq!(got.len(), want.len());
    let scale = component_max(want);
    got.iter()
        .zip(want)
        .flat_map(|(g, w)| (0..4).map(move |c| (g[c] - w[c]).abs() / scale[c]))
        .fold(0.0, f64::max)
}

/// Whether `QCAR_REQUIRE_GPU` demands that a GPU test in `precision` runs: `1` (or
/// `all`) demands every GPU test, `f32` those that need only f32 (a GL-only machine,
/// whose adapter has no f64), anything else none.
pub fn gpu_required(precision: qcar::ensemble::Precision) -> bool {
    match std::env::var("QCAR_REQUIRE_GPU").as_deref() {
        Ok("1") | Ok("all") => true,
        Ok("f32") => precision == qcar::ensemble::Precision::F32,
        _ => false,
    }
}

/// Whether `QCAR_REQUIRE_SIMD` demands that the CPU engine's instances at `simd` run: a
/// comma-separated list of `avx512`, `avx2` and `portable`, or `all`. CI names what its
/// machines have, so that a lost instruction set fails instead of skipping.
pub fn simd_required(simd: qcar::backend::cpu::Simd) -> bool {
    use qcar::backend::cpu::Simd;
    let Ok(list) = std::env::var("QCAR_REQUIRE_SIMD") else {
        return false;
    };
    let name = match simd {
        Simd::Avx512 => "avx512",
        Simd::Avx2 => "avx2",
        Simd::Portable => "portable",
    };
    list.split(',')
        .map(str::trim)
        .any(|w| w == "all" || w == name)
}

/// A GPU backend that can run `precision`, or `None` with the reason printed (the test
/// then skips), unless [`gpu_required`] demands one, in which case the test fails.
pub fn gpu_for(
    precision: qcar::ensemble::Precision,
    options: qcar::backend::GpuOptions,
) -> Option<qcar::backend::GpuBackend> {
    use qcar::ensemble::Precision;
    let need_f64 = precision == Precision::F64;
    let found = qcar::backend::GpuBackend::open(None, need_f64, options)
        .unwrap_or_else(|e| panic!("opening the GPU failed: {e}"));
    let reason = match found {
        None => "no GPU adapter".to_string(),
        Some(g) if need_f64 && !g.supports_f64() => format!(
            "the only adapters ({}, {:?}) have no f64 (SHADER_F64)",
            g.adapter_info().name,
            g.adapter_info().backend
        ),
        Some(g) => {
            eprintln!(
                "GPU adapter for {}: {} ({:?})",
                precision.label(),
                g.adapter_info().name,
                g.adapter_info().backend
            );
            return Some(g);
        }
    };
    assert!(
        !gpu_required(precision),
        "QCAR_REQUIRE_GPU={} but {reason}",
        std::env::var("QCAR_REQUIRE_GPU").unwrap_or_default()
    );
    eprintln!(
        "skipping the {} GPU part: {reason} (QCAR_REQUIRE_GPU=1 makes this a failure)",
        precision.label()
    );
    None
}

/// Every number a run gave member `i` (final state, extremes, kept stroboscopic points) as
/// bits, for bit-for-bit comparisons (NaN included).
pub fn result_bits(r: &qcar::ensemble::EnsembleResult, i: usize) -> Vec<u64> {
    let m = &r.members[i];
    m.final_state
        .iter()
        .chain(&m.min)
        .chain(&m.max)
        .chain(r.strobe(i).iter().flatten())
        .map(|v| v.to_bits())
        .collect()
}
