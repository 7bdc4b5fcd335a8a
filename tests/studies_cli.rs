//! The study commands: outputs, plots, sharding, and their bad-input errors.

mod common;

use std::path::Path;

use common::{files, qcar};

/// The heavier, stiffer vehicle of the issue that asked for answers on any vehicle, as
/// `--param` flags.
const HEAVY: [&str; 16] = [
    "--param",
    "m_body=300",
    "--param",
    "m_wheel=40",
    "--param",
    "k_s=2e4",
    "--param",
    "b_s=1500",
    "--param",
    "e_s=2e5",
    "--param",
    "k_t=2e5",
    "--param",
    "b_t=100",
    "--param",
    "e_t=1e6",
];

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
            // The reference grid's: 150 log-spaced frequencies from 0.1 Hz.
            "--f-min",
            "0.1",
        ],
        dir.path(),
    );
    assert!(out.contains("jumps: none"), "{out}");
    assert!(!out.contains("hysteresis"), "{out}");
    assert_eq!(
        files(dir.path()),
        [
            "sweep.csv",
            "sweep.meta.json",
            "sweep.png",
            "sweep_jumps.csv",
            "sweep_jumps.meta.json"
        ]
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
    // The two peaks of docs/model.md: body near 0.535 Hz (x1), wheel in 11.25..11.55 Hz (x2),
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

/// The verdicts of a paper run, by claim id, from its claims.csv.
fn verdicts(dir: &Path) -> Vec<(String, String)> {
    let path = dir.join("claims.csv");
    let mut r = csv::Reader::from_path(&path).unwrap();
    assert_eq!(
        r.headers().unwrap().iter().collect::<Vec<_>>(),
        ["claim", "verdict", "value", "unit", "measured", "paper"]
    );
    rows(&path)
        .iter()
        .map(|r| (r[0].to_string(), r[1].to_string()))
        .collect()
}

#[test]
fn paper_report_sets_the_claims_beside_the_results() {
    let dir = tempfile::tempdir().unwrap();
    let out = ok(&["paper", "--out", "p", "--backend", "cpu"], dir.path());
    assert!(out.contains("stroboscopic period 1"), "{out}");
    // The case study: two peaks, no jump, period 1, a transient of about 29 periods.
    assert_eq!(
        verdicts(&dir.path().join("p")),
        [
            ("two_peaks".to_string(), "confirmed".to_string()),
            ("jump_at_upper_peak".into(), "not reproduced".into()),
            ("period_4t_at_1hz".into(), "not reproduced".into()),
            ("transient_34_periods".into(), "confirmed".into()),
            ("hysteresis_onset_body_m".into(), "confirmed".into()),
            ("hysteresis_onset_wheel_m".into(), "not reproduced".into()),
            ("tyre_contact_at_case_study".into(), "not reproduced".into()),
        ]
    );
    // Each verdict's number, in its unit: the cusp amplitude is the fold curves' (0.4641467
    // m, an independent continuation agrees), the transient 29 periods.
    let claims = rows(&dir.path().join("p").join("claims.csv"));
    let value = |id: &str| -> (f64, String) {
        let r = claims.iter().find(|r| &r[0] == id).unwrap();
        (r[2].parse().unwrap(), r[3].to_string())
    };
    let (cusp, unit) = value("hysteresis_onset_body_m");
    assert_eq!(unit, "m");
    assert!((cusp - 0.4641467).abs() < 1e-6, "{cusp}");
    assert_eq!(value("transient_34_periods"), (29.0, "periods".into()));
    assert_eq!(value("two_peaks"), (2.0, "peaks".into()));
    // Lift-off at the paper's amplitude, from the CSVs: the smooth sweep's tyre force
    // exceeds the wheel load (M + m) g in the wheel-hop band; the unilateral sweep of
    // the same band is airborne there, and its wheel peak is lower and earlier.
    let column = |rows: &[csv::StringRecord], header: &csv::StringRecord, name: &str| {
        let k = header.iter().position(|h| h == name).unwrap();
        rows.iter()
            .filter(|r| &r[2] == "up")
            .map(|r| (r[0].parse::<f64>().unwrap(), r[k].parse::<f64>().unwrap()))
            .collect::<Vec<_>>()
    };
    let read = |name: &str| {
        let path = dir.path().join("p").join(name);
        let header = csv::Reader::from_path(&path)
            .unwrap()
            .headers()
            .unwrap()
            .clone();
        (header, rows(&path))
    };
    let (sh, smooth) = read("fig2_3_transmission.csv");
    let (uh, lifted) = read("contact_unilateral_transmission.csv");
    let w = (400.0 + 10.0) * 9.81;
    let over: Vec<f64> = column(&smooth, &sh, "contact_lost_fraction")
        .into_iter()
        .filter(|p| p.1 > 0.0)
        .map(|p| p.0)
        .collect();
    assert!(!over.is_empty());
    assert!(over.iter().all(|f| (8.0..20.0).contains(f)), "{over:?}");
    let largest_amp = column(&smooth, &sh, "amp_tyre_force_n")
        .iter()
        .map(|p| p.1)
        .fold(0.0, f64::max);
    assert!(largest_amp > w, "{largest_amp}");
    let peak = |c: Vec<(f64, f64)>| {
        c.into_iter()
            .fold((0.0, 0.0), |a, p| if p.1 > a.1 { p } else { a })
    };
    let smooth_peak = peak(
        column(&smooth, &sh, "amp_x2_m")
            .into_iter()
            .filter(|p| (6.0..24.0).contains(&p.0))
            .collect(),
    );
    let lifted_peak = peak(column(&lifted, &uh, "amp_x2_m"));
    assert!(
        lifted_peak.0 < smooth_peak.0 && lifted_peak.1 < smooth_peak.1,
        "{lifted_peak:?} vs {smooth_peak:?}"
    );
    assert!(
        column(&lifted, &uh, "contact_lost_fraction")
            .iter()
            .any(|p| p.1 > 0.2)
    );
    assert!(
        out.contains("claim tyre_contact_at_case_study: not reproduced"),
        "{out}"
    );
    let report = std::fs::read_to_string(dir.path().join("p/report.md")).unwrap();
    assert!(report.contains("W = (M + m) g = 4022.1 N"), "{report}");
    assert!(report.contains("period 4T"), "{report}");
    assert!(report.contains("stroboscopic period 1 over"), "{report}");
    assert!(report.contains("the paper's case study"), "{report}");
    let t: usize = report
        .split("lasts ")
        .nth(1)
        .unwrap()
        .split_whitespace()
        .next()
        .unwrap()
        .parse()
        .unwrap();
    assert!((25..=35).contains(&t), "transient {t}");
    assert!(
        report.contains("0 jumps in the up and down sweeps"),
        "{report}"
    );
    assert!(report.contains("reports period 4"), "{report}");
    assert!(report.contains("body resonance"));
    // The exact onsets: each cusp lies below the amplitude where the sweeps first saw a
    // window, and there the sweeps' window lies inside the exact one (a sweep can only
    // leave its branch between the folds).
    for name in ["body", "wheel"] {
        let line = report
            .lines()
            .find(|l| l.starts_with(&format!("- {name} resonance: cusp at phi0 = ")))
            .unwrap_or_else(|| panic!("no exact onset for {name}: {report}"));
        let nums: Vec<f64> = line
            .replace("phi0", "")
            .split(|c: char| !(c.is_ascii_digit() || c == '.' || c == 'e'))
            .filter_map(|w| w.trim_matches('.').parse().ok())
            .collect();
        let [cusp, _, onset, lo, hi, slo, shi, ref more @ ..] = nums[..] else {
            panic!("{line}: {nums:?}")
        };
        assert!(cusp < onset, "{line}");
        assert!(lo <= slo && shi <= hi, "{line}");
        // The windows above the cusp widen with the amplitude.
        let mut last = 0.0;
        for w in more.chunks(3) {
            let [a, lo, hi] = w else { panic!("{line}") };
            assert!(*a > cusp && hi - lo > last, "{line}");
            last = hi - lo;
        }
    }
    for (name, size) in [
        ("fig2_transmission_x1.png", (1000, 650)),
        ("fig3_transmission_x2.png", (1000, 650)),
        ("fig4_time_x1.png", (1000, 500)),
        ("fig5_time_x2.png", (1000, 500)),
        ("fig6_strobe_x1v1_skip34.png", (900, 800)),
        ("fig7_strobe_x1v1_skip200.png", (900, 800)),
        ("fig8_strobe_x2v2_skip34.png", (900, 800)),
        ("fig9_strobe_x2v2_skip200.png", (900, 800)),
        ("fig_lift_off.png", (1000, 650)),
    ] {
        assert_eq!(png_size(&dir.path().join("p").join(name)), size, "{name}");
    }
    let strobe = rows(&dir.path().join("p/fig6_9_strobe.csv"));
    assert_eq!(strobe.len(), 5001);
    // Every CSV has its provenance beside it.
    for f in files(&dir.path().join("p")) {
        if let Some(stem) = f.strip_suffix(".csv") {
            assert!(
                dir.path()
                    .join("p")
                    .join(format!("{stem}.meta.json"))
                    .exists(),
                "{f}"
            );
        }
    }
    // The body peak in the report agrees with the linear model's 0.535 Hz.
    let body: f64 = report
        .split("body peak found (")
        .nth(1)
        .unwrap()
        .split_whitespace()
        .next()
        .unwrap()
        .parse()
        .unwrap();
    assert!((body - 0.535).abs() < 0.005, "body peak {body}");

    // A much stiffer tyre spring (e_t = 3e6 N/m^3) bends the wheel resonance: at the same
    // amplitude the sweeps jump near the upper peak, and the verdict follows, computed.
    let stiff = tempfile::tempdir().unwrap();
    ok(
        &[
            "paper",
            "--out",
            "p",
            "--backend",
            "cpu",
            "--param",
            "e_t=3e6",
            "--no-plot",
        ],
        stiff.path(),
    );
    let v = verdicts(&stiff.path().join("p"));
    assert_eq!(
        v[1],
        ("jump_at_upper_peak".into(), "confirmed".into()),
        "{v:?}"
    );
    // The stiff tyre's wheel cusp lies below the paper's amplitude, computed.
    assert!(
        v.contains(&("hysteresis_onset_wheel_m".into(), "confirmed".into())),
        "{v:?}"
    );
    let report = std::fs::read_to_string(stiff.path().join("p/report.md")).unwrap();
    assert!(report.contains("e_t = 3000000"), "{report}");
    assert!(!report.contains("the paper's case study"), "{report}");
    assert!(!stiff.path().join("p/fig2_transmission_x1.png").exists());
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
    assert!(
        String::from_utf8_lossy(&o.stderr)
            .contains("all 3 shards of the study (missing: shard 2/3)"),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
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
    assert_eq!(png_size(&whole.path().join("b.png")), (980, 820));
    let labels = rows(&whole.path().join("b_attractors.csv"));
    let total: f64 = labels.iter().map(|r| r[4].parse::<f64>().unwrap()).sum();
    assert!((total - 1.0).abs() < 1e-12);
}

/// Runs a study with bad arguments: exit status 2, `needle` in the message, no file.
fn rejected(args: &[&str], needle: &str) {
    common::assert_refused(args, needle);
}

#[test]
fn studies_reject_bad_input_before_work() {
    rejected(
        &["sweep", "--f-max", "0.05"],
        "invalid --f-max = 0.05: must be > --f-min = 0.3",
    );
    rejected(&["sweep", "--nf", "0"], "invalid --nf = 0");
    rejected(&["sweep", "--n", "0"], "invalid --nf = 0");
    rejected(
        &["sweep", "--f-min", "0", "--f-scale", "linear"],
        "invalid --f-min = 0",
    );
    rejected(&["sweep", "--phi0", "0.05,-1"], "invalid --phi0 = -1");
    rejected(&["sweep", "--record", "0"], "invalid --record = 0");
    rejected(
        &["sweep", "--record", "8"],
        "invalid --record = 8: must be >= --p-max = 16",
    );
    rejected(&["sweep", "--chunk", "8"], "invalid --record = 16");
    rejected(
        &["sweep", "--ics", "4", "--ic-gain", "0"],
        "invalid --ic-gain = 0",
    );
    rejected(&["sweep", "--direction", "sideways"], "sideways");
    rejected(&["sweep", "--tol", "2"], "invalid --tol = 2");
    rejected(
        &["sweep", "--max-periods", "10"],
        "invalid --max-periods = 10",
    );
    rejected(&["sweep", "--plot", "s.pdf"], "invalid --plot = s.pdf");
    rejected(
        &["sweep", "--f-min", "1e-5", "--f-max", "1e-3"],
        "invalid --f-min = 1e-5",
    );
    rejected(&["map", "--nf", "0"], "invalid --nf = 0");
    rejected(&["map", "--ny", "0"], "invalid --ny = 0");
    rejected(
        &["map", "--y-min", "2", "--y-max", "1"],
        "invalid --y-max = 1: must be > --y-min = 2",
    );
    rejected(
        &["map", "--f-min", "-1", "--f-scale", "linear"],
        "invalid --f-min = -1",
    );
    rejected(
        &["map", "--y-param", "mass", "--y-min", "1", "--y-max", "2"],
        "invalid --y-param = mass",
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
            "--y-scale",
            "linear",
        ],
        "invalid --y-min = -5",
    );
    rejected(
        &[
            "map",
            "--y-min",
            "-1",
            "--y-max",
            "1",
            "--y-scale",
            "linear",
        ],
        "invalid --y-min = -1",
    );
    rejected(&["map", "--ics", "0"], "invalid --ics = 0");
    rejected(&["map", "--shard", "3/3"], "shard 3/3");
    rejected(&["map", "--shard", "1-3"], "expected I/N");
    rejected(&["basin", "--res", "0x10"], "invalid --res = 0x10");
    rejected(&["basin", "--res", "10"], "expected WxH");
    rejected(&["basin", "--plane", "x1:y9"], "unknown plane `x1:y9`");
    rejected(
        &["basin", "--x-min", "5", "--x-max", "1"],
        "invalid --x-max = 1: must be finite and > --x-min = 5",
    );
    rejected(&["basin", "--x-range", "5,1"], "invalid --x-max = 1");
    rejected(&["basin", "--f", "0"], "invalid --f = 0");
    rejected(&["basin", "--phi0", "-1"], "invalid --phi0 = -1");
    rejected(&["basin", "--fixed", "0,nan,0,0"], "invalid --fixed");
    rejected(&["strobe", "--periods", "0"], "invalid --periods = 0");
    rejected(
        &["strobe", "--periods", "10", "--skip", "11"],
        "invalid --skip = 11",
    );
    rejected(&["strobe", "--f=-1"], "invalid --f = -1");
    rejected(&["strobe", "--f", "-1"], "invalid --f = -1");
    rejected(&["strobe", "--y0", "1,2"], "y0");
    rejected(&["paper", "--phi0", "-1"], "invalid --phi0 = -1");
    rejected(&["paper", "--param", "k_s=0"], "invalid k_s = 0");
    rejected(&["merge"], "SHARD");
    // Found in review: each names the flag the user typed, before any work.
    rejected(&["basin", "--f", "1e-6"], "invalid --f = 1e-6");
    rejected(
        &[
            "map",
            "--y-param",
            "k_t",
            "--y-min",
            "1e4",
            "--y-max",
            "2e4",
            "--phi0",
            "-1",
        ],
        "invalid --phi0 = -1",
    );
    rejected(&["paper", "--phi0", "0"], "invalid --phi0 = 0");
    rejected(
        &["strobe", "--periods", "70000"],
        "invalid --periods = 70000",
    );
    rejected(
        &["merge", "x.json", "--plot", "x.pdf"],
        "invalid --plot = x.pdf",
    );
    rejected(
        &[
            "sweep", "--p-max", "20000", "--record", "20000", "--chunk", "20000",
        ],
        "invalid --p-max = 20000",
    );
    rejected(
        &["sweep", "--transient", "18446744073709551615"],
        "invalid --transient = 18446744073709551615",
    );
}

/// Negative values go in without `=`, old spellings of flags keep working, `--plot` picks
/// the format from its extension and `--no-plot` and `-q` do what they say.
#[test]
fn one_vocabulary_with_the_old_names_kept() {
    let dir = tempfile::tempdir().unwrap();
    // The basin's own default range, typed out: negative values without `=`.
    let small = [
        "basin",
        "--res",
        "4x3",
        "--backend",
        "cpu",
        "--max-periods",
        "1024",
    ];
    let mut args = small.to_vec();
    args.extend([
        "--x-range",
        "-30,30",
        "--y-min",
        "-150",
        "--out",
        "a",
        "--no-plot",
    ]);
    ok(&args, dir.path());
    let mut args = small.to_vec();
    args.extend([
        "--x-min", "-30", "--x-max", "30", "--out", "b", "--plot", "b.svg",
    ]);
    ok(&args, dir.path());
    assert_eq!(
        std::fs::read(dir.path().join("a_pixels.csv")).unwrap(),
        std::fs::read(dir.path().join("b_pixels.csv")).unwrap()
    );
    assert!(!dir.path().join("a.png").exists());
    let svg = std::fs::read_to_string(dir.path().join("b.svg")).unwrap();
    assert!(
        svg.starts_with("<svg") && svg.contains("</svg>"),
        "{svg:.200}"
    );
    assert!(svg.contains("x₁ [m]"), "the axis label is text in the SVG");

    // sweep: --ics and its old name --multistart, --out with or without .csv, -q.
    let sweep = [
        "sweep",
        "--f-min",
        "0.6",
        "--f-max",
        "1.2",
        "--n",
        "4",
        "--phi0",
        "1",
        "--backend",
        "cpu",
    ];
    let mut args = sweep.to_vec();
    args.extend(["--ics", "2", "--out", "new", "--plot", "s.svg", "-q"]);
    let quiet = qcar(&args, dir.path());
    assert!(quiet.status.success());
    assert!(
        quiet.stdout.is_empty() && quiet.stderr.is_empty(),
        "{quiet:?}"
    );
    let mut args = sweep.to_vec();
    args.extend(["--multistart", "2", "--out", "old.csv", "--no-plot"]);
    ok(&args, dir.path());
    assert_eq!(
        std::fs::read(dir.path().join("new.csv")).unwrap(),
        std::fs::read(dir.path().join("old.csv")).unwrap()
    );
    assert!(dir.path().join("old_jumps.csv").exists());
    let svg = std::fs::read_to_string(dir.path().join("s.svg")).unwrap();
    assert!(svg.starts_with("<svg") && svg.contains("Transmission function"));
    // --f-scale linear and the old --linear give the same grid.
    let mut a = sweep.to_vec();
    a.extend(["--f-scale", "linear", "--out", "l1", "--no-plot", "-q"]);
    ok(&a, dir.path());
    let mut b = sweep.to_vec();
    b.extend(["--linear", "--out", "l2", "--no-plot", "-q"]);
    ok(&b, dir.path());
    let f: Vec<f64> = rows(&dir.path().join("l1.csv"))
        .iter()
        .map(|r| r[0].parse().unwrap())
        .collect();
    for (got, want) in f.iter().zip([0.6, 0.8, 1.0, 1.2]) {
        assert!((got - want).abs() < 1e-12, "{f:?}");
    }
    assert_eq!(
        std::fs::read(dir.path().join("l1.csv")).unwrap(),
        std::fs::read(dir.path().join("l2.csv")).unwrap()
    );
}

/// `qcar continue` writes the branch and its folds, and plots the branch over a sweep.
#[test]
fn continue_writes_the_branch_and_its_folds() {
    let dir = tempfile::tempdir().unwrap();
    let swept = ok(
        &[
            "sweep",
            "--phi0",
            "1",
            "--f-min",
            "0.3",
            "--f-max",
            "3",
            "--n",
            "20",
            "--out",
            "s",
            "--no-plot",
            "--backend",
            "cpu",
        ],
        dir.path(),
    );
    // The down sweep's jump carries the fold that ends its branch (the reference's lower
    // fold); on 20 frequencies the up sweep falls off its branch long before the upper
    // fold (its step leaves the orbit's basin), and says so.
    let jumps = rows(&dir.path().join("s_jumps.csv"));
    assert_eq!(jumps.len(), 2);
    for j in &jumps {
        assert_eq!(&j[7], "periodic", "{j:?}");
        if &j[1] == "down" {
            let fold: f64 = j[6].parse().unwrap();
            assert!((fold / 0.661921 - 1.0).abs() <= 1e-4, "{j:?}");
            assert_eq!(
                (&j[8][..], &j[9][..], &j[11][..]),
                ("fold", &j[6][..], "event")
            );
            let error: f64 = j[10].parse().unwrap();
            assert!(error > 0.0 && error < 1e-6, "{j:?}");
        } else {
            assert_eq!(
                (&j[6][..], &j[8][..], &j[11][..]),
                ("", "none", "basin"),
                "{j:?}"
            );
        }
    }
    assert!(
        swept.contains("the sweep's step left the orbit's basin")
            && swept.contains("further on it ends at its fold at f = 1.7171"),
        "{swept}"
    );
    let out = ok(
        &[
            "continue", "--phi0", "1", "--f-min", "0.3", "--f-max", "3", "--out", "c", "--over",
            "s.csv",
        ],
        dir.path(),
    );
    assert!(out.contains("fold at f = 1.71717"), "{out}");
    assert!(out.contains("fold at f = 0.66192"), "{out}");
    let branch = rows(&dir.path().join("c_branch.csv"));
    let header = csv::Reader::from_path(dir.path().join("c_branch.csv"))
        .unwrap()
        .headers()
        .unwrap()
        .clone();
    assert_eq!(
        header.iter().take(15).collect::<Vec<_>>(),
        [
            "branch",
            "point",
            "f_hz",
            "phi0_m",
            "x1_m",
            "v1_m_s",
            "x2_m",
            "v2_m_s",
            "amp_x1_m",
            "amp_x2_m",
            "amp_travel_m",
            "amp_tyre_force_n",
            "amp_body_acc_m_s2",
            "max_abs_mu",
            "stable"
        ]
    );
    assert!(branch.iter().any(|r| &r[14] == "false"));
    assert_eq!(header.iter().next_back(), Some("in_range"));
    let events = rows(&dir.path().join("c_events.csv"));
    assert_eq!(events.len(), 2);
    // Each event joins to the branch point it follows: its amplitude (monotone along the
    // branch through a fold, unlike f) lies between that point's and the next one's.
    for e in &events {
        assert_eq!(
            (&e[0][..], &e[2][..], &e[12][..]),
            ("0", "fold", "true"),
            "{e:?}"
        );
        let k: usize = e[1].parse().unwrap();
        let amp = |r: &csv::StringRecord| r[8].parse::<f64>().unwrap();
        let (a, b) = (amp(&branch[k]), amp(&branch[k + 1]));
        let at: f64 = e[5].parse().unwrap();
        assert!(at >= a.min(b) && at <= a.max(b), "{e:?} {a} {b}");
        let error: f64 = e[10].parse().unwrap();
        assert!(error > 0.0 && error < 1e-6, "{e:?}");
    }
    assert_eq!(png_size(&dir.path().join("c.png")), (1000, 1100));
    rejected(&["continue", "--f-min", "0"], "invalid --f-min = 0");
    rejected(
        &["continue", "--f", "1", "--phi0-max", "-1"],
        "invalid --phi0-max = -1",
    );
}

#[test]
fn folds_writes_the_curves_and_cusps_and_map_draws_them() {
    let dir = tempfile::tempdir().unwrap();
    let out = ok(&["folds", "--out", "k"], dir.path());
    assert!(out.contains("2 folds on the branch at phi0 = 1 m"), "{out}");
    assert!(out.contains("cusp at f = 0.59"), "{out}");
    let curves = rows(&dir.path().join("k_curves.csv"));
    assert!(curves.len() > 20);
    // The curve joins the two folds at 1 m, through the cusp.
    let phi0 = |r: &csv::StringRecord| r[2].parse::<f64>().unwrap();
    assert_eq!(phi0(&curves[0]), 1.0);
    assert_eq!(phi0(&curves[curves.len() - 1]), 1.0);
    let cusps = rows(&dir.path().join("k_cusps.csv"));
    assert_eq!(cusps.len(), 1);
    let lowest = curves.iter().map(phi0).fold(f64::INFINITY, f64::min);
    let cusp: f64 = cusps[0][1].parse().unwrap();
    assert!((cusp - lowest).abs() <= 1e-3 * cusp, "{cusp} vs {lowest}");
    assert_eq!(png_size(&dir.path().join("k.png")), (1000, 700));
    ok(
        &[
            "map",
            "--f-min",
            "0.5",
            "--f-max",
            "2",
            "--nf",
            "6",
            "--y-min",
            "0.4",
            "--y-max",
            "1",
            "--ny",
            "4",
            "--ics",
            "2",
            "--folds",
            "k_curves.csv",
            "--out",
            "m",
            "--backend",
            "cpu",
        ],
        dir.path(),
    );
    assert_eq!(png_size(&dir.path().join("m_attractors.png")), (1000, 720));
    let missing = qcar(&["map", "--folds", "none.csv", "--out", "m2"], dir.path());
    assert!(!missing.status.success());
    assert!(String::from_utf8_lossy(&missing.stderr).contains("none.csv"));
    assert!(!dir.path().join("m2_cells.csv").exists());
    rejected(
        &["map", "--folds", "k_curves.csv", "--y-param", "e_s"],
        "--y-param",
    );
    rejected(
        &["folds", "--phi0-max", "0.01"],
        "invalid --phi0-max = 0.01",
    );
}

/// A sweep that runs away after leaving its branch says so: the jump's `attractor_after`
/// is `diverged` (its amplitude NaN), in the file and in the printed line, not a bare NaN.
#[test]
fn a_jump_into_divergence_is_flagged() {
    let dir = tempfile::tempdir().unwrap();
    let out = ok(
        &[
            "sweep",
            "--n",
            "8",
            "--phi0",
            "0.5",
            "--f-min",
            "0.3",
            "--f-max",
            "3",
            "--param",
            "e_s=-1000",
            "--backend",
            "cpu",
            "--no-plot",
            "--out",
            "s",
        ],
        dir.path(),
    );
    let jumps = rows(&dir.path().join("s_jumps.csv"));
    assert!(!jumps.is_empty(), "{out}");
    for j in &jumps {
        assert_eq!(&j[7], "diverged", "{j:?}");
        assert_eq!(&j[5], "NaN", "{j:?}");
    }
    assert!(out.contains("-> diverged)"), "{out}");
}

/// `continue --from-attractors`: on a heavy vehicle with stiff cubic springs at 0.3 m, the
/// multistart at 13 and 18 Hz finds the branch from rest's orbits and a period-3
/// subharmonic; each attractor row names its branch, the period-3 branch is written and
/// said to run through an attractor. Its flags are checked before any work.
#[test]
fn continue_from_attractors_puts_every_attractor_on_a_branch() {
    let heavy = HEAVY;
    let dir = tempfile::tempdir().unwrap();
    let mut args = vec![
        "continue",
        "--phi0",
        "0.3",
        "--from-attractors",
        "13,18",
        "--ics",
        "32",
        "--out",
        "c",
        "--no-plot",
    ];
    args.extend(heavy);
    let said = ok(&args, dir.path());
    assert!(said.contains("(through an attractor)"), "{said}");
    assert!(said.contains("branch 1, period 3"), "{said}");
    let header = csv::Reader::from_path(dir.path().join("c_attractors.csv"))
        .unwrap()
        .headers()
        .unwrap()
        .clone();
    assert_eq!(
        header.iter().collect::<Vec<_>>(),
        [
            "f_hz", "phi0_m", "label", "kind", "period", "count", "amp_x1_m", "amp_x2_m", "branch",
            "note"
        ]
    );
    let attractors = rows(&dir.path().join("c_attractors.csv"));
    let branch_rows = rows(&dir.path().join("c_branch.csv"));
    let periodic: Vec<_> = attractors.iter().filter(|r| &r[3] == "periodic").collect();
    assert!(periodic.len() >= 4, "{attractors:?}");
    for r in &periodic {
        let b = &r[8];
        assert!(!b.is_empty(), "{r:?}");
        // Its branch is in the branch CSV, with orbits of its period.
        assert!(
            branch_rows.iter().any(|p| &p[0] == b && p[15] == r[4]),
            "{r:?}"
        );
    }
    assert!(periodic.iter().any(|r| &r[4] == "3"), "{attractors:?}");
    let mut bad = vec!["continue", "--phi0", "0.3", "--from-attractors", "50"];
    bad.extend(heavy);
    rejected(&bad, "invalid --from-attractors = 50");
    rejected(
        &["continue", "--ics", "4"],
        "invalid --ics = 4: must be given with --from-attractors only",
    );
    rejected(
        &["continue", "--from-attractors", "1", "--ics", "0"],
        "invalid --ics = 0",
    );
}

/// Steps per period too few for RK4 on the vehicle's fastest linear mode are refused
/// before any work, with the least count; a start that runs away names `--y0`.
#[test]
fn too_few_steps_and_a_runaway_start_blame_their_flags() {
    rejected(
        &["continue", "--steps-per-period", "4"],
        "invalid --steps-per-period = 4: must be >= 84 for forcing at 0.3 Hz",
    );
    rejected(
        &["orbit", "--steps-per-period", "4"],
        "invalid --steps-per-period = 4: must be >= 26 for forcing at 1 Hz",
    );
    let dir = tempfile::tempdir().unwrap();
    let o = qcar(&["continue", "--y0", "1000,0,0,0", "--no-plot"], dir.path());
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success(), "{err}");
    assert!(err.contains("started from --y0 = 1000,0,0,0"), "{err}");
    assert!(files(dir.path()).is_empty(), "{:?}", files(dir.path()));
}

