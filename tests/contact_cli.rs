//! `--contact` on the command line: the flag and its config key, the per-member
//! `contact_lost_fraction` columns, the smooth run's warning and the unilateral run's
//! lift-off line (each consistent with its own CSV), the map's contact-loss region, and
//! bad contact input refused before work.

mod common;

use std::path::Path;

use common::{files, qcar, stderr, stdout};

fn run_ok(args: &[&str], dir: &Path) -> (String, String) {
    let o = qcar(args, dir);
    assert!(o.status.success(), "{args:?}: {}", stderr(&o));
    (stdout(&o), stderr(&o))
}

/// `(f, contact_lost_fraction)` of a CSV's rows (the first column is the frequency unless
/// `f_column` says otherwise).
fn fractions(path: &Path, f_column: &str, column: &str) -> Vec<(f64, f64)> {
    let mut r = csv::Reader::from_path(path).unwrap();
    let h = r.headers().unwrap().clone();
    let fi = h.iter().position(|c| c == f_column).unwrap();
    let ci = h
        .iter()
        .position(|c| c == column)
        .unwrap_or_else(|| panic!("{}: no {column} in {h:?}", path.display()));
    r.records()
        .map(|r| {
            let r = r.unwrap();
            (r[fi].parse().unwrap(), r[ci].parse().unwrap())
        })
        .collect()
}

/// The two frequencies of "between A and B Hz" in a message.
fn range_in(text: &str) -> (f64, f64) {
    let rest = text
        .split("between ")
        .nth(1)
        .unwrap_or_else(|| panic!("{text}"));
    let mut words = rest.split_whitespace();
    let lo = words.next().unwrap().parse().unwrap();
    assert_eq!(words.next(), Some("and"));
    let hi = words.next().unwrap().parse().unwrap();
    (lo, hi)
}

const SWEEP: [&str; 13] = [
    "sweep",
    "--phi0",
    "0.05",
    "--f-min",
    "5",
    "--f-max",
    "20",
    "--n",
    "31",
    "--no-plot",
    "--backend",
    "cpu",
    "--out",
];

#[test]
fn sweeps_report_where_the_tyre_leaves_the_road() {
    let dir = tempfile::tempdir().unwrap();
    let mut smooth_args = SWEEP.to_vec();
    smooth_args.push("smooth");
    let (out, err) = run_ok(&smooth_args, dir.path());
    let warning = err
        .lines()
        .find(|l| l.starts_with("warning: the dynamic tyre force exceeds"))
        .unwrap_or_else(|| panic!("no warning: {err}"));
    assert!(warning.contains("--contact unilateral"), "{warning}");
    assert!(!out.contains("lift-off"), "{out}");
    let mut uni_args = SWEEP.to_vec();
    uni_args.extend(["uni", "--contact", "unilateral"]);
    let (out, err) = run_ok(&uni_args, dir.path());
    assert!(!err.contains("warning: the dynamic tyre force"), "{err}");
    let line = out
        .lines()
        .find(|l| l.starts_with("lift-off: the wheel leaves the road"))
        .unwrap_or_else(|| panic!("no lift-off line: {out}"));
    // Each message names the range its own CSV shows, in the wheel-hop band.
    for (prefix, message) in [("smooth", warning), ("uni", line)] {
        let rows = fractions(
            &dir.path().join(format!("{prefix}.csv")),
            "f_hz",
            "contact_lost_fraction",
        );
        let lost: Vec<f64> = rows.iter().filter(|r| r.1 > 0.0).map(|r| r.0).collect();
        let (lo, hi) = range_in(message);
        let (min, max) = lost
            .iter()
            .fold((f64::INFINITY, 0.0f64), |(a, b), &f| (a.min(f), b.max(f)));
        assert!(
            (lo - min).abs() < 1e-3 && (hi - max).abs() < 1e-3,
            "{message}"
        );
        assert!(min > 8.0 && max < 20.0, "{min} {max}");
        assert!(rows.iter().all(|r| (0.0..1.0).contains(&r.1)), "{rows:?}");
        // Below the band the tyre stays on the road.
        assert!(rows.iter().filter(|r| r.0 < 7.0).all(|r| r.1 == 0.0));
    }
    // The same vehicle from a config file gives the same numbers.
    std::fs::write(
        dir.path().join("v.toml"),
        "[vehicle]\ncontact = \"unilateral\"\ng = 9.81\n",
    )
    .unwrap();
    let mut toml_args = SWEEP.to_vec();
    toml_args.extend(["toml", "--config", "v.toml"]);
    run_ok(&toml_args, dir.path());
    assert_eq!(
        std::fs::read(dir.path().join("uni.csv")).unwrap(),
        std::fs::read(dir.path().join("toml.csv")).unwrap()
    );
    // Stronger gravity holds the wheel down: no lift-off anywhere at g = 100 m/s^2.
    let mut heavy = SWEEP.to_vec();
    heavy.extend(["heavy", "--contact", "unilateral", "--param", "g=100"]);
    let (out, _) = run_ok(&heavy, dir.path());
    assert!(!out.contains("lift-off"), "{out}");
    let rows = fractions(
        &dir.path().join("heavy.csv"),
        "f_hz",
        "contact_lost_fraction",
    );
    assert!(rows.iter().all(|r| r.1 == 0.0), "{rows:?}");
}

