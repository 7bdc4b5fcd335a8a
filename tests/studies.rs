//! The studies: sweeps against the reference sweep, hysteresis and multistability at large
//! amplitude, maps, basins on both backends, attractor identification.

mod common;

use common::{num, read_records};
use qcar::analysis::attractors::{Features, Kind, MatchOptions, cluster, same_attractor};
use qcar::backend::{CpuBackend, GpuOptions, NoProgress};
use qcar::ensemble::axis;
use qcar::model::{Excitation, VehicleParams};
use qcar::studies::basin::{BasinSpec, Plane, label_basin, run_basin};
use qcar::studies::map::{AxisSpec, MapSpec, SecondAxis, Seeding, run_map};
use qcar::studies::sweep::{Direction, SweepSpec, run_sweep};
use qcar::studies::{AttractorMapper, ConvergeOptions, IcBox, IcMode};

fn sweep_spec(frequencies: Vec<f64>, phi0: f64, multistart: usize) -> SweepSpec {
    SweepSpec {
        vehicle: VehicleParams::default(),
        frequencies,
        amplitudes: vec![phi0],
        directions: vec![Direction::Up, Direction::Down],
        multistart,
        ic_mode: IcMode::Random { seed: 1 },
        ic_box: IcBox::default(),
        mapper: AttractorMapper::default(),
    }
}

#[test]
fn sweep_at_case_amplitude_matches_reference_and_has_no_jump() {
    let rows = read_records("sweep_phi0_0.05.csv");
    let mut fs: Vec<f64> = rows
        .iter()
        .filter(|r| r[1] == "up")
        .map(|r| num(&r[0]))
        .collect();
    fs.sort_by(f64::total_cmp);
    assert_eq!(fs.len(), 150);
    let r = run_sweep(
        &CpuBackend::new(None),
        &sweep_spec(fs, 0.05, 0),
        &NoProgress,
    )
    .unwrap();
    assert!(r.jumps.is_empty(), "{:?}", r.jumps);
    assert!(r.windows.is_empty(), "{:?}", r.windows);
    let mut worst = 0.0f64;
    for p in &r.points {
        let d = p.direction.unwrap().label();
        let row = rows
            .iter()
            .find(|row| row[1] == d && (num(&row[0]) - p.f).abs() <= 1e-9 * p.f)
            .expect("reference row at this frequency");
        assert_eq!(p.steady.features.kind, Kind::Periodic(1), "f = {}", p.f);
        let a = p.steady.features.amplitudes();
        for (k, col) in [(0, 2), (1, 3)] {
            let want = num(&row[col]);
            worst = worst.max((a[k] - want).abs() / want);
        }
    }
    eprintln!("sweep vs reference: worst relative amplitude difference {worst:e}");
    assert!(worst <= 1e-5, "{worst:e}");
    assert_eq!(r.points.len(), 300);
}

/// The folds of the body resonance at 1 m, from the independent reference continuation.
fn reference_folds() -> (f64, f64) {
    let rows = read_records("folds_phi0_1.csv");
    (num(&rows[0][2]), num(&rows[0][3]))
}

/// A sweep leaves its branch only where the branch ends or before: the down sweep's jump
/// brackets the lower fold on every grid, the up sweep falls off the upper branch before
/// its fold, and closer to it as the frequency step shrinks.
#[test]
fn sweep_jumps_approach_the_exact_folds_as_the_grid_refines() {
    let (f_lo, f_hi) = reference_folds();
    let mut gaps = Vec::new();
    for n in [60, 240] {
        let fs = axis("f", "n", 0.3, 3.0, n, true).unwrap();
        let r = run_sweep(&CpuBackend::new(None), &sweep_spec(fs, 1.0, 0), &NoProgress).unwrap();
        assert_eq!(r.jumps.len(), 2, "{:?}", r.jumps);
        for j in &r.jumps {
            match j.direction {
                Direction::Down => {
                    assert!(j.f_to < f_lo && f_lo < j.f_from, "{j:?} vs {f_lo}");
                }
                Direction::Up => {
                    assert!(j.f_from < f_hi, "{j:?} vs {f_hi}");
                    gaps.push(f_hi - j.f_from);
                }
            }
        }
    }
    eprintln!("up sweep ends below the upper fold by {gaps:?} Hz (60 and 240 frequencies)");
    assert!(gaps[1] < gaps[0] / 3.0, "{gaps:?}");
}

