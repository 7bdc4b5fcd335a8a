//! One schema per result: a study run through the library gives the table that the CLI's
//! CSV holds, column for column and bit for bit, with the sidecar's units. The study is
//! the one the CLI recorded in its sidecar, run again on the same engine.

mod common;

use std::path::Path;

use common::{qcar, stderr};
use qcar::backend::{CpuBackend, NoProgress};
use qcar::ensemble::Precision;
use qcar::output::meta::read_sidecar;
use qcar::studies::explain::{explain_jumps, jumps_table};
use qcar::studies::road::{RoadSpec, prepare_road, run_road};
use qcar::studies::sweep::{SweepSpec, run_sweep};
use qcar::studies::table::{ColumnValues, Table};

fn ok(args: &[&str], dir: &Path) {
    let o = qcar(args, dir);
    assert!(o.status.success(), "{args:?}: {}", stderr(&o));
}

/// The study a sidecar recorded (read as `qcar rerun` reads it).
fn recorded<S: serde::de::DeserializeOwned>(sidecar: &Path) -> S {
    let study = read_sidecar(sidecar).unwrap().study;
    serde_json::from_value(study.expect("the sidecar records its study")).unwrap()
}

/// `csv` (with its sidecar beside it) holds exactly `table`: the same header, the same
/// units, and every cell the table's value (numbers bit for bit, absent values empty).
fn same(csv: &Path, table: &Table) {
    assert!(table.is_consistent());
    let mut reader = csv::Reader::from_path(csv).unwrap();
    let header: Vec<String> = reader.headers().unwrap().iter().map(String::from).collect();
    assert_eq!(header, table.names(), "{}", csv.display());
    let rows: Vec<csv::StringRecord> = reader.records().map(|r| r.unwrap()).collect();
    assert_eq!(rows.len(), table.rows(), "{}", csv.display());
    assert!(
        table.rows() > 0,
        "{}: an empty table proves little",
        csv.display()
    );
    for (c, column) in table.columns().iter().enumerate() {
        for (r, row) in rows.iter().enumerate() {
            let text = &row[c];
            let at = format!("{} row {r} column {}", csv.display(), column.name);
            let number = |want: f64| {
                let got: f64 = text.parse().unwrap_or_else(|_| panic!("{at}: {text}"));
                assert!(
                    got.to_bits() == want.to_bits()
                        || (got == 0.0 && want == 0.0)
                        || (got.is_nan() && want.is_nan()),
                    "{at}: {got} != {want}"
                );
            };
            match &column.values {
                ColumnValues::Float(v) => number(v[r]),
                ColumnValues::OptionalFloat(v) => match v[r] {
                    Some(want) => number(want),
                    None => assert_eq!(text, "", "{at}"),
                },
                ColumnValues::Int(v) => assert_eq!(text, v[r].to_string(), "{at}"),
                ColumnValues::OptionalInt(v) => {
                    assert_eq!(text, v[r].map_or(String::new(), |x| x.to_string()), "{at}")
                }
                ColumnValues::Text(v) => assert_eq!(text, v[r], "{at}"),
                ColumnValues::Bool(v) => assert_eq!(text, v[r].to_string(), "{at}"),
            }
        }
    }
    let sidecar = csv.with_extension("meta.json");
    let meta: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&sidecar).unwrap()).unwrap();
    let units: Vec<(String, String)> = meta["columns"]
        .as_array()
        .unwrap()
        .iter()
        .map(|c| {
            (
                c["name"].as_str().unwrap().to_string(),
                c["unit"].as_str().unwrap().to_string(),
            )
        })
        .collect();
    let want: Vec<(String, String)> = table
        .columns()
        .iter()
        .map(|c| (c.name.clone(), c.unit.to_string()))
        .collect();
    assert_eq!(units, want, "{}", sidecar.display());
}

