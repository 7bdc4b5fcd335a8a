//! A transmission function through the library: the paper's vehicle swept up and down at
//! two ground amplitudes on the CPU engine, then the table the CSV writer would write,
//! printed with its units, and the jumps (hysteresis) it found.
//!
//!     cargo run --release --example sweep

use qcar::backend::{CpuBackend, NoProgress};
use qcar::ensemble::axis;
use qcar::model::VehicleParams;
use qcar::studies::sweep::{Direction, SweepSpec, run_sweep};
use qcar::studies::{AttractorMapper, IcBox, IcMode};

fn main() -> qcar::Result<()> {
    let spec = SweepSpec {
        vehicle: VehicleParams::default(),
        // 60 frequencies, log-spaced over the body resonance.
        frequencies: axis("f", "nf", 0.3, 3.0, 60, true)?,
        amplitudes: vec![0.05, 1.0],
        directions: vec![Direction::Up, Direction::Down],
        multistart: 0,
        ic_mode: IcMode::Random { seed: 1 },
        ic_box: IcBox::default(),
        mapper: AttractorMapper::default(),
    };
    let result = run_sweep(&CpuBackend::new(None), &spec, &NoProgress)?;
    let table = result.table();
    for column in table.columns() {
        let values = column.values.len();
        println!("{:>24} [{}]: {values} values", column.name, column.unit);
    }
    // The body's peak transmissibility per amplitude, on the up sweep.
    for &phi0 in &spec.amplitudes {
        let peak = result
            .points
            .iter()
            .filter(|p| p.phi0 == phi0 && p.direction == Some(Direction::Up))
            .map(|p| p.steady.features.amplitudes()[0] / p.phi0)
            .fold(0.0, f64::max);
        println!("phi0 = {phi0} m: peak amp(x1)/phi0 = {peak:.3}");
    }
    for j in &result.jumps {
        println!(
            "jump at phi0 = {} m, {} sweep: {:.4} -> {:.4} Hz",
            j.phi0,
            j.direction.label(),
            j.f_from,
            j.f_to
        );
    }
    Ok(())
}