/// Every study takes its default frequencies from the vehicle's linear modes (as `paper`
/// does): the paper's vehicle keeps its round 0.3..30 Hz (`sweep`, `map`, `ensemble`,
/// `continue`), 0.3..3 Hz (`folds`) and 1 Hz (`orbit`); a heavier, stiffer one (body mode
/// 1.257 Hz, wheel 11.63 Hz) gets 0.7..30 Hz, 0.7..7 Hz and 2.3 Hz.
#[test]
fn default_frequencies_follow_the_linear_modes() {
    let dir = tempfile::tempdir().unwrap();
    let heavy = HEAVY;
    let with = |args: &[&str], vehicle: &[&str]| {
        let mut all = args.to_vec();
        all.extend(vehicle);
        ok(&all, dir.path())
    };
    let said = with(&["orbit"], &[]);
    assert!(said.contains("at f = 1 Hz"), "{said}");
    let said = with(&["orbit"], &heavy);
    assert!(said.contains("at f = 2.3 Hz"), "{said}");
    let said = with(&["continue", "--phi0", "0.05", "--no-plot"], &heavy);
    assert!(said.contains("from f = 0.7 to 30 Hz"), "{said}");
    let said = with(&["folds", "--phi0-max", "0.3", "--no-plot"], &heavy);
    assert!(said.contains("from 0.7 to 7 Hz"), "{said}");
    // The first and last frequency of each scanning study's CSV.
    let ends = |file: &str, column: usize| {
        let f: Vec<f64> = rows(&dir.path().join(file))
            .iter()
            .map(|r| r[column].parse().unwrap())
            .collect();
        let lo = f.iter().copied().fold(f64::INFINITY, f64::min);
        let hi = f.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        (lo, hi)
    };
    for (vehicle, range) in [(&[][..], (0.3, 30.0)), (&heavy[..], (0.7, 30.0))] {
        let cheap = ["--periods", "4", "--record", "2", "--out", "e.csv"];
        with(&[&["ensemble", "--nf", "5"][..], &cheap].concat(), vehicle);
        assert_eq!(ends("e.csv", 1), range);
        let cheap = ["--nf", "3", "--backend", "cpu", "--no-plot", "--out", "s"];
        with(
            &[&["sweep", "--direction", "up"][..], &cheap].concat(),
            vehicle,
        );
        assert_eq!(ends("s.csv", 0), range);
        let cheap = ["--nf", "2", "--ny", "2", "--ics", "1", "--backend", "cpu"];
        let map = [&["map", "--no-plot", "--out", "m"][..], &cheap].concat();
        with(&map, vehicle);
        assert_eq!(ends("m_cells.csv", 3), range);
    }
}

