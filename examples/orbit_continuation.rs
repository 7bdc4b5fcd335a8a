//! One periodic orbit and its branch through the library: Newton's method for the
//! period-1 orbit of the paper's vehicle at 1 Hz and 1 m, its Floquet multipliers and
//! Liouville's check, then the branch continued in frequency through its folds.
//!
//!     cargo run --release --example orbit_continuation

use qcar::model::{Excitation, VehicleParams};
use qcar::studies::continuation::{ContinuationSpec, EventKind, continue_branch};
use qcar::studies::orbit::{OrbitSpec, find_orbit};

fn main() -> qcar::Result<()> {
    let orbit = find_orbit(&OrbitSpec {
        vehicle: VehicleParams::default(),
        excitation: Excitation { phi0: 1.0, f: 1.0 },
        period: 1,
        y0: None,
        steps_per_period: None,
    })?;
    println!("fixed point (x1, v1, x2, v2) = {:?}", orbit.fixed_point);
    for mu in &orbit.multipliers {
        println!(
            "multiplier {:+.6} {:+.6}i, |mu| = {:.6}",
            mu.re,
            mu.im,
            mu.norm()
        );
    }
    println!(
        "det DP = {:.6e}, Liouville's exp(-trace J T) = {:.6e}",
        orbit.det_monodromy, orbit.liouville
    );

    // The branch at 1 m from 0.3 to 3 Hz: through the two folds of the body resonance.
    let branch = continue_branch(&ContinuationSpec {
        range: (0.3, 3.0),
        ..ContinuationSpec::default()
    })?;
    let unstable = branch.points.iter().filter(|p| !p.is_stable()).count();
    println!(
        "{} points on the branch, {unstable} of them unstable",
        branch.points.len()
    );
    for e in branch.events.iter().filter(|e| e.kind == EventKind::Fold) {
        println!(
            "LP after point {}: f = {:.6} Hz, amp(x1) = {:.4} m",
            e.after_point,
            e.point.excitation.f,
            e.point.amplitudes()[0]
        );
    }
    Ok(())
}
