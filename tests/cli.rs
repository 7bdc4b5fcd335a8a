//! The `qcar` binary: outputs of the information commands and of `simulate`, and the
//! bad-input rules (exit status 2, a message naming the field, no output file).

mod common;

use common::{files, qcar, stderr, stdout};

#[test]
fn modes_csv() {
    let dir = tempfile::tempdir().unwrap();
    let o = qcar(&["modes", "--csv"], dir.path());
    assert!(o.status.success(), "{}", stderr(&o));
    let text = stdout(&o);
    let lines: Vec<&str> = text.lines().collect();
    assert_eq!(lines[0], "mode,f_undamped_hz,f_damped_hz,zeta");
    assert_eq!(lines.len(), 3);
    let body: Vec<&str> = lines[1].split(',').collect();
    assert_eq!(body[0], "body");
    let f: f64 = body[1].parse().unwrap();
    assert!((f - 0.5369).abs() < 1e-4);
    let wheel: Vec<&str> = lines[2].split(',').collect();
    assert_eq!(wheel[0], "wheel");
    let zeta: f64 = wheel[3].parse().unwrap();
    assert!((zeta - 0.142).abs() < 5e-4);
}

#[test]
fn modes_follow_param_override() {
    let dir = tempfile::tempdir().unwrap();
    // Four times the body mass halves the body frequency (nearly: the tyre is stiff).
    let o = qcar(&["modes", "--csv", "--param", "m_body=1600"], dir.path());
    assert!(o.status.success(), "{}", stderr(&o));
    let text = stdout(&o);
    let f: f64 = text
        .lines()
        .nth(1)
        .unwrap()
        .split(',')
        .nth(1)
        .unwrap()
        .parse()
        .unwrap();
    assert!((f - 0.5369 / 2.0).abs() < 0.01, "{f}");
}

#[test]
fn params_prints_groups() {
    let dir = tempfile::tempdir().unwrap();
    let o = qcar(&["params", "--f", "1"], dir.path());
    assert!(o.status.success(), "{}", stderr(&o));
    let text = stdout(&o);
    assert!(text.contains("k_s"));
    assert!(text.contains("ls2T2"));
    let line = text.lines().find(|l| l.starts_with("lt2T2")).unwrap();
    let v: f64 = line.split_whitespace().nth(1).unwrap().parse().unwrap();
    assert_eq!(v, 5000.0);
    let o = qcar(&["params", "--f", "-1"], dir.path());
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("invalid --f = -1"), "{}", stderr(&o));
}

#[test]
fn simulate_writes_trajectory_and_strobe() {
    let dir = tempfile::tempdir().unwrap();
    let o = qcar(
        &[
            "simulate",
            "--periods",
            "300",
            "--every",
            "10",
            "--out",
            "traj.csv",
            "--strobe-out",
            "strobe.csv",
        ],
        dir.path(),
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let text = stdout(&o);
    assert!(text.contains("stroboscopic period: 1"), "{text}");
    let transient: usize = text
        .lines()
        .find(|l| l.starts_with("transient:"))
        .unwrap()
        .split_whitespace()
        .nth(1)
        .unwrap()
        .parse()
        .unwrap();
    assert!((25..=35).contains(&transient), "{text}");
    assert_eq!(
        files(dir.path()),
        [
            "strobe.csv",
            "strobe.meta.json",
            "traj.csv",
            "traj.meta.json"
        ]
    );
    // Each CSV's provenance: version, the command line, the vehicle, precision, date.
    let meta: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.path().join("traj.meta.json")).unwrap())
            .unwrap();
    assert!(meta["qcar_version"].as_str().unwrap().starts_with("qcar "));
    let line: Vec<&str> = meta["command_line"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_str().unwrap())
        .collect();
    assert_eq!(line[1..4], ["simulate", "--periods", "300"]);
    assert_eq!(meta["vehicle"]["m_body"], 400.0);
    assert_eq!(meta["precision"], "f64");
    let date = meta["date"].as_str().unwrap();
    assert!(
        date.len() == 20 && date.ends_with('Z') && date.as_bytes()[10] == b'T',
        "{date}"
    );

    let traj = std::fs::read_to_string(dir.path().join("traj.csv")).unwrap();
    let mut lines = traj.lines();
    assert_eq!(
        lines.next().unwrap(),
        "t_s,x1_m,v1_m_s,x2_m,v2_m_s,phi_m,travel_m,tyre_force_n,body_acc_m_s2"
    );
    // N = 708 at 1 Hz: 300 * 708 / 10 rows after the initial one.
    assert_eq!(lines.count(), 1 + 300 * 708 / 10);
    let row: Vec<f64> = traj
        .lines()
        .nth(2)
        .unwrap()
        .split(',')
        .map(|v| v.parse().unwrap())
        .collect();
    assert!((row[0] - 10.0 / 708.0).abs() < 1e-15);
    assert!((row[5] - 0.05 * (std::f64::consts::TAU * row[0]).sin()).abs() < 1e-15);
    assert!((row[6] - (row[1] - row[3])).abs() < 1e-15);

    let strobe = std::fs::read_to_string(dir.path().join("strobe.csv")).unwrap();
    assert_eq!(strobe.lines().next().unwrap(), "k,x1_m,v1_m_s,x2_m,v2_m_s");
    assert_eq!(strobe.lines().count(), 1 + 301);
    // The last point is the period-1 fixed point of tests/data/strobe_1hz.csv.
    let last: Vec<f64> = strobe
        .lines()
        .last()
        .unwrap()
        .split(',')
        .map(|v| v.parse().unwrap())
        .collect();
    let reference = common::read_records("strobe_1hz.csv");
    let want = reference.last().unwrap();
    for c in 0..4 {
        let w = common::num(&want[c + 1]);
        assert!((last[c + 1] - w).abs() <= 1e-5 * w.abs(), "{c}: {last:?}");
    }
}

