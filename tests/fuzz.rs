//! A seeded fuzz harness over command lines and TOML configuration files: every
//! subcommand, from a small valid run, with one to three of its flags given values from a
//! pool of hostile ones (empty, signs, zero, subnormal, huge, inf/NaN, overflowing
//! integers, wrong types, paths that are devices, folders or standard output), and
//! configuration files with mutated keys, values, types and bytes.
//!
//! The properties, per case: no panic, no hang (every case ends within its time limit),
//! an exit status of 0 or 2, and no file left behind after an error.
//!
//! Bounded: `QCAR_FUZZ_CASES` cases (default 240 command lines and 120 files) from
//! `QCAR_FUZZ_SEED` (default fixed), so CI runs the same cases every time; set them to
//! search further locally.

mod common;

use std::path::Path;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

/// A stream of the library's splitmix64 (a small, well-mixed generator), reproducible
/// from its seed: the counter advances by splitmix64's own increment.
struct Rng(u64);

impl Rng {
    fn next(&mut self) -> u64 {
        let out = qcar::model::seeded::splitmix64(self.0);
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        out
    }

    fn below(&mut self, n: usize) -> usize {
        (self.next() % n as u64) as usize
    }

    fn pick<'a>(&mut self, items: &[&'a str]) -> &'a str {
        items[self.below(items.len())]
    }
}

fn env_number(name: &str, default: u64) -> u64 {
    std::env::var(name)
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(default)
}

/// Hostile values for any flag.
const VALUES: [&str; 43] = [
    "",
    "0",
    "-0",
    "1",
    "-1",
    "2",
    "0.5",
    "1e-320",
    "5e-324",
    "-1e-300",
    "1e308",
    "1e309",
    "-1e308",
    "inf",
    "-inf",
    "nan",
    "NaN",
    "18446744073709551615",
    "18446744073709551616",
    "4294967296",
    "4294967295",
    "9223372036854775807",
    "-9223372036854775808",
    "0x10",
    "1,2",
    "1,2,3,4",
    "nan,0,0,0",
    "1e300,0,0,0",
    "a",
    "1/0",
    "0/1",
    "3/3",
    "x=1",
    "m_body=0",
    "k_s=1e-320",
    "e_s=-1e9",
    "g=1e308",
    "g=5e-324",
    "unilateral",
    "-",
    "/dev/null",
    "sub/",
    "é.csv",
];

/// Each subcommand with a small valid run, and the flags that take a value.
const COMMANDS: [(&str, &[&str], &[&str]); 12] = [
    ("modes", &[], &["--param", "--max-memory"]),
    ("params", &[], &["--f", "--phi0", "--param"]),
    (
        "simulate",
        &["--periods", "3", "--out", "t.csv"],
        &[
            "--f",
            "--phi0",
            "--y0",
            "--periods",
            "--steps-per-period",
            "--every",
            "--method",
            "--rtol",
            "--out",
            "--strobe-out",
            "--p-max",
            "--period-tol",
            "--transient-tol",
            "--param",
            "--contact",
        ],
    ),
    (
        "ensemble",
        &[
            "--n",
            "2",
            "--periods",
            "3",
            "--record",
            "1",
            "--out",
            "e.csv",
        ],
        &[
            "--f-min",
            "--f-max",
            "--n",
            "--phi0",
            "--y0",
            "--periods",
            "--record",
            "--strobe-keep",
            "--steps-per-period",
            "--out",
            "--strobe-out",
            "--floquet-periods",
            "--threads",
            "--precision",
            "--param",
            "--max-memory",
            "--contact",
        ],
    ),
    (
        "sweep",
        &[
            "--n",
            "3",
            "--transient",
            "4",
            "--chunk",
            "8",
            "--record",
            "4",
            "--max-periods",
            "40",
            "--backend",
            "cpu",
            "--no-plot",
        ],
        &[
            "--f-min",
            "--f-max",
            "--n",
            "--phi0",
            "--ics",
            "--seed",
            "--ic-gain",
            "--transient",
            "--chunk",
            "--record",
            "--max-periods",
            "--tol",
            "--p-max",
            "--steps-per-period",
            "--threads",
            "--out",
        ],
    ),
    (
        "strobe",
        &["--periods", "20", "--backend", "cpu", "--no-plot"],
        &[
            "--f",
            "--phi0",
            "--y0",
            "--periods",
            "--skip",
            "--steps-per-period",
            "--p-max",
            "--period-tol",
            "--transient-tol",
            "--time-periods",
            "--out",
        ],
    ),
    (
        "map",
        &[
            "--nf",
            "2",
            "--ny",
            "2",
            "--ics",
            "1",
            "--max-periods",
            "40",
            "--backend",
            "cpu",
            "--no-plot",
        ],
        &[
            "--f-min",
            "--f-max",
            "--nf",
            "--y-min",
            "--y-max",
            "--ny",
            "--y-param",
            "--phi0",
            "--ics",
            "--ic-margin",
            "--shard",
            "--out",
            "--seed",
            "--ic-gain",
            "--chunk",
            "--record",
            "--max-periods",
            "--tol",
            "--p-max",
            "--steps-per-period",
            "--max-memory",
        ],
    ),
    (
        "basin",
        &[
            "--res",
            "2x2",
            "--max-periods",
            "40",
            "--backend",
            "cpu",
            "--no-plot",
        ],
        &[
            "--f",
            "--phi0",
            "--x-min",
            "--x-max",
            "--y-min",
            "--y-max",
            "--res",
            "--fixed",
            "--shard",
            "--out",
            "--chunk",
            "--record",
            "--max-periods",
            "--tol",
            "--p-max",
            "--max-memory",
        ],
    ),
    (
        "orbit",
        &["--out", "o.csv"],
        &[
            "--f",
            "--phi0",
            "--y0",
            "--period",
            "--steps-per-period",
            "--out",
        ],
    ),
    (
        "continue",
        &["--max-points", "30", "--no-plot"],
        &[
            "--phi0",
            "--f-min",
            "--f-max",
            "--f",
            "--period",
            "--max-points",
            "--out",
        ],
    ),
    (
        "folds",
        &["--max-points", "30", "--no-plot"],
        &["--f-min", "--f-max", "--phi0-min", "--phi0-max", "--out"],
    ),
    (
        "road",
        &[
            "--realizations",
            "2",
            "--harmonics",
            "64",
            "--speed",
            "20",
            "--distance",
            "40",
            "--transient",
            "1",
            "--backend",
            "cpu",
            "--no-plot",
        ],
        &[
            "--class",
            "--gd0",
            "--seed",
            "--realizations",
            "--harmonics",
            "--bump",
            "--profile",
            "--speed",
            "--distance",
            "--duration",
            "--transient",
            "--spacing",
            "--out",
            "--contact",
            "--param",
            "--precision",
            "--threads",
        ],
    ),
];

