//! GPU adapters: enumeration, description and selection.

use crate::error::{QcarError, Result};

/// What `qcar devices` shows of one adapter.
#[derive(Debug, Clone, PartialEq)]
pub struct AdapterSummary {
    /// Position in the enumeration (what an adapter selector's index refers to).
    pub index: usize,
    /// Adapter name.
    pub name: String,
    /// Graphics API: Vulkan, Metal, Dx12, Gl.
    pub backend: String,
    /// Discrete, integrated, virtual, Cpu (software) or other.
    pub device_type: String,
    /// Driver name and version information.
    pub driver: String,
    /// Whether WGSL f64 (`SHADER_F64`) is available.
    pub shader_f64: bool,
    /// Largest storage-buffer binding, bytes.
    pub max_storage_buffer_binding_size: u64,
    /// Largest buffer, bytes.
    pub max_buffer_size: u64,
    /// Largest dispatch along one dimension, workgroups.
    pub max_compute_workgroups_per_dimension: u32,
    /// Largest workgroup, invocations.
    pub max_compute_invocations_per_workgroup: u32,
    /// Storage buffers one shader stage may bind.
    pub max_storage_buffers_per_shader_stage: u32,
}

/// A wgpu instance over `backends` (the `WGPU_BACKEND` variable, when set, wins).
pub fn instance(backends: wgpu::Backends) -> wgpu::Instance {
    let mut desc = wgpu::InstanceDescriptor::new_without_display_handle_from_env();
    desc.backends = wgpu::Backends::from_env().unwrap_or(backends);
    wgpu::Instance::new(desc)
}

/// All adapters the instance reaches, in enumeration order.
pub fn enumerate(instance: &wgpu::Instance) -> Vec<wgpu::Adapter> {
    pollster::block_on(instance.enumerate_adapters(wgpu::Backends::all()))
}

/// Adapters for running ensembles: Vulkan, Metal and DX12 ones; GL ones only where there
/// are none of those (probing GL through EGL is slow and noisy on headless machines).
pub fn enumerate_for_compute() -> Vec<wgpu::Adapter> {
    let primary = enumerate(&instance(wgpu::Backends::PRIMARY));
    if primary.is_empty() {
        enumerate(&instance(wgpu::Backends::SECONDARY))
    } else {
        primary
    }
}

/// Describes an adapter.
pub fn summarize(index: usize, adapter: &wgpu::Adapter) -> AdapterSummary {
    let info = adapter.get_info();
    let limits = adapter.limits();
    let driver = match (info.driver.is_empty(), info.driver_info.is_empty()) {
        (false, false) => format!("{} ({})", info.driver, info.driver_info),
        (false, true) => info.driver.clone(),
        (true, false) => info.driver_info.clone(),
        (true, true) => "unknown".to_string(),
    };
    AdapterSummary {
        index,
        name: info.name.clone(),
        backend: format!("{:?}", info.backend),
        device_type: format!("{:?}", info.device_type),
        driver,
        shader_f64: has_f64(adapter),
        max_storage_buffer_binding_size: limits.max_storage_buffer_binding_size,
        max_buffer_size: limits.max_buffer_size,
        max_compute_workgroups_per_dimension: limits.max_compute_workgroups_per_dimension,
        max_compute_invocations_per_workgroup: limits.max_compute_invocations_per_workgroup,
        max_storage_buffers_per_shader_stage: limits.max_storage_buffers_per_shader_stage,
    }
}

/// Whether `adapter` runs WGSL f64 (`SHADER_F64`).
pub fn has_f64(adapter: &wgpu::Adapter) -> bool {
    adapter.features().contains(wgpu::Features::SHADER_F64)
}

/// Every adapter, described.
pub fn list_adapters() -> Vec<AdapterSummary> {
    let inst = instance(wgpu::Backends::all());
    enumerate(&inst)
        .iter()
        .enumerate()
        .map(|(i, a)| summarize(i, a))
        .collect()
}

/// True for adapters that are real GPUs (discrete, integrated or virtual), not software
/// rasterisers.
pub fn is_hardware(info: &wgpu::AdapterInfo) -> bool {
    matches!(
        info.device_type,
        wgpu::DeviceType::DiscreteGpu
            | wgpu::DeviceType::IntegratedGpu
            | wgpu::DeviceType::VirtualGpu
    )
}

/// Preference of an adapter for automatic choice: hardware first (discrete, integrated,
/// virtual), then software; Vulkan, Metal and DX12 before GL. Lower is better.
fn rank(info: &wgpu::AdapterInfo) -> (u8, u8) {
    let kind = match info.device_type {
        wgpu::DeviceType::DiscreteGpu => 0,
        wgpu::DeviceType::IntegratedGpu => 1,
        wgpu::DeviceType::VirtualGpu => 2,
        wgpu::DeviceType::Cpu => 3,
        wgpu::DeviceType::Other => 4,
    };
    let api = match info.backend {
        wgpu::Backend::Vulkan | wgpu::Backend::Metal | wgpu::Backend::Dx12 => 0,
        _ => 1,
    };
    (kind, api)
}

/// Picks an adapter: `selector` is an index into the enumeration or a case-insensitive
/// part of the name; without one, the best ranked adapter (preferring those with f64
/// when `need_f64`). `None` when there is no adapter at all.
pub fn pick(
    adapters: Vec<wgpu::Adapter>,
    selector: Option<&str>,
    need_f64: bool,
) -> Result<Option<wgpu::Adapter>> {
    if let Some(sel) = selector {
        let names: Vec<String> = adapters
            .iter()
            .enumerate()
            .map(|(i, a)| format!("{i}: {}", a.get_info().name))
            .collect();
        let found = match sel.trim().parse::<usize>() {
            Ok(i) => adapters.into_iter().nth(i),
            Err(_) => {
                let needle = sel.to_lowercase();
                adapters
                    .into_iter()
                    .find(|a| a.get_info().name.to_lowercase().contains(&needle))
            }
        };
        return match found {
            Some(a) => Ok(Some(a)),
            None => Err(QcarError::invalid(
                "adapter",
                sel,
                if names.is_empty() {
                    "an adapter index or name, but no GPU adapter was found".to_string()
                } else {
                    format!("an index or part of a name among [{}]", names.join(", "))
                },
            )),
        };
    }
    let mut best: Option<(wgpu::Adapter, (u8, u8, u8))> = None;
    for a in adapters {
        let (kind, api) = rank(&a.get_info());
        let lacks_f64 = u8::from(need_f64 && !has_f64(&a));
        let key = (lacks_f64, kind, api);
        if best.as_ref().is_none_or(|(_, k)| key < *k) {
            best = Some((a, key));
        }
    }
    Ok(best.map(|(a, _)| a))
}