/// `sweep --explain` continues the branches its jumps leave and land on: on the heavy,
/// stiff vehicle at 0.3 m every jump leaves and lands on a periodic orbit's branch, the
/// event it names is an event of that branch in the events CSV, and the sweep's state
/// before each jump lies on the branch CSV's points.
#[test]
fn sweep_explain_draws_the_branches_its_jumps_leave_and_land_on() {
    let dir = tempfile::tempdir().unwrap();
    let said = ok(
        &[
            "sweep",
            "--phi0",
            "0.3",
            "--n",
            "60",
            "--explain",
            "--out",
            "s",
            "--no-plot",
            "--backend",
            "cpu",
        ]
        .into_iter()
        .chain(HEAVY)
        .collect::<Vec<_>>(),
        dir.path(),
    );
    let jumps = rows(&dir.path().join("s_jumps.csv"));
    assert!(jumps.len() >= 2, "{said}");
    let lines: Vec<&str> = said
        .lines()
        .filter(|l| l.contains(" and lands on "))
        .collect();
    assert_eq!(lines.len(), jumps.len(), "{said}");
    for l in &lines {
        assert!(!l.contains("no branch"), "{l}");
    }
    let branch = rows(&dir.path().join("s_branch.csv"));
    let events = rows(&dir.path().join("s_events.csv"));
    let header = csv::Reader::from_path(dir.path().join("s_jumps.csv"))
        .unwrap()
        .headers()
        .unwrap()
        .clone();
    let col = |name: &str| header.iter().position(|h| h == name).unwrap();
    for j in &jumps {
        let event: f64 = match j[col("event_hz")].parse() {
            Ok(f) => f,
            Err(_) => continue,
        };
        assert!(
            events
                .iter()
                .any(|e| (e[3].parse::<f64>().unwrap() - event).abs() < 1e-5),
            "{j:?} {events:?}"
        );
    }
    // The state before a jump (amp x1 at f_from) is on a branch: between two of its points.
    let amp = header.iter().position(|h| h == "amp_x1_before_m").unwrap();
    for j in &jumps {
        let f: f64 = j[col("f_from_hz")].parse().unwrap();
        let a: f64 = j[amp].parse().unwrap();
        let near = branch.windows(2).any(|w| {
            let (f0, f1): (f64, f64) = (w[0][2].parse().unwrap(), w[1][2].parse().unwrap());
            let (a0, a1): (f64, f64) = (w[0][8].parse().unwrap(), w[1][8].parse().unwrap());
            w[0][0] == w[1][0]
                && (f - f0) * (f - f1) <= 0.0
                && f0 != f1
                && ((a0 + (f - f0) / (f1 - f0) * (a1 - a0)) - a).abs() < 2e-2 * a
        });
        assert!(near, "{j:?}");
    }
}

