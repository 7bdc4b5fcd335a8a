//! Where the vehicle is bistable, two ways through the library: the fold curves of the
//! body resonance and their cusp (continuation, exact), and a frequency x amplitude map
//! that counts coexisting attractors cell by cell (multistart, on the CPU engine). The
//! cells with two attractors should lie between the fold curves.
//!
//!     cargo run --release --example map_folds

use qcar::backend::{CpuBackend, NoProgress};
use qcar::model::VehicleParams;
use qcar::studies::folds::{FoldSpec, fold_curves};
use qcar::studies::map::{AxisSpec, MapSpec, SecondAxis, Seeding, run_map};
use qcar::studies::{AttractorMapper, IcBox, IcMode};

fn main() -> qcar::Result<()> {
    let vehicle = VehicleParams::default();
    let folds = fold_curves(&FoldSpec {
        vehicle,
        f_range: (0.3, 3.0),
        phi0_range: (0.05, 1.0),
        max_points: 2000,
    })?;
    for p in folds.curves.iter().flat_map(|c| &c.cusps) {
        let (f, phi0) = (p.excitation.f, p.excitation.phi0);
        println!("cusp: hysteresis from phi0 = {phi0:.4} m, at f = {f:.4} Hz");
    }
    let axis = |min, max, n, log| AxisSpec { min, max, n, log };
    let spec = MapSpec {
        vehicle,
        f: axis(0.5, 2.0, 16, true),
        y: axis(0.3, 1.0, 8, false),
        second: SecondAxis::Amplitude,
        ics: 4,
        ic_mode: IcMode::Random { seed: 1 },
        ic_box: IcBox::default(),
        mapper: AttractorMapper::default(),
        seeding: Seeding::Orbits { margin: 1.5 },
    };
    let cells = run_map(
        &CpuBackend::new(None),
        &spec,
        0..spec.cell_count(),
        &NoProgress,
    )?;
    // Attractors per cell, one row per amplitude from the top: 2 where two coexist.
    for iy in (0..spec.y.n).rev() {
        let row: String = (0..spec.f.n)
            .map(|ix| {
                let count = cells[iy * spec.f.n + ix].attractor_count();
                char::from_digit(count.min(9) as u32, 10).unwrap_or('?')
            })
            .collect();
        println!("phi0 = {:.2} m  {row}", cells[iy * spec.f.n].phi0);
    }
    Ok(())
}
