//! The GPU backend's tuning knobs, in every build (a build without the `gpu` feature
//! takes them and has no GPU to give them to).

/// Tuning and test knobs of the GPU backend.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GpuOptions {
    /// Periods per dispatch; `None` sizes dispatches to about `dispatch_member_steps`.
    pub chunk_periods: Option<u32>,
    /// Target member-steps per dispatch when `chunk_periods` is `None`. The default,
    /// 2^29, is 5 ms on a GPU that does 1e11 member-steps/s and 0.5 s at 1e9 (well inside
    /// desktop watchdogs); fewer, longer dispatches measured 5 % faster on lavapipe than
    /// 2^27.
    pub dispatch_member_steps: u64,
    /// Cap on the bytes of any one storage binding, below the adapter's own limit
    /// (to test batching).
    pub max_binding_bytes: Option<u64>,
    /// Invocations per workgroup.
    pub workgroup_size: u32,
    /// Device memory budget of one batch, bytes (members, state, ring, read-back).
    pub max_batch_bytes: u64,
    /// Most RK4 steps one invocation takes in one dispatch. Drivers bound loop
    /// iterations (lavapipe's gallivm stops a loop after 65535 iterations) and desktop
    /// drivers reset long dispatches; a period longer than this is split over dispatches.
    pub max_steps_per_dispatch: u32,
}

impl Default for GpuOptions {
    fn default() -> Self {
        GpuOptions {
            chunk_periods: None,
            dispatch_member_steps: 1 << 29,
            max_binding_bytes: None,
            workgroup_size: 64,
            max_batch_bytes: 768 << 20,
            max_steps_per_dispatch: 1 << 15,
        }
    }
}