#[test]
fn ensemble_and_map_carry_the_contact_loss() {
    let dir = tempfile::tempdir().unwrap();
    run_ok(
        &[
            "ensemble",
            "--f-min",
            "5",
            "--f-max",
            "20",
            "--n",
            "16",
            "--phi0",
            "0.05",
            "--contact",
            "unilateral",
            "--backend",
            "cpu",
            "--out",
            "e.csv",
        ],
        dir.path(),
    );
    let rows = fractions(&dir.path().join("e.csv"), "f_hz", "contact_lost_fraction");
    assert!(rows.iter().any(|r| r.1 > 0.2), "{rows:?}");
    assert!(rows.iter().filter(|r| r.0 < 7.0).all(|r| r.1 == 0.0));
    let (out, _) = run_ok(
        &[
            "map",
            "--f-min",
            "6",
            "--f-max",
            "16",
            "--nf",
            "3",
            "--y-min",
            "0.01",
            "--y-max",
            "0.08",
            "--ny",
            "2",
            "--ics",
            "2",
            "--contact",
            "unilateral",
            "--backend",
            "cpu",
            "--out",
            "m",
        ],
        dir.path(),
    );
    assert!(out.contains("lift-off"), "{out}");
    let cells = fractions(&dir.path().join("m_cells.csv"), "f_hz", "n_attractors");
    assert_eq!(cells.len(), 6);
    let mut r = csv::Reader::from_path(dir.path().join("m_cells.csv")).unwrap();
    let h = r.headers().unwrap().clone();
    let k = h
        .iter()
        .position(|c| c == "max_contact_lost_fraction")
        .unwrap();
    let values: Vec<String> = r.records().map(|r| r.unwrap()[k].to_string()).collect();
    // The small amplitude stays on the road, the large one leaves it at some frequency.
    assert!(values[..3].iter().all(|v| v == "0"), "{values:?}");
    assert!(
        values[3..].iter().any(|v| v.parse::<f64>().unwrap() > 0.0),
        "{values:?}"
    );
    assert!(dir.path().join("m_contact_lost.png").exists());
    let atts = fractions(
        &dir.path().join("m_attractors.csv"),
        "f_hz",
        "contact_lost_fraction",
    );
    assert!(atts.iter().any(|a| a.1 > 0.0), "{atts:?}");
}

#[test]
fn bad_contact_input_is_refused_before_work() {
    let dir = tempfile::tempdir().unwrap();
    let refused = |args: &[&str], needle: &str| {
        let o = qcar(args, dir.path());
        let err = stderr(&o);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {err}");
        assert!(err.contains(needle), "{args:?}: `{err}` lacks `{needle}`");
    };
    refused(&["modes", "--contact", "sideways"], "--contact");
    refused(&["modes", "--contact", "sideways"], "unilateral");
    refused(&["simulate", "--param", "g=0"], "invalid g = 0");
    refused(&["simulate", "--param", "g=-9.81"], "invalid g = -9.81");
    std::fs::write(
        dir.path().join("bad.toml"),
        "[vehicle]\ncontact = \"sideways\"\n",
    )
    .unwrap();
    refused(&["modes", "--config", "bad.toml"], "line 2");
    refused(&["modes", "--config", "bad.toml"], "--config bad.toml");
    let mut left = files(dir.path());
    left.retain(|f| f != "bad.toml");
    assert!(left.is_empty(), "{left:?}");
}