/// One vocabulary: values take units (`--f 1Hz --phi0 5cm` is `--f 1 --phi0 0.05`, bit
/// for bit), `continue --phi0` takes a list (one branch per amplitude), the map's phi0
/// axis is `--phi0-min/--phi0-max`, the frequency count is `--nf` (the old `--n` still
/// works), and a folder prefix `DIR/` is created.
#[test]
fn one_vocabulary_units_lists_and_folders() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    ok(
        &["orbit", "--f", "1Hz", "--phi0", "5cm", "--out", "a.csv"],
        d,
    );
    ok(
        &["orbit", "--f", "1", "--phi0", "0.05", "--out", "b.csv"],
        d,
    );
    let rows = |name: &str| std::fs::read_to_string(d.join(name)).unwrap();
    assert_eq!(rows("a.csv"), rows("b.csv"));
    let text = ok(
        &[
            "continue",
            "--phi0",
            "0.5,1",
            "--f-min",
            "0.3",
            "--f-max",
            "3",
            "--no-plot",
            "--out",
            "c",
        ],
        d,
    );
    assert!(text.contains("fold at f = 0.6034"), "{text}");
    assert!(text.contains("fold at f = 1.71717"), "{text}");
    let branch = rows("c_branch.csv");
    let phi0s: std::collections::BTreeSet<&str> = branch
        .lines()
        .skip(1)
        .map(|l| l.split(',').nth(3).unwrap())
        .collect();
    assert_eq!(phi0s.len(), 2, "{phi0s:?}");
    let text = ok(
        &[
            "map",
            "--phi0-min",
            "0.1",
            "--phi0-max",
            "0.2",
            "--nf",
            "3",
            "--ny",
            "2",
            "--ics",
            "1",
            "--no-plot",
            "--out",
            "m",
        ],
        d,
    );
    assert!(text.contains("wrote m_cells.csv"), "{text}");
    let cells = rows("m_cells.csv");
    assert!(cells.lines().nth(1).unwrap().contains(",0.1,"), "{cells}");
    ok(&["sweep", "--nf", "4", "--no-plot", "--out", "new/"], d);
    assert!(d.join("new/sweep.csv").exists());
    ok(&["sweep", "--n", "4", "--no-plot", "--out", "old"], d);
    assert_eq!(
        rows("old.csv").lines().count(),
        rows("new/sweep.csv").lines().count()
    );
    // A mistyped folder inside a prefix is still refused, not created.
    let o = qcar(&["sweep", "--nf", "4", "--out", "nowhere/s"], d);
    assert_eq!(o.status.code(), Some(2));
    assert!(!d.join("nowhere").exists());
}