#[test]
fn a_sweep_through_the_library_is_its_csv() {
    let dir = tempfile::tempdir().unwrap();
    // Two amplitudes, one with jumps, and a multistart search (optional columns filled
    // and empty).
    ok(
        &[
            "sweep",
            "--phi0",
            "0.05,1",
            "--nf",
            "24",
            "--f-min",
            "0.3",
            "--f-max",
            "3",
            "--ics",
            "2",
            "--backend",
            "cpu",
            "--out",
            "s",
            "--no-plot",
            "-q",
        ],
        dir.path(),
    );
    let spec: SweepSpec = recorded(&dir.path().join("s.meta.json"));
    let result = run_sweep(&CpuBackend::new(None), &spec, &NoProgress).unwrap();
    same(&dir.path().join("s.csv"), &result.table());
    assert!(!result.jumps.is_empty(), "the test wants jumps");
    let before: Vec<_> = result
        .jumps
        .iter()
        .map(|j| result.state_before(j).cloned())
        .collect();
    let explained = explain_jumps(&spec, &result.jumps, &before).unwrap();
    same(
        &dir.path().join("s_jumps.csv"),
        &jumps_table(&result.jumps, &explained),
    );
}

#[test]
fn a_road_study_through_the_library_is_its_csvs() {
    let dir = tempfile::tempdir().unwrap();
    ok(
        &[
            "road",
            "--speed",
            "40km/h,90km/h",
            "--realizations",
            "3",
            "--backend",
            "cpu",
            "--out",
            "r",
            "--no-plot",
            "-q",
        ],
        dir.path(),
    );
    let spec: RoadSpec = recorded(&dir.path().join("r_members.meta.json"));
    let prepared = prepare_road(&spec, Precision::F64).unwrap();
    let result = run_road(&spec, &prepared, &CpuBackend::new(None), &NoProgress).unwrap();
    same(&dir.path().join("r_members.csv"), &result.members_table());
    same(&dir.path().join("r_summary.csv"), &result.summary_table());
    // One realisation: no interval, empty cells rather than NaN.
    ok(
        &[
            "road",
            "--speed",
            "20",
            "--realizations",
            "1",
            "--backend",
            "cpu",
            "--out",
            "one",
            "--no-plot",
            "-q",
        ],
        dir.path(),
    );
    let spec: RoadSpec = recorded(&dir.path().join("one_summary.meta.json"));
    let prepared = prepare_road(&spec, Precision::F64).unwrap();
    let result = run_road(&spec, &prepared, &CpuBackend::new(None), &NoProgress).unwrap();
    let summary = result.summary_table();
    assert!(matches!(
        summary.column("a_w_m_s2_ci95_low").map(|c| &c.values),
        Some(ColumnValues::OptionalFloat(v)) if v == &[None]
    ));
    same(&dir.path().join("one_summary.csv"), &summary);
}

#[test]
fn a_map_and_a_basin_through_the_library_are_their_csvs() {
    use qcar::studies::basin::{BasinSpec, label_basin, run_basin};
    use qcar::studies::map::{MapSpec, attractors_table, cells_table, run_map};
    let dir = tempfile::tempdir().unwrap();
    // A map over a vehicle parameter (its own place column) with bistable cells.
    ok(
        &[
            "map",
            "--nf",
            "5",
            "--ny",
            "3",
            "--f-min",
            "0.6",
            "--f-max",
            "1.6",
            "--y-param",
            "k_s",
            "--y-min",
            "4000",
            "--y-max",
            "6000",
            "--phi0",
            "1",
            "--ics",
            "3",
            "--backend",
            "cpu",
            "--out",
            "m",
            "--no-plot",
            "-q",
        ],
        dir.path(),
    );
    let spec: MapSpec = recorded(&dir.path().join("m_cells.meta.json"));
    let cells = run_map(
        &CpuBackend::new(None),
        &spec,
        0..spec.cell_count(),
        &NoProgress,
    )
    .unwrap();
    same(&dir.path().join("m_cells.csv"), &cells_table(&spec, &cells));
    same(
        &dir.path().join("m_attractors.csv"),
        &attractors_table(&spec, &cells),
    );
    ok(
        &[
            "basin",
            "--f",
            "1.2",
            "--phi0",
            "1.2",
            "--res",
            "12x8",
            "--backend",
            "cpu",
            "--out",
            "b",
            "--no-plot",
            "-q",
        ],
        dir.path(),
    );
    let spec: BasinSpec = recorded(&dir.path().join("b_pixels.meta.json"));
    let w = spec.res.0 * spec.res.1;
    let pixels = run_basin(&CpuBackend::new(None), &spec, 0..w, &NoProgress).unwrap();
    let basin = label_basin(&spec, pixels);
    assert!(basin.attractors.len() > 1, "the test wants two attractors");
    same(&dir.path().join("b_pixels.csv"), &basin.pixels_table(&spec));
    same(
        &dir.path().join("b_attractors.csv"),
        &basin.attractors_table(),
    );
}