/// Runs qcar in `dir` for at most `limit`; `None` if it had to be killed (a hang).
fn run_bounded(args: &[String], dir: &Path, limit: Duration) -> Option<std::process::Output> {
    let mut child = Command::new(env!("CARGO_BIN_EXE_qcar"))
        .args(args)
        .current_dir(dir)
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("qcar starts");
    // Drain the pipes while waiting, so a chatty case cannot block on a full pipe.
    let mut out = child.stdout.take().unwrap();
    let mut err = child.stderr.take().unwrap();
    let reader = std::thread::spawn(move || {
        let mut o = Vec::new();
        std::io::Read::read_to_end(&mut out, &mut o).ok();
        o
    });
    let err_reader = std::thread::spawn(move || {
        let mut e = Vec::new();
        std::io::Read::read_to_end(&mut err, &mut e).ok();
        e
    });
    let started = Instant::now();
    let status = loop {
        if let Some(s) = child.try_wait().unwrap() {
            break Some(s);
        }
        if started.elapsed() > limit {
            child.kill().ok();
            child.wait().ok();
            break None;
        }
        std::thread::sleep(Duration::from_millis(5));
    };
    let stdout = reader.join().unwrap();
    let stderr = err_reader.join().unwrap();
    status.map(|status| std::process::Output {
        status,
        stdout,
        stderr,
    })
}

/// Checks one case's properties: its exit status, or what broke.
fn check(args: &[String], dir: &Path, keep: &[&str], limit: Duration) -> Result<i32, String> {
    let Some(o) = run_bounded(args, dir, limit) else {
        return Err(format!("did not finish within {limit:?}"));
    };
    let stderr = String::from_utf8_lossy(&o.stderr);
    if stderr.contains("panicked") || stderr.contains("RUST_BACKTRACE") {
        return Err(format!("panicked: {stderr}"));
    }
    let code = o.status.code();
    if !matches!(code, Some(0) | Some(2)) {
        return Err(format!("exit status {code:?}: {stderr}"));
    }
    if code == Some(2) {
        let left: Vec<String> = common::files(dir)
            .into_iter()
            .filter(|f| !keep.contains(&f.as_str()))
            .collect();
        if !left.is_empty() {
            return Err(format!("left {left:?} after an error: {stderr}"));
        }
        if !stderr.contains("error") {
            return Err(format!("an error without a message: {stderr:?}"));
        }
    }
    if code == Some(0) {
        // Standard output, less the lines naming what was written (a file may be `inf`).
        let stdout: String = String::from_utf8_lossy(&o.stdout)
            .lines()
            .filter(|l| !l.starts_with("wrote "))
            .map(|l| format!("{l}\n"))
            .collect();
        let mut texts = vec![("stdout".to_string(), stdout)];
        for sub in [dir.to_path_buf(), dir.join("sub")] {
            if !sub.is_dir() {
                continue;
            }
            for name in common::files(&sub)
                .into_iter()
                .filter(|f| f.ends_with(".csv"))
            {
                let text = std::fs::read_to_string(sub.join(&name)).unwrap_or_default();
                texts.push((name, text));
            }
        }
        for (name, text) in texts {
            if let Some(line) = text.lines().find(|l| not_finite_unflagged(l)) {
                return Err(format!(
                    "{name} has a value that is not finite in an unflagged row: {line}"
                ));
            }
        }
    }
    Ok(code.unwrap_or(-1))
}

