//! `qcar devices`: every GPU adapter wgpu reaches.

use clap::Args;

use super::Console;
use crate::backend::gpu::list_adapters;
use crate::error::Result;

/// Arguments of `qcar devices`.
#[derive(Debug, Args)]
pub struct DevicesArgs {}

fn mib(bytes: u64) -> String {
    format!("{} MiB", bytes >> 20)
}

/// Prints the adapters.
pub fn devices(_args: &DevicesArgs, out: &Console) -> Result<()> {
    let adapters = list_adapters();
    if adapters.is_empty() {
        out.say("no GPU adapter found; ensembles run on the CPU backend");
        return Ok(());
    }
    for a in adapters {
        out.say(format!("[{}] {}", a.index, a.name));
        out.say(format!(
            "    backend: {}, device type: {}",
            a.backend, a.device_type
        ));
        out.say(format!("    driver: {}", a.driver));
        out.say(format!(
            "    f64 (SHADER_F64): {}",
            if a.shader_f64 { "yes" } else { "no" }
        ));
        out.say(format!(
            "    limits: storage binding {}, buffer {}, {} workgroups per dimension, {} invocations per workgroup, {} storage buffers per stage",
            mib(a.max_storage_buffer_binding_size),
            mib(a.max_buffer_size),
            a.max_compute_workgroups_per_dimension,
            a.max_compute_invocations_per_workgroup,
            a.max_storage_buffers_per_shader_stage
        ));
    }
    Ok(())
}
