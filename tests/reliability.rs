//! Reliability of the command line around its results: what it may write to, with which
//! permissions, and what it checks before any work.

mod common;

use std::path::Path;

use common::{files, qcar, stderr, stdout};

/// A quick ensemble writing `out`.
fn ensemble(out: &str, dir: &Path) -> std::process::Output {
    qcar(
        &[
            "ensemble",
            "--n",
            "3",
            "--periods",
            "4",
            "--record",
            "2",
            "--out",
            out,
        ],
        dir,
    )
}

/// A regular file that qcar did not write is never replaced: a user's notes named as the
/// output, the configuration the run reads, a file where a CSV's sidecar goes. Each is
/// refused with exit 2 before work, naming the flag, and left as it was; qcar's own
/// results (a CSV with its sidecar, under any name) are replaced by the next run.
#[test]
fn a_file_qcar_did_not_write_is_never_replaced() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    std::fs::write(d.join("notes.txt"), "my notes\n").unwrap();
    std::fs::write(d.join("v.toml"), "[vehicle]\nm_body = 350.0\n").unwrap();
    std::fs::write(d.join("data.meta.json"), "{\"mine\": 1}\n").unwrap();
    let before = |name: &str| std::fs::read_to_string(d.join(name)).unwrap();
    let (notes, config, data) = (
        before("notes.txt"),
        before("v.toml"),
        before("data.meta.json"),
    );
    for (args, origin) in [
        (
            &[
                "ensemble",
                "--n",
                "3",
                "--periods",
                "4",
                "--record",
                "2",
                "--out",
                "notes.txt",
            ][..],
            "--out notes.txt",
        ),
        (
            &[
                "simulate",
                "--periods",
                "2",
                "--config",
                "v.toml",
                "--out",
                "v.toml",
            ][..],
            "--out v.toml",
        ),
        (
            &[
                "ensemble",
                "--n",
                "3",
                "--periods",
                "4",
                "--record",
                "2",
                "--out",
                "data.csv",
            ][..],
            "data.meta.json",
        ),
    ] {
        refused_at_once(
            args,
            &format!("{origin}: it exists and is not a result qcar wrote"),
            d,
        );
    }
    assert_eq!(before("notes.txt"), notes);
    assert_eq!(before("v.toml"), config);
    assert_eq!(before("data.meta.json"), data);
    assert!(!d.join("data.csv").exists() && !d.join("notes.meta.json").exists());
    // The paper study checks its many files before it runs: a user's report.md in its
    // folder (it was replaced), a figure named after --out (blamed on --out, not on the
    // --plot the user never gave).
    std::fs::create_dir(d.join("pp")).unwrap();
    std::fs::write(d.join("pp").join("report.md"), "mine\n").unwrap();
    std::fs::write(d.join("st_x1v1.png"), "mine\n").unwrap();
    for (args, origin) in [
        (
            &["paper", "--out", "pp", "--no-plot"][..],
            "--out pp/report.md",
        ),
        (
            &["strobe", "--periods", "20", "--out", "st"][..],
            "--out st_x1v1.png",
        ),
    ] {
        refused_at_once(
            args,
            &format!("{origin}: it exists and is not a result qcar wrote"),
            d,
        );
    }
    assert_eq!(before("pp/report.md"), "mine\n");
    assert_eq!(files(&d.join("pp")), ["report.md"]);
    assert_eq!(before("st_x1v1.png"), "mine\n");
    // qcar's own result, under a name that is not .csv, is replaced by the next run.
    for _ in 0..2 {
        let o = ensemble("r.txt", d);
        assert!(o.status.success(), "{}", stderr(&o));
    }
}

/// An existing symbolic link, FIFO or directory at `--out` is refused with exit 2 before
/// work, named in the message, and left as it was (renaming over it would replace it:
/// as root, `--out /dev/null` would destroy the device node).
#[cfg(unix)]
#[test]
fn outputs_never_replace_what_is_not_a_regular_file() {
    use std::os::unix::fs::FileTypeExt as _;
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    std::fs::write(d.join("target.txt"), "keep\n").unwrap();
    std::os::unix::fs::symlink(d.join("target.txt"), d.join("link.csv")).unwrap();
    let fifo = d.join("fifo.csv");
    let made = std::process::Command::new("mkfifo")
        .arg(&fifo)
        .status()
        .unwrap();
    assert!(made.success());
    std::fs::create_dir(d.join("folder.csv")).unwrap();
    let before = files(d);
    for (name, kind) in [
        ("link.csv", "a symbolic link"),
        ("fifo.csv", "a FIFO"),
        ("folder.csv", "a directory"),
    ] {
        let o = ensemble(name, d);
        assert_eq!(o.status.code(), Some(2), "{name}: {}", stderr(&o));
        let e = stderr(&o);
        assert!(
            e.contains(&format!("--out {name}")) && e.contains(kind),
            "{e}"
        );
        assert_eq!(e.matches("error").count(), 1, "printed once: {e}");
    }
    assert_eq!(files(d), before, "nothing created, nothing removed");
    let link = std::fs::symlink_metadata(d.join("link.csv")).unwrap();
    assert!(link.file_type().is_symlink());
    assert!(std::fs::metadata(&fifo).unwrap().file_type().is_fifo());
    assert_eq!(
        std::fs::read_to_string(d.join("target.txt")).unwrap(),
        "keep\n"
    );
    // A device node too (only looked at: /dev/null is refused, not opened).
    let o = ensemble("/dev/null", d);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("a device"), "{}", stderr(&o));
    assert!(
        std::fs::metadata("/dev/null")
            .unwrap()
            .file_type()
            .is_char_device()
    );
}

/// New files get `0666 & ~umask`, as a shell's `>` gives them; a replaced file keeps its
/// mode (and the provenance sidecar follows the same rule).
#[cfg(unix)]
#[test]
fn new_files_follow_the_umask_and_replaced_files_keep_their_mode() {
    use std::os::unix::fs::PermissionsExt as _;
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let mode = |name: &str| {
        std::fs::metadata(d.join(name))
            .unwrap()
            .permissions()
            .mode()
            & 0o777
    };
    for (umask, expected) in [("022", 0o644), ("027", 0o640), ("077", 0o600)] {
        let name = format!("u{umask}.csv");
        let o = std::process::Command::new("sh")
            .arg("-c")
            .arg(format!(
                "umask {umask} && exec \"$0\" ensemble --n 3 --periods 4 --record 2 --out {name}"
            ))
            .arg(env!("CARGO_BIN_EXE_qcar"))
            .current_dir(d)
            .output()
            .unwrap();
        assert!(o.status.success(), "{}", stderr(&o));
        assert_eq!(mode(&name), expected, "umask {umask}");
        assert_eq!(mode(&name.replace(".csv", ".meta.json")), expected);
    }
    std::fs::set_permissions(d.join("u022.csv"), std::fs::Permissions::from_mode(0o604)).unwrap();
    let o = ensemble("u022.csv", d);
    assert!(o.status.success(), "{}", stderr(&o));
    assert_eq!(mode("u022.csv"), 0o604, "a replaced file keeps its mode");
}

