//! Ride comfort and road holding through the library: the paper's vehicle on an ISO 8608
//! class C road at 50, 80 and 110 km/h, eight realisations each, on the CPU engine; the
//! summary table's ISO 2631-1 weighted acceleration and dynamic load coefficient per speed.
//!
//!     cargo run --release --example road

use qcar::backend::{CpuBackend, NoProgress};
use qcar::ensemble::Precision;
use qcar::model::comfort::COMFORT_BANDS;
use qcar::studies::road::{RoadSpec, prepare_road, run_road};
use qcar::studies::table::ColumnValues;

fn main() -> qcar::Result<()> {
    let spec = RoadSpec {
        speeds: [50.0, 80.0, 110.0].map(|kmh| kmh / 3.6).to_vec(),
        ..RoadSpec::default()
    };
    let prepared = prepare_road(&spec, Precision::F64)?;
    let result = run_road(&spec, &prepared, &CpuBackend::new(None), &NoProgress)?;
    let summary = result.summary_table();
    let column = |name: &str| match summary.column(name).map(|c| &c.values) {
        Some(ColumnValues::Float(v)) => v.clone(),
        Some(ColumnValues::OptionalFloat(v)) => v.iter().map(|x| x.unwrap_or(f64::NAN)).collect(),
        _ => Vec::new(),
    };
    let (speed, a_w, low, high, dlc) = (
        column("speed_m_s"),
        column("a_w_m_s2_mean"),
        column("a_w_m_s2_ci95_low"),
        column("a_w_m_s2_ci95_high"),
        column("dlc_mean"),
    );
    for k in 0..speed.len() {
        // ISO 2631-1's guide: the last band whose lower edge the mean reaches.
        let comfort = COMFORT_BANDS
            .iter()
            .rev()
            .find(|b| a_w[k] >= b.0)
            .map_or("", |b| b.2);
        println!(
            "{:>4.0} km/h: a_w = {:.3} m/s^2 (95 %: {:.3}-{:.3}, {comfort}), dlc = {:.3}",
            speed[k] * 3.6,
            a_w[k],
            low[k],
            high[k],
            dlc[k]
        );
    }
    Ok(())
}
