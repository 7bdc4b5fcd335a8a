//! The figures as a journal expects them, read from their SVG text: symbols instead of
//! the code's ASCII names, powers of ten on log axes, special points labelled with the
//! events CSV's index, one legend per figure, contours on signed maps, and a figure
//! that says so when a study found nothing.

mod common;

use std::path::Path;

use common::{qcar, stderr};

fn ok(args: &[&str], dir: &Path) {
    let o = qcar(args, dir);
    assert!(o.status.success(), "{args:?}: {}", stderr(&o));
}

/// The text elements of an SVG, trimmed, with `&gt;` and `&lt;` decoded.
fn texts(path: &Path) -> Vec<String> {
    let svg = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let mut out = Vec::new();
    let mut rest = svg.as_str();
    while let Some(start) = rest.find("<text") {
        rest = &rest[start..];
        let Some(open) = rest.find('>') else { break };
        let Some(close) = rest.find("</text>") else {
            break;
        };
        out.push(
            rest[open + 1..close]
                .trim()
                .replace("&gt;", ">")
                .replace("&lt;", "<")
                .replace("&amp;", "&"),
        );
        rest = &rest[close..];
    }
    out
}

/// No ASCII stand-ins in a figure's text: `phi0`, `mu`, `lambda`, `x1`, `^2`, `1e-3`.
fn typeset(texts: &[String], figure: &str) {
    for t in texts {
        for word in t.split(|c: char| !(c.is_alphanumeric() || c == '_')) {
            assert!(
                !["phi0", "mu", "lambda", "x1", "x2", "F_t"].contains(&word),
                "{figure}: `{t}` has the ASCII name {word}"
            );
        }
        assert!(!t.contains('^'), "{figure}: `{t}`");
        let e_notation = t
            .split_once('e')
            .is_some_and(|(a, b)| a.parse::<f64>().is_ok() && b.parse::<i32>().is_ok());
        assert!(!e_notation, "{figure}: tick `{t}` in e notation");
    }
}

#[test]
fn continuation_figures_label_special_points_with_their_events_row() {
    let dir = tempfile::tempdir().unwrap();
    ok(
        &[
            "continue", "--phi0", "1", "--f-min", "0.3", "--f-max", "3", "--out", "c", "--plot",
            "c.svg", "-q",
        ],
        dir.path(),
    );
    let t = texts(&dir.path().join("c.svg"));
    typeset(&t, "c.svg");
    let events = std::fs::read_to_string(dir.path().join("c_events.csv")).unwrap();
    let folds: Vec<&str> = events
        .lines()
        .skip(1)
        .filter(|l| l.split(',').nth(2) == Some("fold"))
        .map(|l| l.split(',').nth(1).unwrap())
        .collect();
    assert_eq!(folds.len(), 2, "{events}");
    for point in folds {
        // Labelled on both panels, the body's and the wheel's.
        let label = format!("LP {point}");
        assert_eq!(
            t.iter().filter(|s| **s == label).count(),
            2,
            "{label}: {t:?}"
        );
    }
    assert!(t.iter().any(|s| s == "LP: fold"), "{t:?}");
    assert!(t.iter().any(|s| s.contains("φ₀ = 1 m")), "{t:?}");
    // Two panels, one legend.
    for entry in ["stable", "unstable", "LP: fold"] {
        assert_eq!(
            t.iter().filter(|s| *s == entry).count(),
            1,
            "{entry}: {t:?}"
        );
    }
}

#[test]
fn a_fold_search_that_finds_nothing_says_so_in_its_figure() {
    let dir = tempfile::tempdir().unwrap();
    // The paper's vehicle has its cusp at about 0.46 m: below it the response is single.
    ok(
        &[
            "folds",
            "--phi0-max",
            "0.3",
            "--out",
            "k",
            "--plot",
            "k.svg",
            "-q",
        ],
        dir.path(),
    );
    let t = texts(&dir.path().join("k.svg"));
    typeset(&t, "k.svg");
    assert!(
        t.iter().any(|s| s.starts_with("No fold in this range")),
        "{t:?}"
    );
    assert!(
        t.iter()
            .any(|s| s == "branch searched for folds, φ₀ = 0.3 m"),
        "{t:?}"
    );
    // The amplitude axis has at least four ticks.
    let ticks = t.iter().filter(|s| s.parse::<f64>().is_ok()).count();
    assert!(ticks >= 8, "{t:?}");
}

#[test]
fn signed_maps_have_their_contours_and_every_map_its_symbols() {
    let dir = tempfile::tempdir().unwrap();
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
            "--out",
            "m",
            "--plot",
            "m.svg",
            "--backend",
            "cpu",
            "-q",
        ],
        dir.path(),
    );
    let lyapunov = texts(&dir.path().join("m_lyapunov.svg"));
    assert!(
        lyapunov.iter().any(|s| s.starts_with("λ = 0")),
        "{lyapunov:?}"
    );
    // A signed colour bar: ticks on both sides of zero.
    assert!(lyapunov.iter().any(|s| s.starts_with('-')), "{lyapunov:?}");
    let mu = texts(&dir.path().join("m_max_abs_mu.svg"));
    assert!(
        mu.iter()
            .any(|s| s.starts_with("|μ| = 1: stability boundary")),
        "{mu:?}"
    );
    for entry in std::fs::read_dir(dir.path()).unwrap() {
        let path = entry.unwrap().path();
        if path.extension().is_some_and(|e| e == "svg") {
            let t = texts(&path);
            typeset(&t, &path.display().to_string());
            assert!(t.iter().any(|s| s == "ground amplitude φ₀ [m]"), "{t:?}");
        }
    }
}

#[test]
fn sweeps_write_powers_of_ten_and_roads_the_speed_unit_given() {
    let dir = tempfile::tempdir().unwrap();
    ok(
        &[
            "sweep", "--n", "8", "--phi0", "0.05", "--out", "s", "--plot", "s.svg", "-q",
        ],
        dir.path(),
    );
    let t = texts(&dir.path().join("s.svg"));
    typeset(&t, "s.svg");
    assert!(t.iter().any(|s| s == "10⁻¹"), "{t:?}");
    assert!(t.iter().any(|s| s == "amp(x₁)/φ₀ [-]"), "{t:?}");
    ok(
        &[
            "road",
            "--speed",
            "80km/h",
            "--realizations",
            "2",
            "--out",
            "r",
            "--plot",
            "r.svg",
            "-q",
        ],
        dir.path(),
    );
    let t = texts(&dir.path().join("r.svg"));
    typeset(&t, "r.svg");
    for want in [
        "speed v [km/h]",
        "a_w [m/s²]",
        "95 % interval of the mean",
        "mean over realisations",
    ] {
        assert!(t.iter().any(|s| s == want), "{want}: {t:?}");
    }
    // The comfort band the data lie in is drawn and named.
    assert!(t.iter().any(|s| s.contains("(ISO 2631-1)")), "{t:?}");
    // Plain speeds are m/s, and the axis says so.
    ok(
        &[
            "road",
            "--speed",
            "10,20",
            "--realizations",
            "2",
            "--out",
            "r2",
            "--plot",
            "r2.svg",
            "-q",
        ],
        dir.path(),
    );
    let t = texts(&dir.path().join("r2.svg"));
    assert!(t.iter().any(|s| s == "speed v [m/s]"), "{t:?}");
}