/// Outputs are checked before any work: a missing folder, two outputs of one run on one
/// file, and a study folder that is a file are refused with exit 2 at once (not after the
/// study), naming the flag and the path, and nothing is written.
#[test]
fn outputs_are_checked_before_work() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let started = std::time::Instant::now();
    // A map of 400 cells would take minutes: the refusal must come first.
    let o = qcar(
        &["map", "--nf", "20", "--ny", "20", "--out", "missing/m"],
        d,
    );
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    let e = stderr(&o);
    assert!(
        e.contains("--out missing/m_cells.csv") && e.contains("does not exist"),
        "{e}"
    );
    assert!(!e.contains(".qcar-"), "no temporary file named: {e}");
    assert!(started.elapsed().as_secs() < 20);
    // Two outputs of one run on one file.
    let o = qcar(
        &[
            "ensemble",
            "--n",
            "3",
            "--out",
            "a.csv",
            "--strobe-out",
            "./a.csv",
        ],
        d,
    );
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("cannot share a file"), "{}", stderr(&o));
    // The paper's folder is a file.
    std::fs::write(d.join("taken"), "x").unwrap();
    let o = qcar(&["paper", "--out", "taken"], d);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("--out taken: it exists and is not a directory"));
    assert_eq!(files(d), vec!["taken".to_string()]);
}

/// `--out DIR/` (a trailing slash) puts a multi-file study's outputs in that folder, named
/// after the study, as its plots already were; without the slash it is a prefix.
#[test]
fn a_trailing_slash_names_a_folder() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    std::fs::create_dir(d.join("runs")).unwrap();
    let o = qcar(
        &[
            "continue",
            "--f-min",
            "1",
            "--f-max",
            "2",
            "--no-plot",
            "--out",
            "runs/",
        ],
        d,
    );
    assert!(o.status.success(), "{}", stderr(&o));
    assert_eq!(
        files(&d.join("runs")),
        [
            "continue_branch.csv",
            "continue_branch.meta.json",
            "continue_events.csv",
            "continue_events.meta.json"
        ]
    );
    let o = qcar(
        &[
            "continue",
            "--f-min",
            "1",
            "--f-max",
            "2",
            "--no-plot",
            "--out",
            "runs",
        ],
        d,
    );
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(d.join("runs_branch.csv").is_file());
}

/// `--out -` writes a one-file command's CSV to standard output (and its summary to
/// stderr, so the CSV stays clean); no file is written. A multi-file study refuses it,
/// and so does a second output to standard output.
#[test]
fn a_dash_writes_the_csv_to_standard_output() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let o = ensemble("-", d);
    assert!(o.status.success(), "{}", stderr(&o));
    let text = common::stdout(&o);
    let mut reader = csv::Reader::from_reader(text.as_bytes());
    assert_eq!(&reader.headers().unwrap()[0], "member");
    assert_eq!(reader.records().count(), 3);
    assert!(stderr(&o).contains("member-steps"), "{}", stderr(&o));
    assert!(files(d).is_empty(), "{:?}", files(d));
    for args in [
        &["sweep", "--out", "-"][..],
        &["ensemble", "--n", "3", "--out", "-", "--strobe-out", "-"][..],
    ] {
        let o = qcar(args, d);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {}", stderr(&o));
    }
    assert!(files(d).is_empty(), "{:?}", files(d));
}

/// A closed pipe (`qcar params | head -1`) ends the run quietly with status 0, as in
/// coreutils; a full disk behind stdout (`> /dev/full`) is an error (status 1), not lines
/// lost in silence.
#[cfg(unix)]
#[test]
fn a_closed_pipe_is_quiet_and_a_full_stdout_is_an_error() {
    let (reader, writer) = std::io::pipe().unwrap();
    drop(reader);
    let o = std::process::Command::new(env!("CARGO_BIN_EXE_qcar"))
        .args(["params", "--f", "1"])
        .stdout(writer)
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    assert!(stderr(&o).is_empty(), "{}", stderr(&o));
    if Path::new("/dev/full").exists() {
        let full = std::fs::OpenOptions::new()
            .write(true)
            .open("/dev/full")
            .unwrap();
        let o = std::process::Command::new(env!("CARGO_BIN_EXE_qcar"))
            .arg("modes")
            .stdout(full)
            .output()
            .unwrap();
        assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
        assert!(stderr(&o).contains("standard output"), "{}", stderr(&o));
        assert!(!stderr(&o).contains("panicked"), "{}", stderr(&o));
    }
}

/// Runs `args` in `d` and checks that it is refused as bad input at once: exit 2 within
/// 20 s (no hang, no long allocation), `says` in the message, no panic.
fn refused_at_once(args: &[&str], says: &str, d: &Path) {
    let started = std::time::Instant::now();
    common::assert_refused_in(args, says, d);
    assert!(started.elapsed().as_secs() < 20, "{args:?} took its time");
}

/// Counts are checked before anything is allocated or run: a count beyond what memory can
/// hold is exit 2 with the limit (it was a `capacity overflow` panic, or an allocation
/// abort at 2^32), so are products of counts (a 10^7 x 10^7 map) and thread counts far
/// beyond the cores (5000 threads took 30 s to start).
#[test]
fn counts_are_checked_before_work() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    for (args, flag) in [
        (&["ensemble", "--n", "18446744073709551615"][..], "--nf"),
        (&["ensemble", "--nf", "4294967296"][..], "--nf"),
        (
            &["map", "--nf", "10000000", "--ny", "10000000"][..],
            "--ics",
        ),
        // Without --shard, the count the user gave that is too large (not --shard).
        (&["map", "--nf", "100000", "--ny", "10000"][..], "--nf"),
        (
            &["map", "--nf", "100000", "--ny", "10000", "--shard", "0/2"][..],
            "--shard",
        ),
        (
            &["map", "--nf", "3", "--ny", "2", "--ics", "100000000000"][..],
            "--ics",
        ),
        (
            &["sweep", "--n", "4", "--checkpoint-every", "0"][..],
            "--checkpoint-every",
        ),
        // These two used to run out of memory (a 7.5 GB allocation abort, an OOM kill).
        (&["bench", "--members", "100000000000"][..], "--members"),
        (&["sweep", "--n", "4", "--ics", "100000000000"][..], "--ics"),
        (
            &["ensemble", "--n", "2", "--threads", "100000"][..],
            "--threads",
        ),
        (
            &["strobe", "--p-max", "18446744073709551615"][..],
            "--p-max",
        ),
    ] {
        refused_at_once(args, &format!("invalid {flag} = "), d);
    }
    // Before the engine is opened (which says so on stderr).
    let o = qcar(
        &["map", "--nf", "3", "--ny", "2", "--checkpoint-every", "0"],
        d,
    );
    assert!(!stderr(&o).contains("backend:"), "{}", stderr(&o));
    assert!(files(d).is_empty(), "{:?}", files(d));
}