#[test]
fn large_amplitude_has_a_hysteresis_window_with_two_attractors() {
    let fs = axis("f", "n", 0.3, 3.0, 40, true).unwrap();
    let r = run_sweep(
        &CpuBackend::new(None),
        &sweep_spec(fs.clone(), 1.0, 32),
        &NoProgress,
    )
    .unwrap();
    // One window at the body resonance, bending right (hardening).
    assert_eq!(r.windows.len(), 1, "{:?}", r.windows);
    let w = &r.windows[0];
    eprintln!(
        "hysteresis window at phi0 = 1 m: {:.4}..{:.4} Hz",
        w.f_lo, w.f_hi
    );
    assert!(w.f_lo > 0.55 && w.f_lo < 0.8, "{w:?}");
    assert!(w.f_hi > 0.95 && w.f_hi < 1.5, "{w:?}");
    // Each sweep leaves its branch once: up at the upper end, down at the lower end.
    assert_eq!(r.jumps.len(), 2, "{:?}", r.jumps);
    for j in &r.jumps {
        match j.direction {
            Direction::Up => {
                assert_eq!(j.f_from, w.f_hi);
                assert!(j.amp_x1_after < 0.1 * j.amp_x1_before);
            }
            Direction::Down => {
                assert_eq!(j.f_from, w.f_lo);
                assert!(j.amp_x1_after > 2.0 * j.amp_x1_before);
            }
        }
    }
    // Multistart: two coexisting period-1 attractors at every frequency of the window,
    // one below it and well above its fold (the upper branch outlives the
    // sweep window, which ends where the up sweep falls off it, up to about 1.7 Hz).
    for ((_, i), attractors) in &r.multistart {
        let f = fs[*i];
        let periodic: Vec<_> = attractors
            .iter()
            .filter(|a| a.kind == Kind::Periodic(1))
            .collect();
        assert_eq!(periodic.len(), attractors.len(), "f = {f}: {attractors:?}");
        let total: f64 = attractors.iter().map(|a| a.fraction).sum();
        assert!((total - 1.0).abs() < 1e-12);
        if (w.f_lo..=w.f_hi).contains(&f) {
            assert_eq!(periodic.len(), 2, "inside the window, f = {f}");
            // Lower and upper branch, labelled by amplitude.
            assert!(periodic[1].amplitudes[0] > 3.0 * periodic[0].amplitudes[0]);
        }
        // Two attractors only between the exact folds of the reference continuation.
        let (f_lo, f_hi) = reference_folds();
        if !(f_lo..=f_hi).contains(&f) {
            assert_eq!(periodic.len(), 1, "outside the exact window, f = {f}");
        }
    }

    // The map's multistability region contains the window.
    let map = MapSpec {
        vehicle: VehicleParams::default(),
        f: AxisSpec {
            min: 0.3,
            max: 3.0,
            n: 20,
            log: true,
        },
        y: AxisSpec {
            min: 1.0,
            max: 1.0,
            n: 1,
            log: true,
        },
        second: SecondAxis::Amplitude,
        ics: 32,
        ic_mode: IcMode::Random { seed: 7 },
        ic_box: IcBox::default(),
        mapper: AttractorMapper::default(),
        seeding: Seeding::None,
    };
    let cells = run_map(
        &CpuBackend::new(None),
        &map,
        0..map.cell_count(),
        &NoProgress,
    )
    .unwrap();
    let mut inside = 0;
    for c in &cells {
        if (w.f_lo..=w.f_hi).contains(&c.f) {
            inside += 1;
            assert!(
                c.attractor_count() >= 2,
                "map cell at {} Hz: {:?}",
                c.f,
                c.attractors
            );
        }
        if !(0.64..=2.2).contains(&c.f) {
            assert_eq!(c.attractor_count(), 1, "map cell at {} Hz", c.f);
        }
    }
    assert!(inside >= 4);
}