#[test]
fn simulate_dop853_agrees_with_rk4() {
    let dir = tempfile::tempdir().unwrap();
    let run = |method: &str, out: &str| {
        let o = qcar(
            &[
                "simulate",
                "--f",
                "0.6",
                "--phi0",
                "0.5",
                "--periods",
                "6",
                "--method",
                method,
                "--out",
                out,
                "--every",
                "50",
            ],
            dir.path(),
        );
        assert!(o.status.success(), "{}", stderr(&o));
        std::fs::read_to_string(dir.path().join(out)).unwrap()
    };
    let a = run("rk4", "a.csv");
    let b = run("dop853", "b.csv");
    assert_eq!(a.lines().count(), b.lines().count());
    for (la, lb) in a.lines().skip(1).zip(b.lines().skip(1)) {
        let va: Vec<f64> = la.split(',').map(|v| v.parse().unwrap()).collect();
        let vb: Vec<f64> = lb.split(',').map(|v| v.parse().unwrap()).collect();
        assert_eq!(va[0], vb[0]);
        // RK4 at N = 1180 is good to about 1e-6 of each component's range here.
        for c in 1..5 {
            assert!(
                (va[c] - vb[c]).abs() <= 1e-5 * va[c].abs().max(0.1),
                "{la} vs {lb}"
            );
        }
    }
}

#[test]
fn simulate_reports_divergence() {
    let dir = tempfile::tempdir().unwrap();
    let o = qcar(
        &[
            "simulate",
            "--f",
            "0.5",
            "--phi0",
            "1",
            "--param",
            "e_s=-1000",
            "--periods",
            "20",
            "--out",
            "d.csv",
        ],
        dir.path(),
    );
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(
        stdout(&o).contains("diverged in period 1"),
        "{}",
        stdout(&o)
    );
    let text = std::fs::read_to_string(dir.path().join("d.csv")).unwrap();
    assert!(!text.contains("NaN") && !text.contains("inf"));
}

#[test]
fn config_file_sets_parameters_and_rejects_unknown_keys() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("car.toml"), "[vehicle]\nm_body = 1600\n").unwrap();
    let o = qcar(&["modes", "--csv", "--config", "car.toml"], dir.path());
    assert!(o.status.success(), "{}", stderr(&o));
    let f: f64 = stdout(&o)
        .lines()
        .nth(1)
        .unwrap()
        .split(',')
        .nth(1)
        .unwrap()
        .parse()
        .unwrap();
    assert!((f - 0.5369 / 2.0).abs() < 0.01);

    std::fs::write(dir.path().join("bad.toml"), "[vehicle]\nmass = 3\n").unwrap();
    let o = qcar(&["modes", "--config", "bad.toml"], dir.path());
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("mass"), "{}", stderr(&o));

    std::fs::write(dir.path().join("neg.toml"), "[vehicle]\nk_t = -3\n").unwrap();
    let o = qcar(&["modes", "--config", "neg.toml"], dir.path());
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("k_t = -3"), "{}", stderr(&o));
}

/// Runs `simulate` with bad arguments: exit status 2, the message names `field`, and the
/// working folder stays empty.
fn assert_rejected(extra: &[&str], field: &str) {
    let mut args = vec!["simulate", "--out", "x.csv", "--strobe-out", "s.csv"];
    args.extend_from_slice(extra);
    common::assert_refused(&args, field);
}