/// A flag the run would ignore (it belongs to a mode or engine not chosen) is refused, as
/// is a range given backwards; a setting out of range is blamed by its own flag, not by
/// another the user never gave (`road --duration` blamed `--distance`).
#[test]
fn ignored_and_misnamed_flags_are_refused_by_their_names() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    for (args, says) in [
        (
            &["ensemble", "--floquet-periods", "3"][..],
            "required arguments were not provided:\n  --floquet",
        ),
        (
            &["ensemble", "--backend", "cpu", "--adapter", "1"][..],
            "invalid --adapter = 1: must be given with --backend gpu or auto only",
        ),
        (
            &["ensemble", "--backend", "gpu", "--threads", "2"][..],
            "invalid --threads = 2: must be given with --backend cpu, reference or auto only",
        ),
        (
            &["simulate", "--rtol", "1e-6"][..],
            "invalid --rtol = 1e-6: must be given with --method dop853 only",
        ),
        // Below ten units of rounding DOP853 failed at run time (exit 1).
        (
            &["simulate", "--method", "dop853", "--rtol", "1e-30"][..],
            "invalid --rtol = 1e-30: must be >= 2.2e-15",
        ),
        (&["map", "--phi0", "0.1"][..], "--y-param"),
        (
            &["map", "--seeding", "none", "--ic-margin", "3"][..],
            "invalid --ic-margin = 3: must be given with --seeding orbits only",
        ),
        (
            &["continue", "--f-min", "2", "--f-max", "1"][..],
            "invalid --f-max = 1: must be > --f-min = 2",
        ),
        (
            &[
                "continue",
                "--f",
                "1",
                "--phi0-min",
                "0.5",
                "--phi0-max",
                "0.2",
            ][..],
            "invalid --phi0-max = 0.2: must be > --phi0-min = 0.5",
        ),
        (&["continue", "--phi0-min", "0.1"][..], "--f <HZ>"),
        (
            &["continue", "--f", "1", "--f-min", "2"][..],
            "cannot be used with '--f-min",
        ),
        (
            &["bench", "--backend", "cpu", "--workgroup-size", "32"][..],
            "invalid --workgroup-size = 32: must be given with --backend gpu or all only",
        ),
        (
            &["bench", "--backend", "reference", "--adapter", "0"][..],
            "invalid --adapter = 0",
        ),
        (
            &["bench", "--backend", "gpu", "--threads", "1"][..],
            "invalid --threads = 1",
        ),
        (
            &["road", "--duration", "1e12"][..],
            "invalid --duration = 1000000000000",
        ),
        (
            &["road", "--transient", "1e12"][..],
            "invalid --transient = 1000000000000",
        ),
        (
            &["road", "--spacing", "1e-9"][..],
            "invalid --spacing = 1e-9: must be >= 0.001",
        ),
        (
            &["road", "--spacing", "0.001", "--distance", "50000"][..],
            "invalid --distance = 50000: must be a run of at most 16777 m of road at --spacing = 0.001 m",
        ),
        (
            &["sweep", "--p-max", "100000"][..],
            "invalid --p-max = 100000: must be >= 1 and <= ",
        ),
        (
            &["sweep", "--max-periods", "10"][..],
            "invalid --max-periods = 10: must be >= --transient + --chunk = ",
        ),
        (
            &["road", "--bump", "0.05,0.5", "--realizations", "3"][..],
            "cannot be used with '--realizations",
        ),
        (
            &["road", "--bump", "0.05,0.5", "--seed", "5"][..],
            "cannot be used with '--seed",
        ),
        (
            &["sweep", "--ic-gain", "5"][..],
            "invalid --ic-gain = 5: must be given with --ics K > 0 only",
        ),
        (
            &["sweep", "--seed", "7"][..],
            "invalid --seed = 7: must be given with --ics K > 0 only",
        ),
        (
            &["map", "--ic", "lattice", "--seed", "5"][..],
            "invalid --seed = 5: must be given with --ic random only",
        ),
        (
            &["map", "--folds", "f.csv", "--no-plot"][..],
            "cannot be used with '--no-plot'",
        ),
        (
            &["basin", "--shard", "0/3", "--plot", "p.svg"][..],
            "cannot be used with '--plot",
        ),
        (
            &["bench", "--backend", "gpu", "--simd", "avx2"][..],
            "invalid --simd = avx2: must be given with --backend cpu or all only",
        ),
        (&["params", "--phi0", "0.2"][..], "--f <HZ>"),
        (
            &["strobe", "--time-periods", "10", "--no-plot"][..],
            "cannot be used with '--no-plot'",
        ),
        (
            &["continue", "--over", "s.csv", "--no-plot"][..],
            "cannot be used with '--no-plot'",
        ),
        (
            &["continue", "--f", "1", "--over", "s.csv"][..],
            "cannot be used with '--over",
        ),
    ] {
        refused_at_once(args, says, d);
    }
    assert!(files(d).is_empty(), "{:?}", files(d));
}

/// `--strict` counts fold curves whose corrector stalls (on the lift-off model's wheel
/// window both do): exit 3 once the files are written, 0 without it.
#[test]
fn strict_fails_a_folds_run_whose_curves_stall() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let args = [
        "folds",
        "--contact",
        "unilateral",
        "--f-min",
        "5",
        "--f-max",
        "15",
        "--phi0-min",
        "0.08",
        "--phi0-max",
        "0.3",
        "--no-plot",
        "--out",
        "fu",
    ];
    let o = qcar(&args, d);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    assert!(stdout(&o).contains("stalled"), "{}", stdout(&o));
    let mut strict = args.to_vec();
    strict.push("--strict");
    let o = qcar(&strict, d);
    assert_eq!(o.status.code(), Some(3), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("2 fold curves stalled (the results are written)"),
        "{}",
        stderr(&o)
    );
    assert!(d.join("fu_curves.csv").exists() && d.join("fu_cusps.csv").exists());
}

