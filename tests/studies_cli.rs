//! The study commands: outputs, plots, sharding, and their bad-input errors.

mod common;

use std::path::Path;

use common::{files, qcar};

fn ok(args: &[&str], dir: &Path) -> String {
    let o = qcar(args, dir);
    assert!(
        o.status.success(),
        "{args:?}: {}",
        String::from_utf8_lossy(&o.stderr)
    );
    String::from_utf8_lossy(&o.stdout).into_owned()
}

fn png_size(path: &Path) -> (u32, u32) {
    image::image_dimensions(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

fn rows(path: &Path) -> Vec<csv::StringRecord> {
    csv::Reader::from_path(path)
        .unwrap()
        .records()
        .map(|r| r.unwrap())
        .collect()
}

#[test]
fn sweep_cli_reproduces_the_reference_sweep() {
    let dir = tempfile::tempdir().unwrap();
    let out = ok(
        &[
            "sweep",
            "--phi0",
            "0.05",
            "--direction",
            "both",
            "--backend",
            "cpu",
        ],
        dir.path(),
    );
    assert!(out.contains("jumps: none"), "{out}");
    assert!(!out.contains("hysteresis"), "{out}");
    assert_eq!(
        files(dir.path()),
        ["sweep.csv", "sweep.png", "sweep_jumps.csv"]
    );
    assert_eq!(png_size(&dir.path().join("sweep.png")), (1000, 1100));
    assert_eq!(rows(&dir.path().join("sweep_jumps.csv")).len(), 0);
    let sweep = rows(&dir.path().join("sweep.csv"));
    assert_eq!(sweep.len(), 300);
    let reference = common::read_records("sweep_phi0_0.05.csv");
    for r in &sweep {
        let f: f64 = r[0].parse().unwrap();
        let want = reference
            .iter()
            .find(|w| w[1] == r[2] && (common::num(&w[0]) - f).abs() <= 1e-9 * f)
            .expect("the default grid is the reference grid");
        for (col, refcol) in [(5, 2), (6, 3)] {
            let got: f64 = r[col].parse().unwrap();
            let w = common::num(&want[refcol]);
            assert!((got - w).abs() <= 1e-5 * w, "f = {f}: {got} vs {w}");
        }
        assert_eq!(&r[4], "1");
        assert_eq!(&r[12], "periodic");
    }
    // The two peaks of physics.md: body near 0.535 Hz (x1), wheel in 11.25..11.55 Hz (x2),
    // to the grid's resolution (4 % per step).
    let peak = |col: usize, lo: f64, hi: f64| {
        sweep
            .iter()
            .filter(|r| &r[2] == "up")
            .map(|r| (r[0].parse::<f64>().unwrap(), r[col].parse::<f64>().unwrap()))
            .filter(|(f, _)| *f >= lo && *f <= hi)
            .max_by(|a, b| a.1.total_cmp(&b.1))
            .unwrap()
            .0
    };
    let body = peak(10, 0.1, 3.0);
    let wheel = peak(11, 3.0, 30.0);
    assert!((body / 0.535 - 1.0).abs() < 0.04, "body peak {body}");
    assert!(
        wheel > 11.25 / 1.04 && wheel < 11.55 * 1.04,
        "wheel peak {wheel}"
    );
}

#[test]
fn strobe_cli_reports_period_one_and_the_transient() {
    let dir = tempfile::tempdir().unwrap();
    let out = ok(
        &[
            "strobe",
            "--periods",
            "400",
            "--skip",
            "34",
            "--backend",
            "cpu",
        ],
        dir.path(),
    );
    assert!(out.contains("stroboscopic period 1"), "{out}");
    let t: usize = out
        .split("transient ")
        .nth(1)
        .unwrap()
        .split_whitespace()
        .next()
        .unwrap()
        .parse()
        .unwrap();
    assert!((25..=35).contains(&t), "{out}");
    assert_eq!(rows(&dir.path().join("strobe.csv")).len(), 401 - 34);
    assert_eq!(png_size(&dir.path().join("strobe_x1v1.png")), (900, 800));
    assert_eq!(png_size(&dir.path().join("strobe_x2v2.png")), (900, 800));
    assert_eq!(
        png_size(&dir.path().join("strobe_time_x1.png")),
        (1000, 500)
    );
    assert_eq!(
        png_size(&dir.path().join("strobe_time_x2.png")),
        (1000, 500)
    );
}

#[test]
fn paper_report_sets_the_claims_beside_the_results() {
    let dir = tempfile::tempdir().unwrap();
    let out = ok(&["paper", "--out", "p", "--backend", "cpu"], dir.path());
    assert!(out.contains("stroboscopic period 1"), "{out}");
    let report = std::fs::read_to_string(dir.path().join("p/report.md")).unwrap();
    assert!(report.contains("period 4T"), "{report}");
    assert!(report.contains("stroboscopic period 1;"), "{report}");
    let t: usize = report
        .split("transient ")
        .nth(1)
        .unwrap()
        .split_whitespace()
        .next()
        .unwrap()
        .parse()
        .unwrap();
    assert!((25..=35).contains(&t), "transient {t}");
    assert!(report.contains("0 jumps"), "{report}");
    assert!(report.contains("reports period 4"), "{report}");
    assert!(report.contains("body resonance"));
    for (name, size) in [
        ("fig2_transmission_x1.png", (1000, 650)),
        ("fig3_transmission_x2.png", (1000, 650)),
        ("fig4_time_x1.png", (1000, 500)),
        ("fig5_time_x2.png", (1000, 500)),
        ("fig6_strobe_x1v1_skip34.png", (900, 800)),
        ("fig7_strobe_x1v1_skip200.png", (900, 800)),
        ("fig8_strobe_x2v2_skip34.png", (900, 800)),
        ("fig9_strobe_x2v2_skip200.png", (900, 800)),
    ] {
        assert_eq!(png_size(&dir.path().join("p").join(name)), size, "{name}");
    }
    let strobe = rows(&dir.path().join("p/fig6_9_strobe.csv"));
    assert_eq!(strobe.len(), 5001);
    // The body peak in the report agrees with physics.md.
    let body: f64 = report
        .split("body peak ")
        .nth(1)
        .unwrap()
        .split_whitespace()
        .next()
        .unwrap()
        .parse()
        .unwrap();
    assert!((body - 0.535).abs() < 0.005, "body peak {body}");
}

const MAP: [&str; 16] = [
    "map",
    "--f-min",
    "0.5",
    "--f-max",
    "1.5",
    "--nf",
    "7",
    "--y-min",
    "0.4",
    "--y-max",
    "1.2",
    "--ny",
    "2",
    "--ics",
    "3",
    "--backend",
];

#[test]
fn sharded_map_and_basin_merge_to_the_whole_run() {
    let whole = tempfile::tempdir().unwrap();
    let mut args = MAP.to_vec();
    args.extend(["cpu", "--out", "m"]);
    ok(&args, whole.path());
    let sharded = tempfile::tempdir().unwrap();
    for i in 0..3 {
        let shard = format!("{i}/3");
        let mut args = MAP.to_vec();
        args.extend(["cpu", "--out", "m", "--shard", &shard]);
        ok(&args, sharded.path());
    }
    // Any order of the shard files.
    ok(
        &[
            "merge",
            "m.shard-2-of-3.json",
            "m.shard-0-of-3.json",
            "m.shard-1-of-3.json",
            "--out",
            "m",
        ],
        sharded.path(),
    );
    for name in [
        "m_cells.csv",
        "m_attractors.csv",
        "m_attractors.png",
        "m_transmissibility_x1.png",
        "m_transmissibility_x2.png",
        "m_period.png",
    ] {
        let a = std::fs::read(whole.path().join(name)).unwrap();
        let b = std::fs::read(sharded.path().join(name)).unwrap();
        assert!(
            a == b,
            "{name} differs between the whole and the merged map"
        );
    }
    assert_eq!(
        png_size(&whole.path().join("m_attractors.png")),
        (1000, 720)
    );
    assert_eq!(rows(&whole.path().join("m_cells.csv")).len(), 14);

    // Merging refuses an incomplete or repeated set.
    let o = qcar(
        &[
            "merge",
            "m.shard-0-of-3.json",
            "m.shard-1-of-3.json",
            "--out",
            "x",
        ],
        sharded.path(),
    );
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("all 3 shards"));
    let o = qcar(
        &[
            "merge",
            "m.shard-0-of-3.json",
            "m.shard-0-of-3.json",
            "m.shard-2-of-3.json",
            "--out",
            "x",
        ],
        sharded.path(),
    );
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("exactly once"));
    // ... and shards of different studies.
    let other = tempfile::tempdir().unwrap();
    let mut args = MAP.to_vec();
    args.extend(["cpu", "--out", "m", "--shard", "1/3", "--seed", "2"]);
    ok(&args, other.path());
    std::fs::copy(
        other.path().join("m.shard-1-of-3.json"),
        sharded.path().join("other.json"),
    )
    .unwrap();
    let o = qcar(
        &[
            "merge",
            "m.shard-0-of-3.json",
            "other.json",
            "m.shard-2-of-3.json",
            "--out",
            "x",
        ],
        sharded.path(),
    );
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("another specification"));
    assert!(!sharded.path().join("x_cells.csv").exists());

    // A basin in three shards.
    let basin = ["basin", "--res", "9x7", "--backend", "cpu", "--out", "b"];
    ok(&basin, whole.path());
    for i in 0..3 {
        let shard = format!("{i}/3");
        let mut args = basin.to_vec();
        args.extend(["--shard", &shard]);
        ok(&args, sharded.path());
    }
    ok(
        &[
            "merge",
            "b.shard-0-of-3.json",
            "b.shard-1-of-3.json",
            "b.shard-2-of-3.json",
        ],
        sharded.path(),
    );
    for (whole_name, merged_name) in [
        ("b_pixels.csv", "basin_pixels.csv"),
        ("b_attractors.csv", "basin_attractors.csv"),
        ("b.png", "basin.png"),
    ] {
        let a = std::fs::read(whole.path().join(whole_name)).unwrap();
        let b = std::fs::read(sharded.path().join(merged_name)).unwrap();
        assert!(
            a == b,
            "{whole_name} differs between the whole and the merged basin"
        );
    }
    assert_eq!(png_size(&whole.path().join("b.png")), (900, 820));
    let labels = rows(&whole.path().join("b_attractors.csv"));
    let total: f64 = labels.iter().map(|r| r[4].parse::<f64>().unwrap()).sum();
    assert!((total - 1.0).abs() < 1e-12);
}