#[test]
fn parameter_axis_map_varies_the_vehicle() {
    // Softer tyres lower the wheel resonance: the x2 transmissibility at 8 Hz grows as
    // k_t falls toward the resonance.
    let map = MapSpec {
        vehicle: VehicleParams::default(),
        f: AxisSpec {
            min: 8.0,
            max: 8.0,
            n: 1,
            log: false,
        },
        y: AxisSpec {
            min: 20000.0,
            max: 50000.0,
            n: 3,
            log: false,
        },
        second: SecondAxis::Parameter {
            name: "k_t".into(),
            phi0: 0.01,
        },
        ics: 1,
        ic_mode: IcMode::Lattice,
        ic_box: IcBox::default(),
        mapper: AttractorMapper::default(),
        seeding: Seeding::None,
    };
    let cells = run_map(&CpuBackend::new(None), &map, 0..3, &NoProgress).unwrap();
    let t: Vec<f64> = cells.iter().map(|c| c.max_transmissibility(1)).collect();
    for (c, k_t) in cells.iter().zip([20000.0, 35000.0, 50000.0]) {
        assert_eq!(c.y, k_t);
        let v = VehicleParams {
            k_t,
            ..VehicleParams::default()
        };
        let lin = qcar::model::linear::frequency_response(&v, 8.0).x2.norm();
        let got = c.max_transmissibility(1);
        assert!(
            (got - lin).abs() <= 2e-3 * lin,
            "k_t = {k_t}: {got} vs linear {lin}"
        );
    }
    assert!(t[0] > t[2]);
}

fn basin_spec() -> BasinSpec {
    BasinSpec {
        vehicle: VehicleParams::default(),
        excitation: Excitation { phi0: 1.0, f: 0.8 },
        plane: Plane::X1V1,
        x_range: (-30.0, 30.0),
        y_range: (-150.0, 150.0),
        res: (36, 36),
        fixed: [0.0; 4],
        mapper: AttractorMapper::default(),
    }
}

#[test]
fn basin_inside_the_window_agrees_on_cpu_and_gpu() {
    let spec = basin_spec();
    let all = 0..spec.pixel_count();
    let cpu = run_basin(&CpuBackend::new(None), &spec, all.clone(), &NoProgress).unwrap();
    let basin = label_basin(&spec, cpu);
    let (labels, attractors) = (basin.labels, basin.attractors);
    assert!(attractors.len() >= 2, "{attractors:?}");
    let total: f64 = attractors.iter().map(|a| a.fraction).sum();
    assert!((total - 1.0).abs() < 1e-12);
    assert!(
        attractors
            .iter()
            .take(2)
            .all(|a| a.kind == Kind::Periodic(1))
    );
    assert!(attractors[0].amplitudes[0] < attractors[1].amplitudes[0]);
    eprintln!(
        "basin: {:?}",
        attractors
            .iter()
            .map(|a| (a.label, a.kind, a.fraction))
            .collect::<Vec<_>>()
    );
    for precision in [
        qcar::ensemble::Precision::F64,
        qcar::ensemble::Precision::F32,
    ] {
        let Some(gpu) = common::gpu_for(precision, GpuOptions::default()) else {
            continue;
        };
        let spec = BasinSpec {
            mapper: AttractorMapper {
                converge: ConvergeOptions {
                    precision,
                    ..spec.mapper.converge
                },
                ..spec.mapper
            },
            ..spec.clone()
        };
        let g = run_basin(&gpu, &spec, all.clone(), &NoProgress).unwrap();
        let gbasin = label_basin(&spec, g);
        let (glabels, gattractors) = (gbasin.labels, gbasin.attractors);
        assert_eq!(gattractors.len(), attractors.len(), "{precision:?}");
        let same = labels.iter().zip(&glabels).filter(|(a, b)| a == b).count();
        let share = same as f64 / labels.len() as f64;
        eprintln!(
            "basin labels CPU f64 vs GPU {precision:?}: {:.2} % equal",
            100.0 * share
        );
        assert!(share >= 0.99, "{precision:?}: {share}");
    }
}