/// Tiny but positive parameters pass `> 0` but make the equations' coefficients or the
/// time grid infinite: they are refused up front, with the value written shortly
/// (`1e-320`), instead of hanging `modes`, `params` and `simulate` at 100 % CPU.
#[test]
fn tiny_parameters_are_refused_not_hung_on() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    for (args, flag) in [
        (
            &["modes", "--param", "m_body=1e-320"][..],
            "m_body = 1e-320",
        ),
        (
            &["params", "--param", "m_wheel=1e-320"][..],
            "m_wheel = 1e-320",
        ),
        (
            &["simulate", "--param", "m_body=1e-320"][..],
            "m_body = 1e-320",
        ),
        (&["simulate", "--f", "1e-320"][..], "--f = 1e-320"),
        (&["simulate", "--f", "1e308"][..], "--f = 1e308"),
        (&["modes", "--param", "e_s=1e-320"][..], "e_s = 1e-320"),
        // Rates 1e16 apart: the modes came out NaN with a negative damping ratio.
        (&["modes", "--param", "m_body=1e-30"][..], "m_body = 1e-30"),
        // Found by tests/fuzz.rs (seed 777): a continuation to 1e308 Hz never arrived,
        // ground amplitudes and initial states past the divergence bound ran away in
        // Newton's method (exit 1), a 2^32-period simulate kept 275 GB of points.
        (&["folds", "--f-max", "1e308"][..], "--f-max = 1e308"),
        (
            &["continue", "--f-min", "4294967295"][..],
            "--f-min = 4294967295",
        ),
        (
            &["continue", "--phi0", "4294967295"][..],
            "--phi0 = 4294967295",
        ),
        (
            &["folds", "--phi0-max", "18446744073709551615"][..],
            "--phi0-max = ",
        ),
        (&["orbit", "--y0", "1e300,0,0,0"][..], "--y0 = 1e300,0,0,0"),
        (
            &["simulate", "--periods", "4294967296"][..],
            "4294967297 stroboscopic points",
        ),
        // Far above the fastest mode (10^4 times it) every command refuses the forcing, as
        // the orbit studies did: `basin --f 1e300` found six "period 1" attractors of
        // rounding noise.
        (&["basin", "--f", "1e300"][..], "--f = 1e300"),
        (&["strobe", "--f", "1e20"][..], "--f = 1e20"),
        (&["simulate", "--f", "1e20"][..], "--f = 1e20"),
        (&["ensemble", "--f-max", "1e20"][..], "--f-max = 1e20"),
        (&["sweep", "--f-max", "1e20"][..], "--f-max = 1e20"),
        (&["map", "--f-max", "1e20"][..], "--f-max = 1e20"),
    ] {
        refused_at_once(args, flag, d);
    }
    assert!(files(d).is_empty(), "{:?}", files(d));
}

/// SIGTERM or SIGINT in the middle of a run stops it at the next chunk boundary with
/// status 143 or 130, and removes what it had staged: a long `simulate` streams its
/// trajectory into a temporary file (it used to leave a 400 MB `.qcar-*.tmp`), in RK4
/// and in DOP853, a `map` is interrupted between its chunks (before its first checkpoint:
/// nothing to keep), an ensemble of one block of members between two of its periods (it
/// used to run to the end of the block: hours). A signal sent twice at once, as
/// `timeout` sends it (to the process, then to its group), is one request: the run still
/// stops cleanly (it used to end at once, leaving its temporary file).
#[cfg(unix)]
#[test]
fn a_signal_stops_the_run_and_leaves_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    for (args, signal, status, twice) in [
        (
            &["simulate", "--periods", "10000000", "--out", "t.csv"][..],
            "TERM",
            143,
            false,
        ),
        (
            &["simulate", "--periods", "10000000", "--out", "t.csv"][..],
            "INT",
            130,
            true,
        ),
        (
            &[
                "ensemble",
                "--n",
                "8",
                "--periods",
                "2000000000",
                "--backend",
                "cpu",
                "--out",
                "e.csv",
            ][..],
            "INT",
            130,
            true,
        ),
        (
            &[
                "simulate",
                "--method",
                "dop853",
                "--periods",
                "10000000",
                "--out",
                "t.csv",
            ][..],
            "TERM",
            143,
            false,
        ),
        (
            &[
                "map",
                "--nf",
                "40",
                "--ny",
                "40",
                "--backend",
                "cpu",
                "--out",
                "m",
            ][..],
            "INT",
            130,
            false,
        ),
    ] {
        let child = std::process::Command::new(env!("CARGO_BIN_EXE_qcar"))
            .args(args)
            .current_dir(d)
            .stdout(std::process::Stdio::null())
            .stderr(std::process::Stdio::piped())
            .spawn()
            .unwrap();
        // Well into the run: the trajectory's temporary file exists by then.
        std::thread::sleep(std::time::Duration::from_millis(2500));
        if args[0] == "simulate" {
            assert!(
                files(d).iter().any(|f| f.starts_with(".qcar-")),
                "the run has started writing: {:?}",
                files(d)
            );
        }
        for _ in 0..if twice { 2 } else { 1 } {
            let sent = std::process::Command::new("kill")
                .arg(format!("-{signal}"))
                .arg(child.id().to_string())
                .status()
                .unwrap();
            assert!(sent.success());
        }
        let started = std::time::Instant::now();
        let o = child.wait_with_output().unwrap();
        assert_eq!(o.status.code(), Some(status), "{args:?}: {}", stderr(&o));
        assert!(
            stderr(&o).contains(&format!("interrupted by SIG{signal}")),
            "{}",
            stderr(&o)
        );
        assert!(
            started.elapsed().as_secs() < 30,
            "stopped at a chunk boundary"
        );
        assert!(files(d).is_empty(), "{args:?} left {:?}", files(d));
    }
}

/// A configuration file that is missing, a directory or not UTF-8 is bad input (exit 2),
/// named by its flag and with the reason in words (not a repeated OS error); a TOML error
/// gives the line and the key.
#[test]
fn configuration_files_fail_clearly() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    std::fs::create_dir(d.join("folder.toml")).unwrap();
    std::fs::write(d.join("latin1.toml"), b"[vehicle]\nm_body = 400 # \xe9\n").unwrap();
    std::fs::write(
        d.join("typo.toml"),
        "[vehicle]\nm_wheel = 50\nm_body = \"heavy\"\n",
    )
    .unwrap();
    for (file, says) in [
        ("missing.toml", "--config missing.toml: no such file"),
        ("folder.toml", "--config folder.toml: it is a directory"),
        ("latin1.toml", "--config latin1.toml: not UTF-8"),
        (
            "typo.toml",
            "--config typo.toml: line 3, column 10 (key `m_body`)",
        ),
    ] {
        let o = qcar(&["modes", "--config", file], d);
        assert_eq!(o.status.code(), Some(2), "{file}: {}", stderr(&o));
        assert!(stderr(&o).contains(says), "{file}: {}", stderr(&o));
        assert!(!stderr(&o).contains("os error"), "{}", stderr(&o));
    }
}

