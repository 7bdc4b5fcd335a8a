//! `qcar ensemble`, `qcar devices` and `qcar bench` from the command line.

mod common;

use std::path::Path;

use common::{files, qcar_env, stderr, stdout};
use qcar::ensemble::Precision;

fn qcar(args: &[&str], dir: &Path, env: &[(&str, &str)]) -> std::process::Output {
    qcar_env(args, dir, env)
}

fn rows(path: &Path) -> Vec<Vec<String>> {
    common::csv_table(path).1
}

/// Does `--backend gpu` find an adapter that runs `precision`? (Skips with the reason
/// printed when not, or fails where `QCAR_REQUIRE_GPU` demands one.)
fn has_gpu(precision: Precision) -> bool {
    common::gpu_for(precision, qcar::backend::GpuOptions::default()).is_some()
}

const SMALL: [&str; 12] = [
    "ensemble",
    "--f-min",
    "0.5",
    "--f-max",
    "20",
    "--n",
    "96",
    "--periods",
    "40",
    "--record",
    "4",
    "--log",
];

#[test]
fn ensemble_csv_on_cpu_and_gpu_agree() {
    let dir = tempfile::tempdir().unwrap();
    let mut args = SMALL.to_vec();
    args.extend([
        "--backend",
        "cpu",
        "--out",
        "cpu.csv",
        "--strobe-out",
        "cpu_s.csv",
    ]);
    let o = qcar(&args, dir.path(), &[]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(stderr(&o).contains("backend: cpu"), "{}", stderr(&o));
    assert!(stdout(&o).contains("0 diverged"), "{}", stdout(&o));
    let cpu = rows(&dir.path().join("cpu.csv"));
    assert_eq!(cpu.len(), 96);
    let header = csv::Reader::from_path(dir.path().join("cpu.csv"))
        .unwrap()
        .headers()
        .unwrap()
        .clone();
    assert_eq!(
        header.iter().take(14).collect::<Vec<_>>(),
        [
            "member",
            "f_hz",
            "phi0_m",
            "status",
            "x1_min_m",
            "x1_max_m",
            "x2_min_m",
            "x2_max_m",
            "travel_min_m",
            "travel_max_m",
            "tyre_force_min_n",
            "tyre_force_max_n",
            "body_acc_min_m_s2",
            "body_acc_max_m_s2"
        ]
    );
    assert!(cpu.iter().all(|r| r[3] == "ok"));
    // Log spacing from 0.5 to 20 Hz.
    let f: Vec<f64> = cpu.iter().map(|r| r[1].parse().unwrap()).collect();
    assert_eq!((f[0], f[95]), (0.5, 20.0));
    assert!((f[1] / f[0] - f[95] / f[94]).abs() < 1e-12);
    // 16 points (the default) per member: k = 25..=40.
    let strobe = rows(&dir.path().join("cpu_s.csv"));
    assert_eq!(strobe.len(), 96 * 16);
    assert_eq!(
        (strobe[0][1].as_str(), strobe[15][1].as_str()),
        ("25", "40")
    );

    if !has_gpu(Precision::F64) {
        return;
    }
    let mut args = SMALL.to_vec();
    args.extend(["--backend", "gpu", "--out", "gpu.csv"]);
    let o = qcar(&args, dir.path(), &[]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(stderr(&o).contains("backend: gpu"), "{}", stderr(&o));
    let gpu = rows(&dir.path().join("gpu.csv"));
    for (c, g) in cpu.iter().zip(&gpu) {
        assert_eq!(c[..4], g[..4]);
        for k in 4..18 {
            let (a, b): (f64, f64) = (c[k].parse().unwrap(), g[k].parse().unwrap());
            assert!(
                (a - b).abs() <= 1e-12 * a.abs().max(1e-3),
                "{k}: {a} vs {b}"
            );
        }
    }
}

#[test]
fn auto_falls_back_to_cpu_without_adapters() {
    let dir = tempfile::tempdir().unwrap();
    // WGPU_BACKEND=metal: no Metal on Linux, hence no adapter at all.
    let env = [("WGPU_BACKEND", "metal")];
    let args = ["ensemble", "--n", "8", "--periods", "10", "--out", "a.csv"];
    let o = qcar(&args, dir.path(), &env);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("(auto: no GPU adapter found)"),
        "{}",
        stderr(&o)
    );
    assert_eq!(rows(&dir.path().join("a.csv")).len(), 8);

    let dir = tempfile::tempdir().unwrap();
    let mut args = SMALL.to_vec();
    args.extend(["--backend", "gpu", "--out", "g.csv"]);
    let o = qcar(&args, dir.path(), &env);
    assert_eq!(o.status.code(), Some(1));
    assert!(
        stderr(&o).contains("no GPU adapter found"),
        "{}",
        stderr(&o)
    );
    assert!(files(dir.path()).is_empty());

    let o = qcar(&["devices"], dir.path(), &env);
    assert!(stdout(&o).contains("no GPU adapter found"));
}

/// With only software adapters (lavapipe here), `auto` runs the CPU backend and says why;
/// naming the adapter takes it.
#[test]
fn auto_leaves_software_adapters_to_be_asked_for() {
    let dir = tempfile::tempdir().unwrap();
    // f32, so that an adapter without f64 (Mesa's GL one) is a candidate too.
    if !has_gpu(Precision::F32) {
        return;
    }
    let devices = stdout(&qcar(&["devices"], dir.path(), &[]));
    let hardware = devices
        .lines()
        .any(|l| l.contains("device type:") && !l.contains("device type: Cpu"));
    if hardware {
        eprintln!("a hardware adapter exists: auto may take it; nothing to check");
        return;
    }
    let args = [
        "ensemble",
        "--n",
        "8",
        "--periods",
        "10",
        "--precision",
        "f32",
        "--out",
        "a.csv",
    ];
    let o = qcar(&args, dir.path(), &[]);
    assert!(o.status.success(), "{}", stderr(&o));
    let e = stderr(&o);
    assert!(
        e.contains("backend: cpu (") && e.contains("is a software rasteriser"),
        "{e}"
    );
    let mut named = args.to_vec();
    named.extend(["--adapter", "llvmpipe"]);
    let o = qcar(&named, dir.path(), &[]);
    assert!(o.status.success(), "{}", stderr(&o));
    let e = stderr(&o);
    assert!(e.contains("backend: gpu") && e.contains("llvmpipe"), "{e}");
}

/// Runs `ensemble` with bad arguments: exit status 2, `needle` in the message, no file.
fn assert_rejected(extra: &[&str], needle: &str) {
    let mut args = vec!["ensemble", "--periods", "10", "--out", "x.csv"];
    args.extend_from_slice(extra);
    args.extend(["--strobe-out", "s.csv"]);
    common::assert_refused(&args, needle);
}

#[test]
fn ensemble_rejects_bad_input_before_work() {
    assert_rejected(&["--f-min", "0"], "invalid --f-min = 0");
    assert_rejected(&["--f-min", "3", "--f-max", "2"], "invalid --f-max = 2");
    assert_rejected(&["--nf", "0"], "invalid --nf = 0");
    // The old spelling is a hidden alias.
    assert_rejected(&["--n", "0"], "invalid --nf = 0");
    assert_rejected(&["--record", "0"], "invalid --record = 0");
    assert_rejected(
        &["--record", "11"],
        "invalid --record = 11: must be <= --periods = 10",
    );
    assert_rejected(&["--strobe-keep", "0"], "invalid --strobe-keep = 0");
    assert_rejected(&["--phi0", "-1"], "invalid --phi0 = -1");
    assert_rejected(
        &["--steps-per-period", "2"],
        "invalid --steps-per-period = 2",
    );
    assert_rejected(&["--threads", "0"], "invalid --threads = 0");
    assert_rejected(&["--param", "b_s=-3"], "invalid b_s = -3");
    assert_rejected(&["--precision", "f16"], "f16");
    assert_rejected(&["--backend", "tpu"], "tpu");
    assert_rejected(
        &["--adapter", "no-such-adapter"],
        "invalid --adapter = no-such-adapter",
    );
    // Frequencies so low that a period needs more than 2^24 steps.
    assert_rejected(
        &["--f-min", "1e-5", "--f-max", "1e-4"],
        "invalid --f-min = 1e-5: must be >= 4.219e-5 Hz for this vehicle (a period of the forcing takes at most 16777216 RK4 steps)",
    );
}

#[test]
fn devices_lists_adapters() {
    let dir = tempfile::tempdir().unwrap();
    let o = qcar(&["devices"], dir.path(), &[]);
    assert!(o.status.success(), "{}", stderr(&o));
    let text = stdout(&o);
    if common::gpu_required(Precision::F32) {
        assert!(text.contains("[0]"), "{text}");
        assert!(text.contains("storage binding"), "{text}");
    }
    if common::gpu_required(Precision::F64) {
        assert!(text.contains("f64 (SHADER_F64): yes"), "{text}");
    }
}

/// f64 asked of an adapter without it is the user's choice refused (exit 2), told before
/// a device is opened on the adapter (which the `backend:` line would say). The GL pass of
/// CI, a GL adapter and no Vulkan one, must have such an adapter.
#[test]
fn f64_on_an_adapter_without_it_is_refused_before_it_opens() {
    let dir = tempfile::tempdir().unwrap();
    let listing = stdout(&qcar(&["devices"], dir.path(), &[]));
    let without_f64 = listing
        .split("\n[")
        .find(|entry| entry.contains("f64 (SHADER_F64): no"))
        .and_then(|entry| entry.trim_start_matches('[').split(']').next())
        .map(str::to_string);
    let Some(index) = without_f64 else {
        let gl_pass = common::gpu_required(Precision::F32) && !common::gpu_required(Precision::F64);
        assert!(
            !gl_pass,
            "the GL pass has no adapter without f64: {listing}"
        );
        eprintln!("skipped: every adapter here has f64 (or there is none)");
        return;
    };
    let o = qcar(
        &[
            "ensemble",
            "--backend",
            "gpu",
            "--precision",
            "f64",
            "--adapter",
            &index,
            "--n",
            "8",
        ],
        dir.path(),
        &[],
    );
    let e = stderr(&o);
    assert_eq!(o.status.code(), Some(2), "{e}");
    assert!(e.contains("cannot run f64 (it lacks SHADER_F64)"), "{e}");
    assert!(!e.contains("backend:"), "{e}");
    assert!(files(dir.path()).is_empty(), "{:?}", files(dir.path()));
}

#[test]
fn bench_writes_its_table() {
    let dir = tempfile::tempdir().unwrap();
    let o = qcar(
        &[
            "bench",
            "--members",
            "64,128",
            "--steps-per-period",
            "32",
            "--periods",
            "2",
            "--repeat",
            "1",
            "--csv",
            "b.csv",
        ],
        dir.path(),
        &[],
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let text = std::fs::read_to_string(dir.path().join("b.csv")).unwrap();
    assert_eq!(
        text.lines().next().unwrap(),
        "backend,adapter,precision,kernel,members,steps_per_period,periods,seconds,member_steps_per_s"
    );
    let table = rows(&dir.path().join("b.csv"));
    // The CPU backend in f32 and f64 at both sizes, each kernel.
    let cpu: Vec<_> = table.iter().filter(|r| &r[0] == "cpu").collect();
    assert_eq!(cpu.len(), 16);
    assert!(cpu.iter().any(|r| &r[2] == "f32") && cpu.iter().any(|r| &r[2] == "f64"));
    for kernel in ["plain", "floquet", "lyapunov", "road"] {
        assert_eq!(cpu.iter().filter(|r| r[3] == kernel).count(), 4, "{kernel}");
    }
    assert!(stdout(&o).contains("floquet: ") && stdout(&o).contains("x the plain kernel's rate"));
    assert!(stdout(&o).contains("road: "));
    for r in &table {
        let rate: f64 = r[8].parse().unwrap();
        let secs: f64 = r[7].parse().unwrap();
        let members: f64 = r[4].parse().unwrap();
        assert!((rate * secs - members * 32.0 * 2.0).abs() <= 1e-6 * rate * secs);
    }
    // Both sizes in f32, and in f64 where the adapter has it, each kernel.
    let gpu_rows = table.iter().filter(|r| &r[0] == "gpu").count();
    if has_gpu(Precision::F64) {
        assert_eq!(gpu_rows, 16);
    } else if has_gpu(Precision::F32) {
        assert_eq!(gpu_rows, 8);
    } else {
        assert_eq!(gpu_rows, 0);
    }

    // Every instruction set of this CPU, in one precision.
    let o = qcar(
        &[
            "bench",
            "--backend",
            "cpu",
            "--simd",
            "all",
            "--precision",
            "f64",
            "--members",
            "64",
            "--steps-per-period",
            "32",
            "--periods",
            "2",
            "--repeat",
            "1",
            "--kernels",
            "plain",
            "--csv",
            "s.csv",
        ],
        dir.path(),
        &[],
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let table = rows(&dir.path().join("s.csv"));
    let levels = qcar::backend::cpu::Simd::supported();
    assert_eq!(table.len(), levels.len());
    for level in levels {
        let name = format!("cpu ({level},");
        assert!(
            table
                .iter()
                .any(|r| r[1].starts_with(&name) && &r[2] == "f64"),
            "{name}"
        );
    }
}

/// `--floquet` and `--lyapunov`: the multipliers of settled period-1 members are those of
/// Newton's orbit (`studies::orbit`, found without the ensemble), and over a long window
/// the exponent is `ln |mu1| / T` (the growth of the aligned vector per period).
#[test]
fn floquet_and_lyapunov_columns_match_the_orbit() {
    use qcar::model::{Excitation, VehicleParams};
    use qcar::studies::orbit::{OrbitSpec, find_orbit};
    let dir = tempfile::tempdir().unwrap();
    let o = qcar(
        &[
            "ensemble",
            "--n",
            "4",
            "--phi0",
            "0.3",
            "--f-min",
            "0.8",
            "--f-max",
            "3",
            "--periods",
            "600",
            "--record",
            "300",
            "--steps-per-period",
            "800",
            "--floquet",
            "--lyapunov",
            "--backend",
            "cpu",
            "--out",
            "e.csv",
        ],
        dir.path(),
        &[],
    );
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(
        stdout(&o).contains("max |mu| < 1 for 4 members, >= 1 for 0"),
        "{}",
        stdout(&o)
    );
    let path = dir.path().join("e.csv");
    let header: Vec<String> = csv::Reader::from_path(&path)
        .unwrap()
        .headers()
        .unwrap()
        .iter()
        .map(str::to_string)
        .collect();
    let col = |name: &str| header.iter().position(|h| h == name).unwrap();
    let tail: Vec<&str> = header[header.len() - 10..]
        .iter()
        .map(String::as_str)
        .collect();
    assert_eq!(
        tail,
        [
            "mu1_re",
            "mu1_im",
            "mu2_re",
            "mu2_im",
            "mu3_re",
            "mu3_im",
            "mu4_re",
            "mu4_im",
            "max_abs_mu",
            "lyapunov_1_s"
        ]
    );
    for row in rows(&path) {
        let v = |name: &str| row[col(name)].parse::<f64>().unwrap();
        let f = v("f_hz");
        let orbit = find_orbit(&OrbitSpec {
            vehicle: VehicleParams::default(),
            excitation: Excitation { phi0: 0.3, f },
            period: 1,
            y0: None,
            steps_per_period: Some(800),
        })
        .unwrap();
        for (k, mu) in orbit.multipliers.iter().enumerate().take(2) {
            let (re, im) = (v(&format!("mu{}_re", k + 1)), v(&format!("mu{}_im", k + 1)));
            let err = ((re - mu.re).powi(2) + (im - mu.im).powi(2)).sqrt() / mu.norm();
            assert!(err < 1e-8, "f = {f}: mu{} {re}{im:+}i vs {mu}", k + 1);
        }
        assert!((v("max_abs_mu") - orbit.multipliers[0].norm()).abs() < 1e-8);
        let want = orbit.multipliers[0].norm().ln() * f;
        assert!(
            (v("lyapunov_1_s") - want).abs() < 0.01,
            "f = {f}: {} vs ln|mu1|/T = {want}",
            v("lyapunov_1_s")
        );
    }
}