/// True for a line with an `inf` or `NaN` value that does not flag its member
/// (`diverged`, `unconverged`): only a flagged member may carry one.
fn not_finite_unflagged(line: &str) -> bool {
    let not_finite = line
        .split(|c: char| c == ',' || c.is_whitespace())
        .map(|w| w.trim_matches(|c: char| "()[]:;".contains(c)))
        .any(|w| matches!(w, "NaN" | "nan" | "inf" | "-inf" | "+inf"));
    not_finite && !(line.contains("diverged") || line.contains("unconverged"))
}

/// The generated command line of one case: a command's valid base, one to three of its
/// flags set (replacing the base's value) to hostile values.
fn command_case(rng: &mut Rng) -> Vec<String> {
    let (name, base, flags) = COMMANDS[rng.below(COMMANDS.len())];
    let mut args: Vec<String> = base.iter().map(|s| s.to_string()).collect();
    for _ in 0..1 + rng.below(3) {
        let flag = rng.pick(flags);
        let value = rng.pick(&VALUES).to_string();
        match args.iter().position(|a| a == flag) {
            Some(i) => args[i + 1] = value,
            None => {
                args.push(flag.to_string());
                args.push(value);
            }
        }
    }
    args.insert(0, name.to_string());
    args
}

#[test]
fn command_lines_never_panic_hang_or_leave_files() {
    let seed = env_number("QCAR_FUZZ_SEED", 0x5eed_0001);
    let cases = env_number("QCAR_FUZZ_CASES", 240);
    let mut rng = Rng(seed);
    let limit = Duration::from_secs(60);
    let mut failures = Vec::new();
    let mut exits = [0usize; 3];
    for case in 0..cases {
        let args = command_case(&mut rng);
        let dir = tempfile::tempdir().unwrap();
        std::fs::create_dir(dir.path().join("sub")).unwrap();
        match check(&args, dir.path(), &["sub"], limit) {
            Err(what) => failures.push(format!(
                "case {case} (seed {seed:#x}): qcar {args:?}: {what}"
            )),
            Ok(code) => exits[code as usize] += 1,
        }
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));
    // Not degenerate: the cases reach both the runs and the refusals.
    assert!(exits[0] > 0 && exits[2] > 0, "{exits:?}");
}

/// Keys of the `[vehicle]` table, and hostile TOML values.
const KEYS: [&str; 10] = [
    "m_body", "m_wheel", "k_s", "b_s", "e_s", "k_t", "b_t", "e_t", "g", "mass",
];
const TOML_VALUES: [&str; 16] = [
    "290",
    "0",
    "-1",
    "1e-320",
    "1e308",
    "inf",
    "nan",
    "\"290\"",
    "true",
    "[1, 2]",
    "{ a = 1 }",
    "18446744073709551616",
    "1979-05-27",
    "",
    "0x10",
    "'''x'''",
];

/// A configuration file: a `[vehicle]` table (or a misspelt one) with some keys, then
/// possibly cut or given bytes that are not UTF-8.
fn config_case(rng: &mut Rng) -> Vec<u8> {
    let mut text = String::new();
    text.push_str(rng.pick(&[
        "[vehicle]\n",
        "[vehicle]\n",
        "[vehicles]\n",
        "",
        "[[vehicle]]\n",
    ]));
    for _ in 0..rng.below(6) {
        text.push_str(&format!(
            "{} = {}\n",
            rng.pick(&KEYS),
            rng.pick(&TOML_VALUES)
        ));
    }
    let mut bytes = text.into_bytes();
    match rng.below(6) {
        0 if !bytes.is_empty() => {
            let cut = rng.below(bytes.len());
            bytes.truncate(cut);
        }
        1 => bytes.extend_from_slice(&[0xff, 0xfe, b'\n']),
        2 => bytes.extend_from_slice(b"m_body = 290\nm_body = 300\n"),
        _ => {}
    }
    bytes
}

#[test]
fn configuration_files_never_panic_hang_or_leave_files() {
    let seed = env_number("QCAR_FUZZ_SEED", 0x5eed_0002);
    let cases = env_number("QCAR_FUZZ_CASES", 240) / 2;
    let mut rng = Rng(seed);
    let mut failures = Vec::new();
    let mut exits = [0usize; 3];
    for case in 0..cases {
        let file = config_case(&mut rng);
        let dir = tempfile::tempdir().unwrap();
        std::fs::write(dir.path().join("c.toml"), &file).unwrap();
        let command = rng.pick(&["modes", "params", "orbit"]);
        let mut args = vec![command.to_string(), "--config".into(), "c.toml".into()];
        if command == "orbit" {
            args.extend(["--out".into(), "o.csv".into()]);
        }
        match check(&args, dir.path(), &["c.toml"], Duration::from_secs(60)) {
            Err(what) => failures.push(format!(
                "case {case} (seed {seed:#x}): qcar {args:?} with c.toml = {:?}: {what}",
                String::from_utf8_lossy(&file)
            )),
            Ok(code) => exits[code as usize] += 1,
        }
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));
    assert!(exits[0] > 0 && exits[2] > 0, "{exits:?}");
}