/// A study that fails part-way through writing its files (here the file-size limit of
/// `ulimit -f`, which fails a write as a full disk does) publishes none of them: the
/// results of an earlier run stay as they were, and no temporary file is left. The
/// message names the output and the reason, not the temporary file. The computed chunks
/// are kept for `--resume`.
#[cfg(unix)]
#[test]
fn a_failure_part_way_publishes_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    std::fs::create_dir(d.join("m")).unwrap();
    std::fs::write(d.join("m/map_cells.csv"), "an earlier result\n").unwrap();
    // An earlier run's, as its sidecar says (a file without one is never replaced).
    std::fs::write(
        d.join("m/map_cells.meta.json"),
        "{\"qcar_version\": \"qcar 0.1.0\"}\n",
    )
    .unwrap();
    // The CSVs (about 10 kB) fit in 60 blocks of 512 bytes, the figures (35-47 kB) do not.
    // SIGXFSZ is ignored so that the write fails instead of killing.
    let o = std::process::Command::new("sh")
        .arg("-c")
        .arg("trap '' XFSZ; ulimit -f 60; exec \"$0\" \"$@\"")
        .arg(env!("CARGO_BIN_EXE_qcar"))
        .args([
            "map",
            "--nf",
            "6",
            "--ny",
            "4",
            "--backend",
            "cpu",
            "--out",
            "m/",
        ])
        .current_dir(d)
        .output()
        .unwrap();
    let e = stderr(&o);
    assert_eq!(o.status.code(), Some(1), "{e}");
    assert!(e.contains("File too large") && e.contains(".png"), "{e}");
    assert!(
        !e.contains(".qcar-"),
        "names the output, not its staging: {e}"
    );
    // The finished chunks are kept (a checkpoint folder, not a result), with the way on.
    assert_eq!(
        files(&d.join("m")),
        ["map.partial", "map_cells.csv", "map_cells.meta.json"]
    );
    assert_eq!(
        std::fs::read_to_string(d.join("m/map_cells.csv")).unwrap(),
        "an earlier result\n"
    );
    assert!(
        e.contains("keeps all 1 finished chunks") && e.contains("--resume"),
        "{e}"
    );
    // Once there is room, `--resume` writes the results from them and removes the folder.
    let o = qcar(
        &[
            "map",
            "--nf",
            "6",
            "--ny",
            "4",
            "--backend",
            "cpu",
            "--out",
            "m/",
            "--resume",
        ],
        d,
    );
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("resuming: 1 of 1 chunks"),
        "{}",
        stderr(&o)
    );
    assert!(!files(&d.join("m")).contains(&"map.partial".to_string()));
    assert!(
        std::fs::read_to_string(d.join("m/map_cells.csv"))
            .unwrap()
            .starts_with("cell,i_f,i_y,f_hz,")
    );
}

/// A run killed outright (SIGKILL: no chance to clean up) leaves its temporary file,
/// named for its output; the next run writing that output removes it. A temporary file
/// another running qcar holds (its lock taken) and those of other outputs stay.
#[cfg(unix)]
#[test]
fn leftovers_of_a_killed_run_are_removed_by_the_next_one() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let child = std::process::Command::new(env!("CARGO_BIN_EXE_qcar"))
        .args(["simulate", "--periods", "10000000", "--out", "t.csv"])
        .current_dir(d)
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::null())
        .spawn()
        .unwrap();
    let leftover = |d: &Path| {
        files(d)
            .into_iter()
            .filter(|f| {
                f.starts_with(".qcar-t.csv.")
                    && f.ends_with(".tmp")
                    && f != ".qcar-t.csv.busy00.tmp"
            })
            .collect::<Vec<_>>()
    };
    let started = std::time::Instant::now();
    while leftover(d).is_empty() && started.elapsed().as_secs() < 20 {
        std::thread::sleep(std::time::Duration::from_millis(50));
    }
    let mut child = child;
    child.kill().unwrap();
    child.wait().unwrap();
    assert_eq!(leftover(d).len(), 1, "{:?}", files(d));
    // One a live run holds, and one of another output.
    let busy = std::fs::File::create(d.join(".qcar-t.csv.busy00.tmp")).unwrap();
    busy.lock().unwrap();
    std::fs::write(d.join(".qcar-u.csv.abcdef.tmp"), "").unwrap();
    let o = qcar(&["simulate", "--periods", "4", "--out", "t.csv"], d);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(leftover(d).is_empty(), "{:?}", files(d));
    assert_eq!(
        files(d),
        [
            ".qcar-t.csv.busy00.tmp",
            ".qcar-u.csv.abcdef.tmp",
            "t.csv",
            "t.meta.json"
        ]
    );
    drop(busy);
}

/// A shard that was edited (an amplitude, a count, a label, a cell index, an amplitude
/// nulled, its range), cut short, or one of another study is refused by `merge` with
/// exit 2, naming the file, and nothing is written; the untouched shards merge.
#[test]
fn merge_refuses_tampered_truncated_and_mixed_shards() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let map = |shard: &str, seed: &str| {
        let o = qcar(
            &[
                "map",
                "--nf",
                "4",
                "--ny",
                "2",
                "--ics",
                "3",
                "--backend",
                "cpu",
                "--seed",
                seed,
                "--shard",
                shard,
                "--out",
                "m",
            ],
            d,
        );
        assert!(o.status.success(), "{}", stderr(&o));
    };
    map("0/2", "1");
    map("1/2", "1");
    // The merge estimates its memory from the files' size before it reads them.
    let before = files(d);
    let o = qcar(
        &[
            "merge",
            "m.shard-0-of-2.json",
            "m.shard-1-of-2.json",
            "--max-memory",
            "1K",
            "--out",
            "x",
        ],
        d,
    );
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("of host memory (2 shard files of"),
        "{}",
        stderr(&o)
    );
    assert_eq!(files(d), before);
    let original = std::fs::read_to_string(d.join("m.shard-1-of-2.json")).unwrap();
    std::fs::rename(d.join("m.shard-1-of-2.json"), d.join("good.json")).unwrap();
    map("1/2", "2");
    std::fs::rename(d.join("m.shard-1-of-2.json"), d.join("other-seed.json")).unwrap();
    let json: serde_json::Value = serde_json::from_str(&original).unwrap();
    type Edit = fn(&mut serde_json::Value);
    let edits: [(&str, Edit); 6] = [
        ("amplitude", |b| {
            let a = &mut b["items"][0]["attractors"][0]["amplitudes"][0];
            *a = serde_json::json!(a.as_f64().unwrap() * 1.001);
        }),
        ("count", |b| {
            let c = &mut b["items"][0]["attractors"][0]["count"];
            *c = serde_json::json!(c.as_u64().unwrap() + 1);
        }),
        ("label", |b| {
            b["items"][0]["attractors"][0]["label"] = serde_json::json!(7);
        }),
        ("index", |b| {
            b["items"][1]["index"] = serde_json::json!(0);
        }),
        ("null", |b| {
            b["items"][0]["attractors"][0]["amplitudes"][1] = serde_json::Value::Null;
        }),
        ("range", |b| {
            b["end"] = serde_json::json!(b["end"].as_u64().unwrap() - 1);
            b["items"].as_array_mut().unwrap().pop();
        }),
    ];
    let merge = |second: &str| qcar(&["merge", "m.shard-0-of-2.json", second, "--out", "x"], d);
    for (what, edit) in edits {
        let mut tampered = json.clone();
        edit(&mut tampered["body"]);
        let name = format!("{what}.json");
        std::fs::write(d.join(&name), tampered.to_string()).unwrap();
        let o = merge(&name);
        let e = stderr(&o);
        assert_eq!(o.status.code(), Some(2), "{what}: {e}");
        assert!(e.contains(&name) && e.contains("checksum"), "{what}: {e}");
    }
    std::fs::write(d.join("cut.json"), &original[..original.len() / 2]).unwrap();
    let o = merge("cut.json");
    assert_eq!(o.status.code(), Some(2));
    assert!(
        stderr(&o).contains("cut.json") && stderr(&o).contains("truncated"),
        "{}",
        stderr(&o)
    );
    let o = merge("other-seed.json");
    assert_eq!(o.status.code(), Some(2));
    assert!(
        stderr(&o).contains("other-seed.json") && stderr(&o).contains("another specification"),
        "{}",
        stderr(&o)
    );
    assert!(
        !files(d).iter().any(|f| f.starts_with('x')),
        "{:?}",
        files(d)
    );
    let o = merge("good.json");
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(d.join("x_cells.csv").exists());
}

