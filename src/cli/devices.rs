//! `qcar devices`: every GPU adapter wgpu reaches.

use clap::Args;

use crate::backend::gpu::list_adapters;
use crate::error::Result;

/// Arguments of `qcar devices`.
#[derive(Debug, Args)]
pub struct DevicesArgs {}

fn mib(bytes: u64) -> String {
    format!("{} MiB", bytes >> 20)
}

/// Prints the adapters.
pub fn devices(_args: &DevicesArgs) -> Result<()> {
    let adapters = list_adapters();
    if adapters.is_empty() {
        println!("no GPU adapter found; ensembles run on the CPU backend");
        return Ok(());
    }
    for a in adapters {
        println!("[{}] {}", a.index, a.name);
        println!("    backend: {}, device type: {}", a.backend, a.device_type);
        println!("    driver: {}", a.driver);
        println!(
            "    f64 (SHADER_F64): {}",
            if a.shader_f64 { "yes" } else { "no" }
        );
        println!(
            "    limits: storage binding {}, buffer {}, {} workgroups per dimension, {} invocations per workgroup, {} storage buffers per stage",
            mib(a.max_storage_buffer_binding_size),
            mib(a.max_buffer_size),
            a.max_compute_workgroups_per_dimension,
            a.max_compute_invocations_per_workgroup,
            a.max_storage_buffers_per_shader_stage
        );
    }
    Ok(())
}