fn features(kind: Kind, orbit: Vec<[f64; 4]>, amp: f64) -> Features {
    Features {
        kind,
        orbit,
        min: [-amp; 5],
        max: [amp; 5],
        contact_lost_fraction: 0.0,
    }
}

#[test]
fn attractors_match_whatever_point_of_the_orbit_a_member_ended_on() {
    let opts = MatchOptions::default();
    let orbit = vec![
        [1.0, 0.0, 0.5, 0.1],
        [0.0, 1.0, -0.5, 0.2],
        [-1.0, 0.0, 0.1, -0.3],
    ];
    let mut shifted = orbit.clone();
    shifted.rotate_left(1);
    let a = features(Kind::Periodic(3), orbit.clone(), 1.0);
    let b = features(Kind::Periodic(3), shifted, 1.0);
    assert!(same_attractor(&a, &b, &opts));
    // A different orbit of the same period is another attractor.
    let far = features(
        Kind::Periodic(3),
        orbit.iter().map(|p| p.map(|v| 2.0 * v)).collect(),
        2.0,
    );
    assert!(!same_attractor(&a, &far, &opts));
    // Periods must agree.
    let p1 = features(Kind::Periodic(1), vec![orbit[0]], 1.0);
    assert!(!same_attractor(&a, &p1, &opts));
    // Non-periodic attractors compare by amplitude.
    let q1 = features(Kind::NonPeriodic, vec![], 1.0);
    let q2 = features(Kind::NonPeriodic, vec![], 1.02);
    let q3 = features(Kind::NonPeriodic, vec![], 1.5);
    assert!(same_attractor(&q1, &q2, &opts));
    assert!(!same_attractor(&q1, &q3, &opts));
    // Labels are stable: sorted by kind, period, amplitude, whatever the order of members.
    let members = vec![
        q1.clone(),
        far.clone(),
        a.clone(),
        features(Kind::Diverged, vec![], f64::NAN),
        b,
        p1.clone(),
    ];
    let (labels, attractors) = cluster(&members, &opts);
    let kinds: Vec<Kind> = attractors.iter().map(|a| a.kind).collect();
    assert_eq!(
        kinds,
        [
            Kind::Periodic(1),
            Kind::Periodic(3),
            Kind::Periodic(3),
            Kind::NonPeriodic,
            Kind::Diverged
        ]
    );
    assert_eq!(labels, [3, 2, 1, 4, 1, 0]);
    let mut reversed = members.clone();
    reversed.reverse();
    let (_, again) = cluster(&reversed, &opts);
    assert_eq!(
        again.iter().map(|a| (a.kind, a.count)).collect::<Vec<_>>(),
        attractors
            .iter()
            .map(|a| (a.kind, a.count))
            .collect::<Vec<_>>()
    );
}