/// Runs a study with bad arguments: exit status 2, `needle` in the message, no file.
fn rejected(args: &[&str], needle: &str) {
    let dir = tempfile::tempdir().unwrap();
    let o = qcar(args, dir.path());
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{args:?}: {err}");
    assert!(err.contains(needle), "{args:?}: `{err}` lacks `{needle}`");
    assert!(
        files(dir.path()).is_empty(),
        "{args:?} left {:?}",
        files(dir.path())
    );
}

#[test]
fn studies_reject_bad_input_before_work() {
    rejected(&["sweep", "--f-max", "0.05"], "invalid f_max = 0.05");
    rejected(&["sweep", "--n", "0"], "invalid n = 0");
    rejected(&["sweep", "--f-min", "0", "--linear"], "invalid f = 0");
    rejected(&["sweep", "--phi0", "0.05,-1"], "invalid phi0 = -1");
    rejected(&["sweep", "--record", "0"], "invalid record_periods = 0");
    rejected(&["sweep", "--record", "8"], "invalid record_periods = 8");
    rejected(&["sweep", "--chunk", "8"], "invalid record_periods = 16");
    rejected(
        &["sweep", "--multistart", "4", "--ic-gain", "0"],
        "invalid ic_gain = 0",
    );
    rejected(&["sweep", "--direction", "sideways"], "sideways");
    rejected(&["sweep", "--tol", "2"], "invalid amplitude_tol = 2");
    rejected(
        &["sweep", "--max-periods", "10"],
        "invalid max_periods = 10",
    );
    rejected(&["map", "--nf", "0"], "invalid nf = 0");
    rejected(&["map", "--ny", "0"], "invalid ny = 0");
    rejected(
        &["map", "--y-min", "2", "--y-max", "1"],
        "invalid phi0_m_max = 1",
    );
    rejected(
        &["map", "--f-min", "-1", "--f-linear"],
        "invalid f_min = -1",
    );
    rejected(
        &["map", "--y-param", "mass", "--y-min", "1", "--y-max", "2"],
        "invalid y_param = mass",
    );
    rejected(
        &[
            "map",
            "--y-param",
            "k_t",
            "--y-min",
            "-5",
            "--y-max",
            "5",
            "--y-linear",
        ],
        "invalid k_t = -5",
    );
    rejected(&["map", "--ics", "0"], "invalid ics = 0");
    rejected(&["map", "--shard", "3/3"], "shard 3/3");
    rejected(&["map", "--shard", "1-3"], "expected I/N");
    rejected(&["basin", "--res", "0x10"], "invalid res = 0x10");
    rejected(&["basin", "--res", "10"], "expected WxH");
    rejected(&["basin", "--plane", "x1:y9"], "unknown plane `x1:y9`");
    rejected(&["basin", "--x-range", "5,1"], "invalid x_range = 5,1");
    rejected(&["basin", "--f", "0"], "invalid f = 0");
    rejected(&["basin", "--phi0", "-1"], "invalid phi0 = -1");
    rejected(&["basin", "--fixed", "0,nan,0,0"], "invalid fixed");
    rejected(&["strobe", "--periods", "0"], "invalid periods = 0");
    rejected(
        &["strobe", "--periods", "10", "--skip", "11"],
        "invalid skip = 11",
    );
    rejected(&["strobe", "--f=-1"], "invalid f = -1");
    rejected(&["strobe", "--y0", "1,2"], "y0");
    rejected(&["merge"], "SHARD");
}