/// With stderr not a terminal (a batch log), a long run prints a progress line every
/// `--heartbeat` seconds; `-q` silences it; a bad interval is refused.
#[test]
fn batch_logs_get_a_heartbeat() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let map = [
        "map",
        "--nf",
        "6",
        "--ny",
        "4",
        "--backend",
        "cpu",
        "--no-plot",
        "--heartbeat",
        "0.2",
        "--out",
        "m",
    ];
    let o = qcar(&map, d);
    assert!(o.status.success(), "{}", stderr(&o));
    let beats: Vec<String> = stderr(&o)
        .lines()
        .filter(|l| l.starts_with("progress: "))
        .map(str::to_string)
        .collect();
    assert!(beats.len() >= 2, "{}", stderr(&o));
    // Each line names its phase, and a phase's total stays what it was when it began.
    let mut totals: std::collections::HashMap<String, u64> = Default::default();
    for b in &beats {
        let (head, tail) = b.split_once(" (").expect("a percentage");
        let (what, counts) = head
            .strip_prefix("progress: ")
            .and_then(|h| h.rsplit_once(' '))
            .expect("a phase and its counts");
        assert!(
            ["rows seeded", "transient member-steps", "members settled"].contains(&what),
            "{b}"
        );
        let (done, total) = counts.split_once('/').expect("done/total");
        let count = |t: &str| t.replace(',', "").parse::<u64>().unwrap();
        let (done, total) = (count(done), count(total));
        assert!(done <= total, "{b}");
        assert_eq!(
            *totals.entry(what.to_string()).or_insert(total),
            total,
            "{b}"
        );
        assert!(
            tail.contains("/s, ") && tail.contains(" elapsed, ETA "),
            "{b}"
        );
    }
    let mut quiet = vec!["-q"];
    quiet.extend(map);
    let o = qcar(&quiet, d);
    assert!(o.status.success());
    assert!(o.stderr.is_empty(), "{}", stderr(&o));
    refused_at_once(&["map", "--heartbeat", "0.01"], "--heartbeat", d);
}

/// A continuation and the fold curves count their points in the batch log, phase by
/// phase, as open-ended counts (no total, no ETA) that grow within a phase.
#[test]
fn continuations_count_their_points_in_batch_logs() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    // (args, phases that last long enough to be seen at 0.1 s, every phase allowed)
    let runs: [(&[&str], &[&str], &[&str]); 2] = [
        (
            &[
                "continue",
                "--phi0",
                "1,2",
                "--no-plot",
                "--heartbeat",
                "0.1",
            ],
            &["branch 2 of 2: continuation points"],
            &[
                "branch 1 of 2: continuation points",
                "branch 2 of 2: continuation points",
            ],
        ),
        (
            &[
                "folds",
                "--phi0-max",
                "2",
                "--no-plot",
                "--heartbeat",
                "0.1",
            ],
            &["branch points"],
            &["branch points", "fold curve from fold 1 of 1: points"],
        ),
    ];
    for (args, seen, allowed) in runs {
        let o = qcar(args, d);
        assert!(o.status.success(), "{}", stderr(&o));
        let mut last: std::collections::HashMap<String, u64> = Default::default();
        for b in stderr(&o).lines().filter(|l| l.starts_with("progress: ")) {
            let head = b
                .strip_prefix("progress: ")
                .unwrap()
                .split(", ")
                .next()
                .unwrap();
            let (what, done) = head.rsplit_once(' ').expect("a phase and its count");
            let done: u64 = done.replace(',', "").parse().expect("a bare count");
            assert!(!b.contains("ETA") && !b.contains('%'), "{b}");
            assert!(allowed.contains(&what), "{b}");
            let before = last.insert(what.to_string(), done).unwrap_or(0);
            assert!(done >= before, "{b}");
        }
        for p in seen {
            assert!(last.contains_key(*p), "{p} in {:?}: {}", last, stderr(&o));
        }
    }
}

/// Exit statuses: 0 for a run whose members all settled, also with `--strict`; a run
/// with a diverged member exits 0, or 3 with `--strict`, its files written either way.
#[test]
fn strict_runs_exit_3_for_flagged_members() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let blows_up = [
        "simulate",
        "--param",
        "e_s=-1e9",
        "--periods",
        "50",
        "--out",
        "t.csv",
    ];
    let o = qcar(&blows_up, d);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    assert!(stdout(&o).contains("diverged"));
    std::fs::remove_file(d.join("t.csv")).unwrap();
    let mut strict = vec!["--strict"];
    strict.extend(blows_up);
    let o = qcar(&strict, d);
    assert_eq!(o.status.code(), Some(3), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("--strict: 1 diverged"),
        "{}",
        stderr(&o)
    );
    assert!(d.join("t.csv").exists(), "the results are written");
    let o = qcar(
        &["--strict", "simulate", "--periods", "5", "--out", "u.csv"],
        d,
    );
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
}

/// A run is refused before work, with exit 2 and its estimate, when its host memory
/// estimate exceeds `--max-memory` (or the memory available); within the limit it runs.
/// (The estimate for a 10^6-member ensemble, 1.32 GiB, matched its measured peak, 1.25
/// GiB; for maps and basins it errs high, by about two.)
#[test]
fn runs_that_do_not_fit_in_memory_are_refused() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    for (args, what) in [
        (
            &[
                "ensemble",
                "--n",
                "1000000",
                "--max-memory",
                "100M",
                "--out",
                "e.csv",
            ][..],
            "1000000 members",
        ),
        (
            &[
                "map",
                "--nf",
                "100",
                "--ny",
                "100",
                "--max-memory",
                "64MiB",
                "--out",
                "m",
            ][..],
            "10000 cells x 4 initial states",
        ),
        (
            &[
                "basin",
                "--res",
                "400x400",
                "--max-memory",
                "0.5G",
                "--out",
                "b",
            ][..],
            "160000 pixels",
        ),
    ] {
        let o = qcar(args, d);
        let e = stderr(&o);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {e}");
        assert!(
            e.contains("host memory") && e.contains(what) && e.contains("more than --max-memory"),
            "{e}"
        );
    }
    // 64 TiB: more than any machine has.
    let o = qcar(
        &[
            "ensemble",
            "--n",
            "268435456",
            "--strobe-keep",
            "4096",
            "--periods",
            "5000",
            "--out",
            "e.csv",
        ],
        d,
    );
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("available"), "{}", stderr(&o));
    assert!(files(d).is_empty(), "{:?}", files(d));
    let o = qcar(&["--max-memory", "12X", "ensemble"], d);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("K, M, G or T"), "{}", stderr(&o));
    let o = qcar(
        &[
            "ensemble",
            "--n",
            "3",
            "--max-memory",
            "1G",
            "--out",
            "e.csv",
        ],
        d,
    );
    assert!(o.status.success(), "{}", stderr(&o));
}