/// A seeded map (`Seeding::Orbits`, 2 random states per cell) has two periodic attractors
/// in every cell inside a hysteresis window: at 1 m the reference folds of
/// tests/data/folds_phi0_1.csv, at 0.7 and 0.85 m the folds a continuation locates. Outside
/// the windows one. Random states alone miss cells. Every periodic attractor's largest
/// multiplier is inside the unit circle (a stable orbit: the attractors the members reach
/// are stable, a property of the dynamics the tangents know nothing of).
#[test]
fn seeded_map_has_two_attractors_in_every_fold_window_cell() {
    use qcar::studies::continuation::{ContinuationSpec, EventKind, Parameter, continue_branch};
    let amplitudes = [0.7, 0.85, 1.0];
    let window = |phi0: f64| -> (f64, f64) {
        if phi0 == 1.0 {
            return reference_folds();
        }
        let branch = continue_branch(&ContinuationSpec {
            vehicle: VehicleParams::default(),
            parameter: Parameter::Frequency { phi0 },
            range: (0.3, 3.0),
            period: 1,
            start: None,
            steps_per_period: None,
            max_points: 5000,
            switch_at_period_doubling: false,
            ..Default::default()
        })
        .unwrap();
        let folds: Vec<f64> = branch
            .events
            .iter()
            .filter(|e| e.kind == EventKind::Fold)
            .map(|e| e.point.excitation.f)
            .collect();
        assert_eq!(folds.len(), 2, "phi0 = {phi0}: {folds:?}");
        (folds[0].min(folds[1]), folds[0].max(folds[1]))
    };
    let spec = |seeding: Seeding| MapSpec {
        vehicle: VehicleParams::default(),
        f: AxisSpec {
            min: 0.4,
            max: 2.6,
            n: 40,
            log: true,
        },
        y: AxisSpec {
            min: 0.7,
            max: 1.0,
            n: 3,
            log: false,
        },
        second: SecondAxis::Amplitude,
        ics: 2,
        ic_mode: IcMode::Random { seed: 1 },
        ic_box: IcBox::default(),
        mapper: AttractorMapper::default(),
        seeding,
    };
    let cpu = CpuBackend::new(None);
    let seeded = spec(Seeding::Orbits { margin: 2.0 });
    let cells = run_map(&cpu, &seeded, 0..seeded.cell_count(), &NoProgress).unwrap();
    let plain = spec(Seeding::None);
    let random_only = run_map(&cpu, &plain, 0..plain.cell_count(), &NoProgress).unwrap();
    let periodic = |c: &qcar::studies::map::Cell| {
        c.attractors
            .iter()
            .filter(|a| a.kind.period().is_some())
            .count()
    };
    let windows: Vec<(f64, f64)> = amplitudes.iter().map(|&a| window(a)).collect();
    let (mut inside, mut missed_by_random) = (0, 0);
    for (c, r) in cells.iter().zip(&random_only) {
        let row = amplitudes
            .iter()
            .position(|a| (a - c.phi0).abs() < 1e-9)
            .unwrap();
        let (phi0, (lo, hi)) = (amplitudes[row], windows[row]);
        if c.f > lo * 1.001 && c.f < hi * 0.999 {
            inside += 1;
            assert!(
                periodic(c) >= 2,
                "phi0 = {phi0}, f = {} inside [{lo}, {hi}]: {:?}",
                c.f,
                c.attractors
            );
            assert!(c.seeds >= 2);
            if periodic(r) < 2 {
                missed_by_random += 1;
            }
        } else if c.f < lo * 0.97 || c.f > hi * 1.03 {
            assert_eq!(periodic(c), 1, "phi0 = {phi0}, f = {}", c.f);
            assert_eq!(c.seeds, 0);
        }
        for a in c.attractors.iter().filter(|a| a.kind.period() == Some(1)) {
            let mu = a.max_abs_mu.unwrap();
            assert!(mu > 0.0 && mu < 1.0, "f = {}: |mu| = {mu}", c.f);
            assert_eq!(a.lyapunov_1_s, Some(mu.ln() * c.f));
            let total: usize = c.attractors.iter().map(|a| a.count).sum();
            assert_eq!(total, 2, "basin counts are over the random states only");
        }
    }
    eprintln!(
        "{inside} cells inside the windows; 2 random states alone miss {missed_by_random} of them"
    );
    assert!(inside >= 20);
    assert!(missed_by_random > 0);
}

