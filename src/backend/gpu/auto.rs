//! `auto` on a GPU adapter: the GPU when the user named it or a calibration run finds it
//! faster than the CPU, else the CPU (here, so that wgpu's types stay inside the GPU
//! engine).

use super::GpuBackend;
use crate::backend::{Backend, CpuBackend, GpuOptions, Reason, Selected, calibrate};
use crate::ensemble::Precision;
use crate::error::Result;

/// `Auto` given the adapter `a` that can run the precision: the GPU if the user named it
/// (`named`) or a calibration run finds it faster than the CPU; a software adapter is
/// left without a device opened on it.
pub(crate) fn auto_on(
    a: wgpu::Adapter,
    named: bool,
    precision: Precision,
    cpu_threads: Option<usize>,
    gpu_options: GpuOptions,
) -> Result<Selected> {
    let selected = |backend: Box<dyn Backend>, reason| Ok(Selected { backend, reason });
    let info = a.get_info();
    if named {
        // An adapter named by the user is taken as it is, software or not.
        let g = GpuBackend::from_adapter(a, gpu_options)?;
        return selected(Box::new(g), Reason::NamedAdapter);
    }
    let c = CpuBackend::new(cpu_threads);
    if !super::adapters::is_hardware(&info) {
        return selected(Box::new(c), Reason::SoftwareAdapter { adapter: info.name });
    }
    // A hardware GPU is usually far faster, but an integrated one need not beat a
    // many-core CPU: a short calibration run on both decides. A GPU that fails it (device
    // lost, watchdog) leaves the work to the CPU.
    let g = GpuBackend::from_adapter(a, gpu_options)?;
    match calibrate::fastest(&[&g, &c], precision) {
        Ok((best, rates)) => {
            let reason = Reason::Calibrated {
                members: calibrate::CALIBRATION_MEMBERS,
                gpu_rate: rates[0],
                cpu_rate: rates[1],
            };
            if best == 0 {
                selected(Box::new(g), reason)
            } else {
                selected(Box::new(c), reason)
            }
        }
        Err(e) => selected(
            Box::new(c),
            Reason::CalibrationFailed {
                error: e.to_string(),
            },
        ),
    }
}