/// A `map` interrupted between its checkpoints keeps the finished chunks in
/// `PREFIX.partial/` and says how to go on; a rerun without `--resume`, or with
/// `--resume` and another specification, is refused (exit 2) and leaves the folder as it
/// was; `--resume` finishes the map with the same files, byte for byte, as a run that was
/// never interrupted, and removes the folder.
#[cfg(unix)]
#[test]
fn an_interrupted_map_resumes_to_the_same_bytes() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let map = |out: &str, extra: &[&str]| -> Vec<String> {
        let mut a: Vec<String> = [
            "map",
            "--nf",
            "16",
            "--ny",
            "12",
            "--backend",
            "cpu",
            "--threads",
            "1",
            "--checkpoint-every",
            "16",
            "--out",
            out,
        ]
        .iter()
        .map(|s| s.to_string())
        .collect();
        a.extend(extra.iter().map(|s| s.to_string()));
        a
    };
    std::fs::create_dir(d.join("whole")).unwrap();
    std::fs::create_dir(d.join("cut")).unwrap();
    let whole = qcar(
        &map("whole/", &[])
            .iter()
            .map(String::as_str)
            .collect::<Vec<_>>(),
        d,
    );
    assert_eq!(whole.status.code(), Some(0), "{}", stderr(&whole));

    let args = map("cut/", &[]);
    let mut child = std::process::Command::new(env!("CARGO_BIN_EXE_qcar"))
        .args(&args)
        .current_dir(d)
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let partial = d.join("cut").join("map.partial");
    let chunks = || -> usize {
        std::fs::read_dir(&partial)
            .map(|e| {
                e.flatten()
                    .filter(|e| e.file_name().to_string_lossy().starts_with("chunk-"))
                    .count()
            })
            .unwrap_or(0)
    };
    let waited = std::time::Instant::now();
    while chunks() == 0 {
        assert!(waited.elapsed().as_secs() < 120, "no chunk was kept");
        assert!(child.try_wait().unwrap().is_none(), "the map ended early");
        std::thread::sleep(std::time::Duration::from_millis(5));
    }
    assert!(
        std::process::Command::new("kill")
            .args(["-INT", &child.id().to_string()])
            .status()
            .unwrap()
            .success()
    );
    let mut err = String::new();
    std::io::Read::read_to_string(child.stderr.as_mut().unwrap(), &mut err).unwrap();
    let status = child.wait().unwrap();
    assert_eq!(status.code(), Some(130), "{err}");
    let kept = chunks();
    assert!((1..12).contains(&kept), "kept {kept} of 12 chunks: {err}");
    assert!(
        err.contains(&format!("keeps {kept} of 12 finished chunks")) && err.contains("--resume"),
        "{err}"
    );
    assert_eq!(
        files(&d.join("cut")),
        ["map.partial"],
        "only the checkpoints"
    );
    let snapshot = files(&partial);

    let refused = qcar(&args.iter().map(String::as_str).collect::<Vec<_>>(), d);
    assert_eq!(refused.status.code(), Some(2), "{}", stderr(&refused));
    assert!(
        stderr(&refused).contains("add --resume"),
        "{}",
        stderr(&refused)
    );
    // Refused before the engine opens (its `backend:` line).
    assert!(
        !stderr(&refused).contains("backend:"),
        "{}",
        stderr(&refused)
    );
    let other = map("cut/", &["--transient", "80", "--resume"]);
    let refused = qcar(&other.iter().map(String::as_str).collect::<Vec<_>>(), d);
    assert_eq!(refused.status.code(), Some(2), "{}", stderr(&refused));
    assert!(
        stderr(&refused).contains("--resume") && stderr(&refused).contains("specification"),
        "{}",
        stderr(&refused)
    );
    assert!(
        !stderr(&refused).contains("backend:"),
        "{}",
        stderr(&refused)
    );
    // Another chunk size on a resume: the kept chunks are of 16 cells.
    let mut other_chunks = map("cut/", &["--resume"]);
    let at = other_chunks
        .iter()
        .position(|a| a == "--checkpoint-every")
        .unwrap();
    other_chunks[at + 1] = "13".into();
    let refused = qcar(
        &other_chunks.iter().map(String::as_str).collect::<Vec<_>>(),
        d,
    );
    assert_eq!(refused.status.code(), Some(2), "{}", stderr(&refused));
    assert!(
        stderr(&refused).contains("its chunks are of 16 items, not 13"),
        "{}",
        stderr(&refused)
    );
    assert_eq!(files(&partial), snapshot, "the refusals leave the folder");

    let resumed = map("cut/", &["--resume"]);
    let o = qcar(&resumed.iter().map(String::as_str).collect::<Vec<_>>(), d);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    assert!(
        stderr(&o).contains(&format!("resuming: {kept} of 12 chunks")),
        "{}",
        stderr(&o)
    );
    let names = files(&d.join("whole"));
    assert_eq!(files(&d.join("cut")), names, "the folder is gone");
    for name in names.iter().filter(|n| !n.ends_with(".meta.json")) {
        assert_eq!(
            std::fs::read(d.join("cut").join(name)).unwrap(),
            std::fs::read(d.join("whole").join(name)).unwrap(),
            "{name} differs from the uninterrupted run's"
        );
    }
}