/// Newton's jump shortens a slowly decaying transient (the body mode at 12 Hz forcing,
/// started 0.2 m off its orbit) without changing where it ends: the same period-1
/// attractor, amplitudes within the amplitude tolerance's reach, in fewer periods.
#[test]
fn newton_jumps_end_where_the_integrated_transient_ends() {
    let vehicle = VehicleParams::default();
    let mut ens = qcar::ensemble::Ensemble::new(vehicle);
    for (f, y0) in [
        (12.0, [0.2, 0.0, 0.0, 0.0]),
        (20.0, [-0.1, 0.5, 0.01, 0.0]),
        (3.0, [0.05, 0.0, 0.0, 0.0]),
    ] {
        ens.push(Excitation { phi0: 0.05, f }, y0);
    }
    let cpu = CpuBackend::new(Some(2));
    let with = ConvergeOptions::default();
    let without = ConvergeOptions {
        newton: false,
        ..with
    };
    let jumped = qcar::studies::converge(&cpu, &ens, &with, &NoProgress).unwrap();
    let integrated = qcar::studies::converge(&cpu, &ens, &without, &NoProgress).unwrap();
    let mut saved = 0;
    for (a, b) in jumped.iter().zip(&integrated) {
        assert_eq!(a.features.kind, Kind::Periodic(1));
        assert_eq!(b.features.kind, Kind::Periodic(1));
        for c in 0..qcar::model::N_OBSERVABLES {
            let amp = 0.5 * (b.features.max[c] - b.features.min[c]);
            for (x, y) in [
                (a.features.max[c], b.features.max[c]),
                (a.features.min[c], b.features.min[c]),
            ] {
                assert!((x - y).abs() <= 1e-5 * amp, "observable {c}: {x} vs {y}");
            }
        }
        assert!(a.periods <= b.periods, "{} > {}", a.periods, b.periods);
        saved += b.periods - a.periods;
    }
    // The 12 and 20 Hz members decay over many chunks without the jump.
    assert!(
        jumped[0].periods * 2 <= integrated[0].periods,
        "{} vs {}",
        jumped[0].periods,
        integrated[0].periods
    );
    assert!(saved > 0);
}

/// A map row's seeds next to a fold: at 0.674 Hz in the row at 1.11 m of the default map
/// the small-amplitude orbit is stable (|mu| 0.75) but the row's branch turns onto it in a
/// step that ends beyond 0.674 Hz; the step's stable end still seeds it, so both
/// coexisting orbits are seeds (each a stable orbit at the studies' resolution).
#[test]
fn a_rows_seeds_reach_across_a_fold() {
    use qcar::studies::orbit::{OrbitSpec, find_orbit};
    let vehicle = VehicleParams::default();
    let phi0 = 1.1100946155696227;
    let fs = axis("f", "nf", 0.3, 30.0, 200, true).unwrap();
    let seeds = qcar::studies::map::row_seeds(&vehicle, phi0, &fs).unwrap();
    let (orbits, _) = &seeds[35];
    assert!((fs[35] - 0.6743417500646177).abs() < 1e-12, "{}", fs[35]);
    let mut amplitudes: Vec<f64> = orbits
        .iter()
        .map(|y| {
            let orbit = find_orbit(&OrbitSpec {
                vehicle,
                excitation: Excitation { phi0, f: fs[35] },
                period: 1,
                y0: Some(*y),
                steps_per_period: None,
            })
            .unwrap();
            assert!(orbit.is_stable(), "{orbit:?}");
            orbit.amplitudes()[0]
        })
        .collect();
    amplitudes.sort_by(f64::total_cmp);
    assert_eq!(amplitudes.len(), 2, "{amplitudes:?}");
    assert!((amplitudes[0] - 3.30).abs() < 0.01, "{amplitudes:?}");
    assert!((amplitudes[1] - 9.89).abs() < 0.01, "{amplitudes:?}");
}
