//! Measuring backends: the benchmark workload (the one of the C peer in shared/peers),
//! timed runs, and the short calibration run by which `auto` chooses between a hardware
//! GPU and the CPU backend.

use std::time::Instant;

use super::{Backend, NoProgress};
use crate::ensemble::road::{ROAD_COLUMN_MULTIPLE, RoadGroup, RoadPlan};
use crate::ensemble::{Ensemble, Precision, RunConfig, Spare, StepRule};
use crate::error::Result;
use crate::integrate::road::RoadGrid;
use crate::model::road::{DEFAULT_SPACING, N_MAX, N_MIN, Realisation, RoadColumns, RoadTable};
use crate::model::{Excitation, VehicleParams};

/// The benchmark workload: `members` members from rest, forced with `amplitude` (m) at
/// frequencies spread evenly over 0.5..20 Hz, case-study vehicle.
pub fn workload(members: usize, amplitude: f64) -> Ensemble {
    let mut e = Ensemble::new(VehicleParams::default());
    for i in 0..members {
        let s = if members > 1 {
            i as f64 / (members - 1) as f64
        } else {
            0.0
        };
        e.push(
            Excitation {
                phi0: amplitude,
                f: 0.5 + 19.5 * s,
            },
            [0.0; 4],
        );
    }
    e
}

/// Median wall time (s) of `repeat` runs of `backend` on the workload of `members`
/// members, after one untimed warm-up run that compiles kernels and touches memory.
/// Each run's result storage is kept for the next ([`Spare`]), as a study that runs
/// chunk after chunk keeps it.
pub fn measure(
    backend: &dyn Backend,
    members: usize,
    config: &RunConfig,
    repeat: usize,
) -> Result<f64> {
    let ens = workload(members, 0.05);
    let warm = workload(members.min(1024), 0.05);
    backend.run(&warm, config, &NoProgress)?;
    let mut times = Vec::with_capacity(repeat);
    let mut spare = Spare::default();
    for _ in 0..repeat.max(1) {
        let t = Instant::now();
        let r = backend.run_reusing(&ens, config, &NoProgress, &mut spare)?;
        times.push(t.elapsed().as_secs_f64());
        spare.keep(std::hint::black_box(r));
    }
    times.sort_by(f64::total_cmp);
    Ok(times[times.len() / 2])
}

/// Roads of the road benchmark: its members are these roads at `members / roads` speeds.
pub const BENCH_ROADS: usize = 256;

/// The road benchmark workload: `members` members of `steps` RK4 steps each, the case
/// study on class C roads (64 harmonics; the kernel's cost does not depend on them) at
/// speeds spread over 10..30 m/s, every step recorded.
pub fn road_workload(members: usize, steps: u64, precision: Precision) -> Result<RoadPlan> {
    let roads = members.clamp(1, BENCH_ROADS);
    let speeds = members.div_ceil(roads);
    let max_step = 1e-3;
    let groups: Vec<RoadGroup> = (0..speeds)
        .map(|s| {
            let speed = 10.0 + 20.0 * s as f64 / speeds.max(2).saturating_sub(1) as f64;
            Ok(RoadGroup {
                grid: RoadGrid::new(speed, DEFAULT_SPACING, max_step)?,
                transient_steps: 0,
                record_steps: steps.max(1),
            })
        })
        .collect::<Result<_>>()?;
    let samples = groups
        .iter()
        .map(|g| g.grid.samples_read(0, g.total_steps()))
        .max()
        .unwrap_or(2);
    let length = samples as f64 * DEFAULT_SPACING;
    let tables = (0..roads as u64)
        .map(|r| {
            let road = Realisation::new(256e-6, N_MIN, N_MAX, 64, 1, r)?;
            RoadTable::from_realisation(&road, length, DEFAULT_SPACING)
        })
        .collect::<Result<Vec<_>>>()?;
    let columns = RoadColumns::new(&tables, samples, ROAD_COLUMN_MULTIPLE)?;
    let mut plan = RoadPlan::new(&VehicleParams::default(), columns, groups, precision)?;
    plan.members.truncate(members);
    Ok(plan)
}

/// Median wall time (s) of `repeat` runs of `backend` on `plan`, after one untimed
/// warm-up run.
pub fn measure_road(backend: &dyn Backend, plan: &RoadPlan, repeat: usize) -> Result<f64> {
    let mut warm = plan.clone();
    warm.members.truncate(64);
    backend.run_road(&warm, &NoProgress)?;
    let mut times = Vec::with_capacity(repeat);
    for _ in 0..repeat.max(1) {
        let t = Instant::now();
        let r = backend.run_road(plan, &NoProgress)?;
        times.push(t.elapsed().as_secs_f64());
        std::hint::black_box(r);
    }
    times.sort_by(f64::total_cmp);
    Ok(times[times.len() / 2])
}

/// Members of the calibration run.
pub const CALIBRATION_MEMBERS: usize = 32768;
/// Its steps per period and periods (the last one recorded): about 1.7e7 member-steps,
/// some 20 ms on a 2-core CPU and less on a GPU.
const CALIBRATION_STEPS: u32 = 256;
const CALIBRATION_PERIODS: u64 = 2;

/// Member-steps per second of `backend` on the calibration run, in `precision`.
pub fn calibration_rate(backend: &dyn Backend, precision: Precision) -> Result<f64> {
    let config = RunConfig {
        steps: StepRule::Fixed(CALIBRATION_STEPS),
        transient_periods: CALIBRATION_PERIODS - 1,
        record_periods: 1,
        strobe_keep: 2,
        precision,
        tangents: Default::default(),
    };
    let seconds = measure(backend, CALIBRATION_MEMBERS, &config, 1)?;
    let work = CALIBRATION_MEMBERS as f64 * CALIBRATION_STEPS as f64 * CALIBRATION_PERIODS as f64;
    Ok(work / seconds.max(1e-9))
}

/// The fastest of `candidates` on the calibration run: its index, and every rate
/// (member-steps/s) in the order given.
pub fn fastest(candidates: &[&dyn Backend], precision: Precision) -> Result<(usize, Vec<f64>)> {
    let rates = candidates
        .iter()
        .map(|b| calibration_rate(*b, precision))
        .collect::<Result<Vec<f64>>>()?;
    let best = rates
        .iter()
        .enumerate()
        .max_by(|a, b| a.1.total_cmp(b.1))
        .map_or(0, |(i, _)| i);
    Ok((best, rates))
}