/// A checkpoint folder that holds no finished chunk (a run killed between making the
/// folder and keeping its first chunk: empty, or qcar's manifest and a temporary file) is
/// started afresh without `--resume`; one that holds anything else is refused and kept.
#[test]
fn a_checkpoint_folder_without_work_starts_afresh() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let args = [
        "sweep",
        "--phi0",
        "0.05,0.3",
        "--f-min",
        "0.3",
        "--f-max",
        "3",
        "--n",
        "6",
        "--ics",
        "1",
        "--backend",
        "cpu",
        "--no-plot",
        "--checkpoint-every",
        "1",
        "--out",
        "s",
    ];
    let partial = d.join("s.partial");
    let manifest = r#"{"study":"sweep","spec":{},"start":0,"end":2,"per_chunk":1}"#;
    for leftovers in [
        &[][..],
        &[("manifest.json", manifest)][..],
        &[
            ("manifest.json", manifest),
            (".qcar-chunk-0-1.json.Xa3k9P.tmp", "{\"format\""),
        ][..],
    ] {
        std::fs::create_dir(&partial).unwrap();
        for (name, text) in leftovers {
            std::fs::write(partial.join(name), text).unwrap();
        }
        let o = qcar(&args, d);
        assert_eq!(o.status.code(), Some(0), "{leftovers:?}: {}", stderr(&o));
        assert!(!partial.exists(), "{leftovers:?}: the folder stays");
        for f in files(d) {
            std::fs::remove_file(d.join(f)).unwrap();
        }
    }
    // A chunk, a file of the user's or an unreadable manifest: refused, left as it was.
    for (name, text) in [
        ("chunk-0-1.json", "{}"),
        ("notes.txt", "mine"),
        ("manifest.json", "not json"),
    ] {
        std::fs::create_dir(&partial).unwrap();
        std::fs::write(partial.join(name), text).unwrap();
        let o = qcar(&args, d);
        assert_eq!(o.status.code(), Some(2), "{name}: {}", stderr(&o));
        assert!(stderr(&o).contains("--resume"), "{name}: {}", stderr(&o));
        assert_eq!(std::fs::read_to_string(partial.join(name)).unwrap(), text);
        assert_eq!(files(d), ["s.partial"], "{name}");
        std::fs::remove_dir_all(&partial).unwrap();
    }
    // A folder a running qcar uses is neither reused nor resumed, chunk or none.
    let long: Vec<&str> = args
        .iter()
        .map(|&a| {
            if a == "0.05,0.3" {
                "0.05,0.3,0.6,0.9,1.2,1.5"
            } else {
                a
            }
        })
        .map(|a| if a == "6" { "2000" } else { a })
        .collect();
    let mut child = std::process::Command::new(env!("CARGO_BIN_EXE_qcar"))
        .args(&long)
        .current_dir(d)
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::null())
        .spawn()
        .unwrap();
    let waited = std::time::Instant::now();
    while !partial.join("manifest.json").exists() {
        assert!(waited.elapsed().as_secs() < 60, "no manifest");
        assert!(child.try_wait().unwrap().is_none(), "the sweep ended early");
        std::thread::sleep(std::time::Duration::from_millis(5));
    }
    for extra in [&[][..], &["--resume"][..]] {
        let mut again = long.clone();
        again.extend_from_slice(extra);
        let o = qcar(&again, d);
        assert_eq!(o.status.code(), Some(2), "{extra:?}: {}", stderr(&o));
        assert!(
            stderr(&o).contains("a running qcar keeps its checkpoints there"),
            "{extra:?}: {}",
            stderr(&o)
        );
    }
    assert!(child.try_wait().unwrap().is_none(), "the sweep ended early");
    child.kill().unwrap();
    child.wait().unwrap();
}

/// The sweep's checkpoints (one amplitude a chunk here): interrupted after its first
/// chunk, a rerun without `--resume` is refused, `--resume` finishes it, and every CSV and
/// plot is the same, byte for byte, as an uninterrupted run's (multistart included, whose
/// initial conditions are keyed on the amplitude's index in the whole sweep).
#[test]
fn an_interrupted_sweep_resumes_to_the_same_bytes() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let sweep = |out: &str, extra: &[&str]| -> Vec<String> {
        let mut a: Vec<String> = [
            "sweep",
            "--phi0",
            "0.05,0.3,0.6,0.9,1.2,1.5",
            "--f-min",
            "0.3",
            "--f-max",
            "3",
            "--n",
            "40",
            "--ics",
            "4",
            "--backend",
            "cpu",
            "--threads",
            "1",
            "--checkpoint-every",
            "1",
            "--out",
            out,
        ]
        .iter()
        .map(|s| s.to_string())
        .collect();
        a.extend(extra.iter().map(|s| s.to_string()));
        a
    };
    fn strs(a: &[String]) -> Vec<&str> {
        a.iter().map(String::as_str).collect()
    }
    std::fs::create_dir(d.join("whole")).unwrap();
    std::fs::create_dir(d.join("cut")).unwrap();
    let whole = qcar(&strs(&sweep("whole/", &[])), d);
    assert_eq!(whole.status.code(), Some(0), "{}", stderr(&whole));
    // One chunk of all six amplitudes gives the same bytes as six chunks of one.
    std::fs::create_dir(d.join("one")).unwrap();
    let mut together = sweep("one/", &[]);
    let at = together
        .iter()
        .position(|a| a == "--checkpoint-every")
        .unwrap();
    together[at + 1] = "6".into();
    let one = qcar(&strs(&together), d);
    assert_eq!(one.status.code(), Some(0), "{}", stderr(&one));
    for name in files(&d.join("whole"))
        .iter()
        .filter(|n| !n.ends_with(".meta.json"))
    {
        assert_eq!(
            std::fs::read(d.join("one").join(name)).unwrap(),
            std::fs::read(d.join("whole").join(name)).unwrap(),
            "{name}: one chunk and six differ"
        );
    }

    let args = sweep("cut/", &[]);
    let mut child = std::process::Command::new(env!("CARGO_BIN_EXE_qcar"))
        .args(&args)
        .current_dir(d)
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let partial = d.join("cut").join("sweep.partial");
    let chunks = || -> usize {
        std::fs::read_dir(&partial)
            .map(|e| {
                e.flatten()
                    .filter(|e| e.file_name().to_string_lossy().starts_with("chunk-"))
                    .count()
            })
            .unwrap_or(0)
    };
    let waited = std::time::Instant::now();
    while chunks() == 0 {
        assert!(waited.elapsed().as_secs() < 120, "no chunk was kept");
        assert!(child.try_wait().unwrap().is_none(), "the sweep ended early");
        std::thread::sleep(std::time::Duration::from_millis(5));
    }
    assert!(
        std::process::Command::new("kill")
            .args(["-INT", &child.id().to_string()])
            .status()
            .unwrap()
            .success()
    );
    let mut err = String::new();
    std::io::Read::read_to_string(child.stderr.as_mut().unwrap(), &mut err).unwrap();
    let status = child.wait().unwrap();
    assert_eq!(status.code(), Some(130), "{err}");
    let kept = chunks();
    assert!((1..6).contains(&kept), "kept {kept} of 6 chunks: {err}");
    assert!(err.contains("--resume"), "{err}");
    assert_eq!(
        files(&d.join("cut")),
        ["sweep.partial"],
        "only the checkpoints"
    );

    let refused = qcar(&strs(&args), d);
    assert_eq!(refused.status.code(), Some(2), "{}", stderr(&refused));
    let other = sweep("cut/", &["--n", "41", "--resume"]);
    let refused = qcar(&strs(&other), d);
    assert_eq!(refused.status.code(), Some(2), "{}", stderr(&refused));

    let o = qcar(&strs(&sweep("cut/", &["--resume"])), d);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    assert!(
        stderr(&o).contains(&format!("resuming: {kept} of 6 chunks")),
        "{}",
        stderr(&o)
    );
    let names = files(&d.join("whole"));
    assert_eq!(files(&d.join("cut")), names, "the folder is gone");
    for name in names.iter().filter(|n| !n.ends_with(".meta.json")) {
        assert_eq!(
            std::fs::read(d.join("cut").join(name)).unwrap(),
            std::fs::read(d.join("whole").join(name)).unwrap(),
            "{name} differs from the uninterrupted run's"
        );
    }
}