/// A sidecar says where and from what the run came, and what it ran: the working
/// directory, the build's commit (where built in a git checkout), every column with its
/// unit, and the study's resolved settings (the sweep's grid is the CSV's frequencies).
#[test]
fn a_sidecar_records_the_settings_the_directory_the_commit_and_the_units() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    ok(&["sweep", "--nf", "5", "--no-plot", "--out", "s"], d);
    let meta: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(d.join("s.meta.json")).unwrap()).unwrap();
    let cwd = std::fs::canonicalize(d).unwrap();
    let recorded = std::fs::canonicalize(meta["working_directory"].as_str().unwrap()).unwrap();
    assert_eq!(recorded, cwd);
    match &meta["git_commit"] {
        serde_json::Value::Null => {}
        serde_json::Value::String(c) => {
            assert!(
                c.len() == 40 && c.chars().all(|x| x.is_ascii_hexdigit()),
                "{c}"
            )
        }
        other => panic!("{other}"),
    }
    let header: Vec<String> = csv::Reader::from_path(d.join("s.csv"))
        .unwrap()
        .headers()
        .unwrap()
        .iter()
        .map(str::to_string)
        .collect();
    let columns = meta["columns"].as_array().unwrap();
    assert_eq!(columns.len(), header.len());
    for (c, h) in columns.iter().zip(&header) {
        assert_eq!(c["name"].as_str().unwrap(), h);
    }
    let unit = |name: &str| {
        columns
            .iter()
            .find(|c| c["name"] == name)
            .map(|c| c["unit"].as_str().unwrap().to_string())
    };
    assert_eq!(unit("f_hz").as_deref(), Some("Hz"));
    assert_eq!(unit("amp_body_acc_m_s2").as_deref(), Some("m/s^2"));
    assert_eq!(unit("direction").as_deref(), Some(""));
    let grid: Vec<f64> = meta["study"]["frequencies"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_f64().unwrap())
        .collect();
    let mut swept: Vec<f64> = rows(&d.join("s.csv"))
        .iter()
        .map(|r| r[0].parse().unwrap())
        .collect();
    swept.sort_by(f64::total_cmp);
    swept.dedup();
    assert_eq!(swept, grid);
}
