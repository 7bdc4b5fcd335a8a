//! `qcar rerun NAME.meta.json`: a study again from its sidecar, byte for byte on the same
//! engine and precision, with the recorded settings (not this build's flags and defaults),
//! from any directory.

mod common;

use std::path::Path;

use common::{files, qcar, stderr};

fn ok(args: &[&str], dir: &Path) -> String {
    let o = qcar(args, dir);
    assert!(o.status.success(), "{args:?}: {}", stderr(&o));
    stderr(&o)
}

fn same_bytes(a: &Path, b: &Path) {
    let (x, y) = (std::fs::read(a).unwrap(), std::fs::read(b).unwrap());
    assert!(x == y, "{} and {} differ", a.display(), b.display());
}

fn sidecar(path: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
}

/// A sweep, a map and two road studies (ISO roads, and a measured profile named by a
/// relative path) on a vehicle from a relative --config, rerun from another directory:
/// every CSV the same bytes; and a rerun of the rerun too.
#[test]
fn rerun_reproduces_a_sweep_a_map_and_a_road_byte_for_byte() {
    let root = tempfile::tempdir().unwrap();
    let (first, second, third) = (
        root.path().join("a"),
        root.path().join("b"),
        root.path().join("c"),
    );
    for d in [&first, &second, &third] {
        std::fs::create_dir(d).unwrap();
    }
    std::fs::write(first.join("v.toml"), "[vehicle]\nm_body = 300\nk_s = 2e4\n").unwrap();
    let profile: String = std::iter::once("x_m,z_m\n".to_string())
        .chain((0..=400).map(|i| {
            let x = 0.25 * i as f64;
            format!("{x},{}\n", 0.01 * (0.7 * x).sin())
        }))
        .collect();
    std::fs::write(first.join("p.csv"), profile).unwrap();
    let vehicle = ["--config", "v.toml", "--backend", "cpu", "--no-plot"];
    let runs: [(&[&str], &[&str]); 4] = [
        (
            &[
                "sweep", "--nf", "12", "--phi0", "0.1,0.3", "--ics", "2", "--out", "s",
            ],
            &["s.csv", "s_jumps.csv"],
        ),
        (
            &["map", "--nf", "6", "--ny", "4", "--ics", "2", "--out", "m"],
            &["m_cells.csv", "m_attractors.csv"],
        ),
        (
            &[
                "road",
                "--speed",
                "20km/h,30",
                "--realizations",
                "2",
                "--harmonics",
                "128",
                "--distance",
                "100",
                "--out",
                "r",
            ],
            &["r_members.csv", "r_summary.csv"],
        ),
        (
            &[
                "road",
                "--profile",
                "p.csv",
                "--speed",
                "10",
                "--distance",
                "50",
                "--transient",
                "2s",
                "--out",
                "q",
            ],
            &["q_members.csv", "q_summary.csv"],
        ),
    ];
    for (args, csvs) in runs {
        ok(&[args, &vehicle[..]].concat(), &first);
        let meta = format!("../a/{}", csvs[0].replace(".csv", ".meta.json"));
        let prefix = args[args.iter().position(|a| *a == "--out").unwrap() + 1];
        let said = ok(&["rerun", &meta, "--out", prefix], &second);
        assert!(said.contains("rerun: "), "{said}");
        for c in csvs {
            same_bytes(&first.join(c), &second.join(c));
        }
        // The rerun's sidecar names the run it repeated; a rerun of it repeats that one.
        let again = format!("../b/{}", csvs[0].replace(".csv", ".meta.json"));
        let rerun_of = &sidecar(&second.join(csvs[0].replace(".csv", ".meta.json")))["rerun_of"];
        assert_eq!(rerun_of["command_line"][1], args[0], "{rerun_of}");
        ok(&["rerun", &again, "--out", prefix], &third);
        for c in csvs {
            same_bytes(&first.join(c), &third.join(c));
        }
    }
}

/// The rerun runs the recorded settings, not the ones its command line would resolve to
/// in this build: a sidecar whose grid and vehicle were changed reruns the changed ones.
#[test]
fn rerun_takes_the_recorded_settings_not_the_flags() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    ok(
        &[
            "sweep",
            "--nf",
            "5",
            "--direction",
            "up",
            "--no-plot",
            "--backend",
            "cpu",
            "--out",
            "s",
        ],
        d,
    );
    let mut meta = sidecar(&d.join("s.meta.json"));
    meta["study"]["frequencies"] = serde_json::json!([1.0, 2.0, 4.0]);
    std::fs::write(d.join("edited.meta.json"), meta.to_string()).unwrap();
    ok(&["rerun", "edited.meta.json", "--out", "t"], d);
    let f: Vec<String> = csv::Reader::from_path(d.join("t.csv"))
        .unwrap()
        .records()
        .map(|r| r.unwrap()[0].to_string())
        .collect();
    assert_eq!(f, ["1", "2", "4"]);
    // A command without recorded settings still takes the recorded vehicle.
    let small = [
        "--nf",
        "4",
        "--periods",
        "8",
        "--record",
        "2",
        "--backend",
        "cpu",
    ];
    ok(&[&["ensemble", "--out", "e.csv"][..], &small].concat(), d);
    let mut meta = sidecar(&d.join("e.meta.json"));
    meta["vehicle"]["m_body"] = serde_json::json!(300.0);
    std::fs::write(d.join("heavier.meta.json"), meta.to_string()).unwrap();
    ok(&["rerun", "heavier.meta.json", "--out", "h.csv"], d);
    assert_eq!(sidecar(&d.join("h.meta.json"))["vehicle"]["m_body"], 300.0);
    ok(
        &[
            &["ensemble", "--param", "m_body=300", "--out", "direct.csv"][..],
            &small,
        ]
        .concat(),
        d,
    );
    same_bytes(&d.join("h.csv"), &d.join("direct.csv"));
}

/// What is not a rerunnable sidecar is refused with exit 2, naming it, before any work.
#[test]
fn rerun_refuses_what_is_not_a_sidecar() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let cases = [
        ("missing.meta.json", None, "no such file"),
        ("text.meta.json", Some("not json"), "not a qcar sidecar"),
        (
            "modes.meta.json",
            Some(r#"{"command_line":["qcar","modes"]}"#),
            "writes no results to rerun",
        ),
        (
            "bad.meta.json",
            Some(r#"{"command_line":["qcar","sweep","--bogus"]}"#),
            "does not parse here",
        ),
        (
            "foreign.meta.json",
            Some(r#"{"command_line":["qcar","sweep"],"study":{"grid":1}}"#),
            "not a sweep study of this build",
        ),
    ];
    for (name, text, needle) in cases {
        if let Some(t) = text {
            std::fs::write(d.join(name), t).unwrap();
        }
        let o = qcar(&["rerun", name], d);
        assert_eq!(o.status.code(), Some(2), "{name}: {}", stderr(&o));
        assert!(stderr(&o).contains(needle), "{name}: {}", stderr(&o));
        assert!(stderr(&o).contains(name), "{name}: {}", stderr(&o));
        let mut left = files(d);
        left.retain(|f| !f.ends_with(".meta.json"));
        assert!(left.is_empty(), "{name} left {left:?}");
    }
}