#[test]
fn simulate_rejects_bad_input_before_writing() {
    assert_rejected(&["--f", "0"], "invalid --f = 0");
    assert_rejected(&["--f", "-2"], "invalid --f = -2");
    assert_rejected(&["--phi0", "-0.1"], "invalid --phi0 = -0.1");
    assert_rejected(&["--periods", "0"], "invalid --periods = 0");
    assert_rejected(
        &["--steps-per-period", "3"],
        "invalid --steps-per-period = 3",
    );
    assert_rejected(&["--every", "0"], "invalid --every = 0");
    assert_rejected(&["--y0", "0,0,nan,0"], "invalid --y0");
    assert_rejected(&["--y0", "1,2,3"], "y0");
    assert_rejected(&["--y0=-0.1,0,0,nan"], "invalid --y0");
    assert_rejected(&["--period-tol", "0"], "invalid --period-tol = 0");
    assert_rejected(&["--param", "m_body=0"], "invalid m_body = 0");
    assert_rejected(&["--param", "m_wheel=-1"], "invalid m_wheel = -1");
    assert_rejected(&["--param", "k_s=0"], "invalid k_s = 0");
    assert_rejected(&["--param", "k_t=inf"], "invalid k_t = inf");
    assert_rejected(&["--param", "b_s=-1"], "invalid b_s = -1");
    assert_rejected(&["--param", "b_t=NaN"], "invalid b_t = NaN");
    assert_rejected(&["--param", "e_s=inf"], "invalid e_s = inf");
    assert_rejected(&["--param", "e_t=-inf"], "invalid e_t = -inf");
    assert_rejected(&["--param", "mass=3"], "unknown parameter `mass`");
    assert_rejected(
        &["--param", "k_s=soft"],
        "configuration error in --param k_s=soft: `soft` is not a number",
    );
    assert_rejected(&["--method", "euler"], "method");
    assert_rejected(
        &["--f", "1e-6"],
        "invalid --f = 1e-6: must be >= 4.219e-5 Hz",
    );
    // Not three hundred zeros.
    assert_rejected(&["--f", "1e-300"], "invalid --f = 1e-300: must be");
}

#[test]
fn failed_run_leaves_no_partial_file() {
    // The output folder does not exist: nothing can be written, and nothing is; that is
    // bad input, found before any work.
    let dir = tempfile::tempdir().unwrap();
    let o = qcar(
        &["simulate", "--periods", "2", "--out", "missing/x.csv"],
        dir.path(),
    );
    assert_eq!(o.status.code(), Some(2));
    assert!(
        stderr(&o).contains("--out missing/x.csv: the directory missing does not exist"),
        "{}",
        stderr(&o)
    );
    assert!(files(dir.path()).is_empty());
}

#[test]
fn orbit_prints_the_multipliers_and_writes_its_row() {
    let dir = tempfile::tempdir().unwrap();
    let o = qcar(&["orbit", "--out", "o.csv"], dir.path());
    assert!(o.status.success(), "{}", stderr(&o));
    let text = stdout(&o);
    assert!(text.contains("period-1 orbit at f = 1 Hz"), "{text}");
    assert!(text.contains("stable: max |mu| = 8.13"), "{text}");
    assert!(text.contains("Liouville: det DP = 4.599"), "{text}");
    let csv = std::fs::read_to_string(dir.path().join("o.csv")).unwrap();
    let mut lines = csv.lines();
    assert_eq!(
        lines.next().unwrap(),
        "f_hz,phi0_m,period,x1_m,v1_m_s,x2_m,v2_m_s,amp_x1_m,amp_x2_m,amp_travel_m,\
amp_tyre_force_n,amp_body_acc_m_s2,stable,mu1_re,mu1_im,mu2_re,mu2_im,mu3_re,mu3_im,\
mu4_re,mu4_im,det_monodromy,residual,contact_lost_fraction,lift_off_margin"
    );
    let row: Vec<&str> = lines.next().unwrap().split(',').collect();
    assert_eq!(row[12], "true");
    assert!(dir.path().join("o.meta.json").exists());
    // Bad input names the flag.
    let o = qcar(&["orbit", "--period", "0"], dir.path());
    assert_eq!(o.status.code(), Some(2));
    assert!(
        stderr(&o).contains("invalid --period = 0"),
        "{}",
        stderr(&o)
    );
}

#[test]
fn verbose_prints_the_vehicle_the_phases_and_the_runs_time() {
    let dir = tempfile::tempdir().unwrap();
    let sweep = [
        "sweep",
        "--phi0",
        "0.05",
        "--nf",
        "20",
        "--param",
        "m_body=350",
    ];
    let verbose: Vec<&str> = std::iter::once("-v").chain(sweep).collect();
    let o = qcar(&verbose, dir.path());
    assert!(o.status.success(), "{}", stderr(&o));
    let err = stderr(&o);
    assert!(
        err.contains("vehicle: m_body = 350 kg, m_wheel = 10 kg,"),
        "{err}"
    );
    assert!(err.contains("phase: members settled "), "{err}");
    let done = err.lines().find(|l| l.starts_with("done in ")).expect(&err);
    assert!(
        done.ends_with(" MiB") || cfg!(not(target_os = "linux")),
        "{done}"
    );
    // The summary on stdout is what it is without -v.
    let plain = qcar(&sweep, dir.path());
    let strip_times = |s: String| -> String {
        s.lines()
            .filter(|l| !l.contains(" in "))
            .collect::<Vec<_>>()
            .join("\n")
    };
    assert_eq!(strip_times(stdout(&o)), strip_times(stdout(&plain)));
    assert!(!stderr(&plain).contains("vehicle: "));
    // With -q it is refused, naming both.
    let o = qcar(&["-v", "-q", "modes"], dir.path());
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("'--verbose' cannot be used with '--quiet'"));
}
