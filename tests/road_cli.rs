//! `qcar road` from the command line: its files and columns, the summary against its own
//! members and against the ride engineer's closed form (the continuous integral of
//! `|H_q(v n)|^2 Gd(n)` for the linear vehicle), an obstacle with lift-off, a measured
//! profile, and bad input refused before work.

mod common;

use std::path::Path;

use common::{files, qcar, stderr, stdout};
use qcar::model::VehicleParams;
use qcar::model::road::{N_MAX, N_MIN, class_gd0, linear_response_rms_continuous};

fn table(path: &Path) -> (Vec<String>, Vec<Vec<String>>) {
    common::csv_table(path)
}

fn column(h: &[String], rows: &[Vec<String>], name: &str) -> Vec<f64> {
    let k = h
        .iter()
        .position(|c| c == name)
        .unwrap_or_else(|| panic!("{name}"));
    rows.iter().map(|r| r[k].parse().unwrap()).collect()
}

/// The linear vehicle on class C at 10 and 25 m/s: the summary's mean over 6 realisations
/// of 1 km is within 6 % of the continuous integral for body acceleration, a_w, travel
/// and tyre force (each realisation's averaging error and the spread between realisations
/// are a few per cent), and each mean lies inside its own 95 % interval, which is the
/// members' mean and spread.
#[test]
fn road_summary_matches_the_continuous_spectrum() {
    let dir = tempfile::tempdir().unwrap();
    let o = qcar(
        &[
            "road",
            "--class",
            "C",
            "--realizations",
            "6",
            "--speed",
            "10,25",
            "--param",
            "e_s=0",
            "--param",
            "e_t=0",
            "--out",
            "r",
        ],
        dir.path(),
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let out = stdout(&o);
    assert!(out.contains("v = 10 m/s: a_w = "), "{out}");
    assert_eq!(files(dir.path()).len(), 5, "{:?}", files(dir.path()));
    let (mh, members) = table(&dir.path().join("r_members.csv"));
    assert_eq!(
        mh[5..],
        [
            "body_acc_rms_m_s2",
            "body_acc_peak_m_s2",
            "a_w_m_s2",
            "tyre_force_rms_n",
            "dlc",
            "travel_rms_m",
            "travel_peak_m",
            "contact_lost_fraction"
        ]
    );
    assert_eq!(members.len(), 12);
    let (sh, summary) = table(&dir.path().join("r_summary.csv"));
    assert_eq!(summary.len(), 2);
    let p = VehicleParams {
        e_s: 0.0,
        e_t: 0.0,
        ..VehicleParams::default()
    };
    let gd0 = class_gd0("C").unwrap();
    let speeds = column(&mh, &members, "speed_m_s");
    for (i, speed) in [10.0, 25.0].into_iter().enumerate() {
        let want = linear_response_rms_continuous(&p, gd0, speed, N_MIN, N_MAX, 20_000);
        for (name, expected) in [
            ("body_acc_rms_m_s2", want.body_acc_m_s2),
            ("a_w_m_s2", want.a_w_m_s2),
            ("travel_rms_m", want.travel_m),
            ("tyre_force_rms_n", want.tyre_force_n),
        ] {
            let mean = column(&sh, &summary, &format!("{name}_mean"))[i];
            let lo = column(&sh, &summary, &format!("{name}_ci95_low"))[i];
            let hi = column(&sh, &summary, &format!("{name}_ci95_high"))[i];
            eprintln!(
                "{speed} m/s {name}: mean {mean:.5} [{lo:.5}, {hi:.5}], continuous integral {expected:.5}"
            );
            assert!(
                (mean / expected - 1.0).abs() < 0.06,
                "{speed} {name}: {mean} vs {expected}"
            );
            assert!(lo < mean && mean < hi);
            // The summary is the members' mean.
            let own: Vec<f64> = column(&mh, &members, name)
                .into_iter()
                .zip(&speeds)
                .filter(|(_, v)| **v == speed)
                .map(|(m, _)| m)
                .collect();
            let avg = own.iter().sum::<f64>() / own.len() as f64;
            assert!((avg - mean).abs() <= 1e-12 * mean, "{avg} vs {mean}");
        }
    }
}

#[test]
fn an_obstacle_and_a_measured_profile() {
    let dir = tempfile::tempdir().unwrap();
    let o = qcar(
        &[
            "road",
            "--bump",
            "0.08,0.6",
            "--speed",
            "5:15:3",
            "--contact",
            "unilateral",
            "--no-plot",
            "--out",
            "b",
        ],
        dir.path(),
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let (h, rows) = table(&dir.path().join("b_members.csv"));
    assert_eq!(column(&h, &rows, "speed_m_s"), [5.0, 10.0, 15.0]);
    let lost = column(&h, &rows, "contact_lost_fraction");
    assert!(lost[2] > 0.0, "{lost:?}");
    assert!(stdout(&o).contains("lift-off"), "{}", stdout(&o));
    // A measured profile: a ramp 1 cm per 10 m with a 2 cm step smoothed over 0.2 m.
    let mut csv = String::from("x_m,z_m\n");
    for i in 0..=4000 {
        let x = i as f64 * 0.1;
        let z = 0.001 * x + if x > 100.0 { 0.02 } else { 0.0 };
        csv.push_str(&format!("{x},{z}\n"));
    }
    std::fs::write(dir.path().join("p.csv"), csv).unwrap();
    let o = qcar(
        &[
            "road",
            "--profile",
            "p.csv",
            "--speed",
            "10",
            "--distance",
            "100",
            "--no-plot",
            "--out",
            "m",
        ],
        dir.path(),
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let (h, rows) = table(&dir.path().join("m_members.csv"));
    assert_eq!(rows.len(), 1);
    assert!(column(&h, &rows, "body_acc_peak_m_s2")[0] > 0.0);
}

#[test]
fn bad_road_input_is_refused_before_work() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("bad.csv"), "x_m,z_m\n0,0\n0.2,0\n0.1,0\n").unwrap();
    std::fs::write(dir.path().join("short.csv"), "x_m,z_m\n0,0\n0.2,0\n0.4,0\n").unwrap();
    for (args, needle) in [
        (vec!["road", "--speed", "0"], "invalid --speed = 0"),
        (vec!["road", "--speed", "10,x"], "--speed"),
        (vec!["road", "--speed", "30:5:3"], "FROM < TO"),
        (vec!["road", "--class", "Z"], "invalid --class = Z"),
        (vec!["road", "--gd0", "-1"], "invalid --gd0 = -1"),
        (
            vec!["road", "--realizations", "0"],
            "invalid --realizations = 0",
        ),
        (vec!["road", "--bump", "0,1"], "invalid --bump = 0"),
        (vec!["road", "--bump", "0.1"], "H,L"),
        (vec!["road", "--distance", "-5"], "invalid --distance = -5"),
        (vec!["road", "--distance", "1e12"], "invalid --distance"),
        (vec!["road", "--profile", "bad.csv"], "row 3"),
        // Named by its flag, the reason in words.
        (
            vec!["road", "--profile", "missing.csv"],
            "configuration error in --profile missing.csv: no such file",
        ),
        (vec!["road", "--profile", "short.csv"], "m the run needs"),
        (vec!["road", "--profile", "missing.csv"], "missing.csv"),
    ] {
        let o = qcar(&args, dir.path());
        let err = stderr(&o);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {err}");
        assert!(err.contains(needle), "{args:?}: `{err}` lacks `{needle}`");
        let mut left = files(dir.path());
        left.retain(|f| !f.ends_with(".csv") || f.starts_with("road"));
        assert!(left.is_empty(), "{args:?} left {left:?}");
    }
}

/// Members that run away are said to have, per speed, with the count (the summary's
/// a_w was a bare NaN, exit 0 and no word of divergence).
#[test]
fn diverged_road_members_are_reported() {
    let dir = tempfile::tempdir().unwrap();
    let o = qcar(
        &[
            "road",
            "--backend",
            "cpu",
            "--no-plot",
            "--speed",
            "10",
            "--distance",
            "20",
            "--transient",
            "0",
            "--realizations",
            "1",
            "--gd0",
            "1e10",
            "--out",
            "d",
        ],
        dir.path(),
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let said = stdout(&o);
    assert!(
        said.contains("v = 10 m/s: 1 of 1 members diverged"),
        "{said}"
    );
}

/// The 95 % interval of a non-negative metric stays non-negative: on a class E road at
/// 30 m/s the wheel leaves the road in a few of three realisations, and the symmetric
/// interval `mean -+ t s / sqrt(R)` would reach below zero; its lower end is 0 instead,
/// the upper one unchanged.
#[test]
fn a_fractions_interval_is_clipped_to_its_range() {
    let dir = tempfile::tempdir().unwrap();
    let o = qcar(
        &[
            "road",
            "--class",
            "E",
            "--speed",
            "108km/h",
            "--realizations",
            "3",
            "--harmonics",
            "256",
            "--distance",
            "200",
            "--no-plot",
            "--out",
            "r",
        ],
        dir.path(),
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let (sh, summary) = table(&dir.path().join("r_summary.csv"));
    assert_eq!(column(&sh, &summary, "speed_m_s"), [30.0]);
    let mean = column(&sh, &summary, "contact_lost_fraction_mean")[0];
    let lo = column(&sh, &summary, "contact_lost_fraction_ci95_low")[0];
    let hi = column(&sh, &summary, "contact_lost_fraction_ci95_high")[0];
    eprintln!("contact lost: mean {mean}, interval [{lo}, {hi}]");
    assert!(mean > 0.0 && hi < 1.0, "{mean} {hi}");
    assert!(
        2.0 * mean - hi < 0.0,
        "the symmetric interval stays above 0 here"
    );
    assert_eq!(lo, 0.0);
}

/// `--speed 80` runs at 80 m/s, as every plain number is SI, but says that this is
/// 288 km/h; `80km/h` runs at 22.2 m/s and says nothing.
#[test]
fn a_plain_fast_speed_is_noted_and_km_h_is_read() {
    let dir = tempfile::tempdir().unwrap();
    let args = |speed: &'static str| {
        [
            "road",
            "--speed",
            speed,
            "--realizations",
            "1",
            "--harmonics",
            "64",
            "--distance",
            "50",
            "--no-plot",
            "--out",
            "r",
        ]
    };
    let o = qcar(&args("80"), dir.path());
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("80 m/s is 288 km/h (write 80km/h for km/h)"),
        "{}",
        stderr(&o)
    );
    let o = qcar(&args("80km/h"), dir.path());
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(!stderr(&o).contains("km/h"), "{}", stderr(&o));
    assert!(stdout(&o).contains("v = 22.2"), "{}", stdout(&o));
}
