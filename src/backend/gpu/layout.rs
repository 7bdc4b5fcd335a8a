//! The Rust mirror of `shaders/ensemble.wgsl`'s bindings: which buffer sits at which
//! binding, the strides of its records, the uniform block of a dispatch, and how a plan's
//! constants are packed into those records and results read back out of them. A unit
//! test parses the shader with naga and checks it against this module, so the two cannot
//! drift apart.
//!
//! Device memory per member, `r` bytes per real (4 or 8) and `K` stroboscopic slots:
//! `(5 + 24 + 4K) r + 28` bytes in the bindings (member constants, state with running
//! extremes, stroboscopic ring, indices and status with the contact-loss count) and a
//! read-back copy of the outputs `(24 + 4K) r + 16`, `(53 + 8K) r + 44` in all; plus
//! `4 (N + 1) r` per distinct step count `N` for the forcing tables and `12 r` per
//! vehicle. A run that carries tangents adds `22 r` in the tangent binding and `22 r` in
//! the read-back copy: `(97 + 8K) r + 44`.

use crate::ensemble::{KernelMember, Precision, VehicleConstants};
use crate::integrate::{ForcingTable, MemberStatus};
use crate::model::{Matrix, N_OBSERVABLES, State};

/// The ensemble kernel's source, f32 as written: the vehicle (its constants, its forces
/// and the precision line) and the kernel.
pub const KERNEL_SOURCE: &str = concat!(
    include_str!("../../../shaders/vehicle.wgsl"),
    include_str!("../../../shaders/ensemble.wgsl")
);

/// The road kernel's source, f32 as written: the same vehicle and the road kernel.
pub const ROAD_KERNEL_SOURCE: &str = concat!(
    include_str!("../../../shaders/vehicle.wgsl"),
    include_str!("../../../shaders/road.wgsl")
);

/// The one line of [`KERNEL_SOURCE`] (and [`ROAD_KERNEL_SOURCE`]) that selects the
/// precision.
pub const PRECISION_LINE_F32: &str = "alias real = f32;";

/// `source` for `precision`: its precision line substituted.
pub fn with_precision(source: &str, precision: Precision) -> String {
    match precision {
        Precision::F32 => source.to_string(),
        Precision::F64 => source.replacen(PRECISION_LINE_F32, "alias real = f64;", 1),
    }
}

/// The ensemble kernel for `precision`.
pub fn kernel_source(precision: Precision) -> String {
    with_precision(KERNEL_SOURCE, precision)
}

/// Reals per vehicle record: -m/M, m, ks/m, bs/m, es/m, kt/m, bt/m, et/m, the runaway
/// limit on |x| (m), the limit on |v| (the largest finite real), W/m (m/s^2) and the
/// clamp on the tyre force over m (W/m with unilateral contact, else the largest real).
pub const VEHICLE_STRIDE: usize = 12;
/// Reals per member record: -phi0 (m), -phi0 w (m/s), h, h/2, h/6 (s).
pub const MEMBER_REAL_STRIDE: usize = 5;
/// u32 per member record: vehicle index, steps per period, offset of its forcing table.
pub const MEMBER_U32_STRIDE: usize = 3;
/// Reals per member state: y (4), min (5), max (5), previous sample (5), the one before (5).
pub const STATE_STRIDE: usize = 4 + 4 * N_OBSERVABLES;
/// u32 per member status: 0 running or 1 diverged, the period of the divergence, and
/// the low and high words of the recorded samples with `F_t > W`.
pub const STATUS_STRIDE: usize = 4;
/// Reals per forcing-table entry: sin and cos at the start and the middle of a step.
pub const TABLE_ENTRY_REALS: usize = 4;
/// Reals per member of the tangent binding: the monodromy's columns (16, column `q` at
/// `4q`), the Lyapunov vector (4), the mantissa and the exponent (bits) of its growth.
pub const TANGENT_STRIDE: usize = 22;
/// Offset of the Lyapunov vector in a tangent record.
pub const TANGENT_LYAPUNOV: usize = 16;

/// What one element of a binding is.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Element {
    /// The uniform block [`DispatchParams`].
    Dispatch,
    /// A real of the run's precision.
    Real,
    /// A `vec4` of reals.
    Vec4Real,
    /// A `u32`.
    U32,
}

/// One binding of group 0.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Binding {
    /// Binding index.
    pub index: u32,
    /// The shader's name for it.
    pub name: &'static str,
    /// Element type.
    pub element: Element,
    /// Written by the kernel (and read back).
    pub writable: bool,
}

/// Index of each binding, as the host fills them.
pub mod binding {
    /// The uniform block.
    pub const DISPATCH: usize = 0;
    /// Vehicle records.
    pub const VEHICLES: usize = 1;
    /// Member records, reals.
    pub const MEMBER_REAL: usize = 2;
    /// Member records, u32.
    pub const MEMBER_U32: usize = 3;
    /// Forcing tables.
    pub const TABLE: usize = 4;
    /// Member states.
    pub const STATE: usize = 5;
    /// Stroboscopic rings.
    pub const STROBE: usize = 6;
    /// Member status.
    pub const STATUS: usize = 7;
    pub const TANGENT: usize = 8;
}

/// Every binding of the kernel, in index order.
pub const BINDINGS: [Binding; 9] = [
    Binding {
        index: 0,
        name: "cfg",
        element: Element::Dispatch,
        writable: false,
    },
    Binding {
        index: 1,
        name: "vehicles",
        element: Element::Real,
        writable: false,
    },
    Binding {
        index: 2,
        name: "member_real",
        element: Element::Real,
        writable: false,
    },
    Binding {
        index: 3,
        name: "member_u32",
        element: Element::U32,
        writable: false,
    },
    Binding {
        index: 4,
        name: "table",
        element: Element::Vec4Real,
        writable: false,
    },
    Binding {
        index: 5,
        name: "state",
        element: Element::Real,
        writable: true,
    },
    Binding {
        index: 6,
        name: "strobe",
        element: Element::Real,
        writable: true,
    },
    Binding {
        index: 7,
        name: "status",
        element: Element::U32,
        writable: true,
    },
    Binding {
        index: 8,
        name: "tangent",
        element: Element::Real,
        writable: true,
    },
];

/// Uniform block of one dispatch (`struct Dispatch` in the shader).
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Eq, bytemuck::Pod, bytemuck::Zeroable)]
pub struct DispatchParams {
    /// Members in the batch.
    pub member_count: u32,
    /// Global index of the first period this dispatch integrates.
    pub first_period: u32,
    /// Periods it integrates.
    pub periods: u32,
    /// First period of the recorded window.
    pub record_start: u32,
    /// Stroboscopic slots per member.
    pub strobe_slots: u32,
    /// Which part of a period split over several dispatches this one integrates.
    pub split_index: u32,
    /// Into how many parts each period is split.
    pub split_count: u32,
    /// The first period of the monodromy's span (the last `K` of the run).
    pub monodromy_start: u32,
}

/// Bytes of each binding of a batch.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct BatchBytes {
    /// Per binding, in [`BINDINGS`] order.
    pub bindings: [u64; 9],
    /// The read-back copy of state, strobe, status and (when carried) tangents.
    pub read_back: u64,
}

impl BatchBytes {
    /// Sizes for `members` members with `slots` stroboscopic slots, `table_entries`
    /// forcing-table entries and `vehicles` vehicles, carrying tangents or not.
    pub fn new(
        members: usize,
        slots: usize,
        table_entries: usize,
        vehicles: usize,
        precision: Precision,
        tangents: bool,
    ) -> Self {
        let (m, r) = (members as u64, precision.bytes());
        let bindings = [
            std::mem::size_of::<DispatchParams>() as u64,
            vehicles as u64 * VEHICLE_STRIDE as u64 * r,
            m * MEMBER_REAL_STRIDE as u64 * r,
            m * MEMBER_U32_STRIDE as u64 * 4,
            table_entries as u64 * TABLE_ENTRY_REALS as u64 * r,
            m * STATE_STRIDE as u64 * r,
            m * slots as u64 * 4 * r,
            m * STATUS_STRIDE as u64 * 4,
            if tangents {
                m * TANGENT_STRIDE as u64 * r
            } else {
                0
            },
        ];
        let read_back = bindings[binding::STATE]
            + bindings[binding::STROBE]
            + bindings[binding::STATUS]
            + bindings[binding::TANGENT];
        BatchBytes {
            bindings,
            read_back,
        }
    }

    /// Everything on the device.
    pub fn total(&self) -> u64 {
        self.bindings.iter().sum::<u64>() + self.read_back
    }
}

/// Device bytes per member with `slots` stroboscopic slots: `(53 + 8K) r + 44`, with
/// tangents `(97 + 8K) r + 44` (see the module documentation).
pub fn member_device_bytes(slots: usize, precision: Precision, tangents: bool) -> u64 {
    let r = precision.bytes();
    let tangent = if tangents { 44 } else { 0 };
    (53 + tangent + 8 * slots as u64) * r + 44
}

/// Bytes of the widest per-member record of any binding (what one member needs in one
/// binding at least).
pub fn widest_member_record(slots: usize, precision: Precision) -> u64 {
    let r = precision.bytes();
    [
        MEMBER_REAL_STRIDE as u64 * r,
        MEMBER_U32_STRIDE as u64 * 4,
        STATE_STRIDE as u64 * r,
        4 * slots as u64 * r,
        STATUS_STRIDE as u64 * 4,
        TANGENT_STRIDE as u64 * r,
    ]
    .into_iter()
    .max()
    .unwrap_or(1)
}

/// Entries of the forcing table of `n` steps per period in the kernel's layout: `n + 1`.
pub fn table_entries(n: u32) -> usize {
    n as usize + 1
}

/// The kernel's forcing table of one step count, appended to `out`: entry `i` holds sin
/// and cos of `pi j/N` at `j = 2i` (the start of step `i`) and `j = 2i + 1` (its middle),
/// indices mod `2N`, for `i = 0..=N`.
pub fn push_table(table: &ForcingTable, out: &mut Vec<f64>) {
    let n = table.steps_per_period() as usize;
    for i in 0..=n {
        let (s0, c0) = table.at(2 * i);
        let (sm, cm) = table.at(2 * i + 1);
        out.extend_from_slice(&[s0, c0, sm, cm]);
    }
}

/// A vehicle record; `largest` is the largest finite real of the precision (the limit on
/// |v|).
pub fn vehicle_record(v: &VehicleConstants, largest: f64) -> [f64; VEHICLE_STRIDE] {
    let c = &v.kernel;
    [
        c.body_ratio,
        c.m_wheel,
        c.k_s,
        c.b_s,
        c.e_s,
        c.k_t,
        c.b_t,
        c.e_t,
        v.runaway_limit,
        largest,
        c.wheel_load,
        v.tyre_clamp(largest),
    ]
}

/// A member's record of reals: ground terms negated, so each is one multiply-add.
pub fn member_reals(m: &KernelMember) -> [f64; MEMBER_REAL_STRIDE] {
    [m.neg_phi0, m.neg_phid_amp, m.h, m.hh, m.h6]
}

/// A member's record of u32.
pub fn member_u32(vehicle: usize, steps_per_period: u32, table_offset: u32) -> [u32; 3] {
    [vehicle as u32, steps_per_period, table_offset]
}

/// A member's initial state record: `y0`, extremes at +-`largest`, samples zero.
pub fn initial_state(y0: &State, largest: f64) -> [f64; STATE_STRIDE] {
    let mut values = [0.0; STATE_STRIDE];
    values[..4].copy_from_slice(y0);
    values[4..4 + N_OBSERVABLES].fill(largest);
    values[4 + N_OBSERVABLES..4 + 2 * N_OBSERVABLES].fill(-largest);
    values
}

/// Writes `values` as reals of `precision` (little-endian) to the start of `dst`.
pub fn put_reals(dst: &mut [u8], values: &[f64], precision: Precision) {
    match precision {
        Precision::F32 => {
            for (d, v) in dst.chunks_exact_mut(4).zip(values) {
                d.copy_from_slice(&(*v as f32).to_le_bytes());
            }
        }
        Precision::F64 => {
            for (d, v) in dst.chunks_exact_mut(8).zip(values) {
                d.copy_from_slice(&v.to_le_bytes());
            }
        }
    }
}

/// Writes `values` as little-endian u32 to the start of `dst`.
pub fn put_u32(dst: &mut [u8], values: &[u32]) {
    for (d, v) in dst.chunks_exact_mut(4).zip(values) {
        d.copy_from_slice(&v.to_le_bytes());
    }
}

/// Real `i` of `bytes` (little-endian reals of `precision`), as f64.
pub fn real_at(bytes: &[u8], i: usize, precision: Precision) -> f64 {
    match precision {
        Precision::F32 => {
            let c = &bytes[4 * i..4 * i + 4];
            f32::from_le_bytes([c[0], c[1], c[2], c[3]]) as f64
        }
        Precision::F64 => {
            let c = &bytes[8 * i..8 * i + 8];
            f64::from_le_bytes([c[0], c[1], c[2], c[3], c[4], c[5], c[6], c[7]])
        }
    }
}

/// `u32` number `i` of `bytes`.
pub fn u32_at(bytes: &[u8], i: usize) -> u32 {
    let c = &bytes[4 * i..4 * i + 4];
    u32::from_le_bytes([c[0], c[1], c[2], c[3]])
}

/// The tangent record a member starts with: the Lyapunov vector at
/// [`LYAPUNOV_START`](crate::ensemble::LYAPUNOV_START), growth `1 * 2^0` (the monodromy's
/// columns are set to the identity by the kernel at the start of the last period).
pub fn initial_tangents() -> [f64; TANGENT_STRIDE] {
    let mut values = [0.0; TANGENT_STRIDE];
    values[TANGENT_LYAPUNOV..TANGENT_LYAPUNOV + 4]
        .copy_from_slice(&crate::ensemble::LYAPUNOV_START);
    values[TANGENT_LYAPUNOV + 4] = 1.0;
    values
}

/// What the kernel left of member `b`'s tangents: the monodromy (row-major) and the
/// natural logarithm of the Lyapunov vector's growth, `ln g + E ln 2` (in f64).
pub fn read_tangents(tangent: &[u8], b: usize, precision: Precision) -> (Matrix, f64) {
    let t = |k: usize| real_at(tangent, b * TANGENT_STRIDE + k, precision);
    let monodromy = std::array::from_fn(|r| std::array::from_fn(|q| t(4 * q + r)));
    let (g, e) = (t(TANGENT_LYAPUNOV + 4), t(TANGENT_LYAPUNOV + 5));
    let log_growth = if g.is_finite() && g > 0.0 && e.is_finite() {
        g.ln() + e * std::f64::consts::LN_2
    } else {
        f64::NAN
    };
    (monodromy, log_growth)
}

/// What the kernel left of member `b` of a batch: final state, minima, maxima, status
/// and the samples with `F_t > W`, from the read-back state and status bindings.
pub fn read_member(
    state: &[u8],
    status: &[u8],
    b: usize,
    precision: Precision,
) -> (
    State,
    [f64; N_OBSERVABLES],
    [f64; N_OBSERVABLES],
    MemberStatus,
    u64,
) {
    let s = |k: usize| real_at(state, b * STATE_STRIDE + k, precision);
    let member_status = if u32_at(status, STATUS_STRIDE * b) == 0 {
        MemberStatus::Ok
    } else {
        MemberStatus::Diverged {
            period: u32_at(status, STATUS_STRIDE * b + 1) as u64,
        }
    };
    (
        [s(0), s(1), s(2), s(3)],
        std::array::from_fn(|c| s(4 + c)),
        std::array::from_fn(|c| s(4 + N_OBSERVABLES + c)),
        member_status,
        u64::from(u32_at(status, STATUS_STRIDE * b + 2))
            | u64::from(u32_at(status, STATUS_STRIDE * b + 3)) << 32,
    )
}

#[cfg(test)]
pub(super) mod tests {
    use super::*;
    use naga::{AddressSpace, Expression, Literal, StorageAccess, TypeInner};

    /// `source` (f32 as written) in `precision`, parsed and validated by naga: the whole
    /// kernel validates in both precisions, without any adapter.
    pub(in crate::backend::gpu) fn parsed(source: &str, precision: Precision) -> naga::Module {
        let source = with_precision(source, precision);
        let module = naga::front::wgsl::parse_str(&source)
            .unwrap_or_else(|e| panic!("{}", e.emit_to_string(&source)));
        naga::valid::Validator::new(
            naga::valid::ValidationFlags::all(),
            naga::valid::Capabilities::all(),
        )
        .validate(&module)
        .unwrap_or_else(|e| panic!("{precision:?}: {}", e.emit_to_string(&source)));
        module
    }

    fn module(precision: Precision) -> naga::Module {
        parsed(KERNEL_SOURCE, precision)
    }

    /// The value of the shader's `u32` constant `name`.
    pub(in crate::backend::gpu) fn const_u32(module: &naga::Module, name: &str) -> u32 {
        let (_, c) = module
            .constants
            .iter()
            .find(|(_, c)| c.name.as_deref() == Some(name))
            .unwrap_or_else(|| panic!("the shader has no constant {name}"));
        match module.global_expressions[c.init] {
            Expression::Literal(Literal::U32(v)) => v,
            ref other => panic!("{name} = {other:?}"),
        }
    }

    #[test]
    fn the_shader_has_exactly_these_bindings_and_strides() {
        for precision in [Precision::F32, Precision::F64] {
            let m = module(precision);
            let mut found: Vec<(u32, String, bool, bool)> = m
                .global_variables
                .iter()
                .filter_map(|(_, g)| {
                    let b = g.binding.as_ref()?;
                    assert_eq!(b.group, 0);
                    let (uniform, writable) = match g.space {
                        AddressSpace::Uniform => (true, false),
                        AddressSpace::Storage { access } => {
                            (false, access.contains(StorageAccess::STORE))
                        }
                        other => panic!("{other:?}"),
                    };
                    Some((
                        b.binding,
                        g.name.clone().unwrap_or_default(),
                        uniform,
                        writable,
                    ))
                })
                .collect();
            found.sort();
            let want: Vec<(u32, String, bool, bool)> = BINDINGS
                .iter()
                .map(|b| {
                    (
                        b.index,
                        b.name.to_string(),
                        b.element == Element::Dispatch,
                        b.writable,
                    )
                })
                .collect();
            assert_eq!(found, want, "{precision:?}");
            for (name, stride) in [
                ("VEHICLE_STRIDE", VEHICLE_STRIDE),
                ("MEMBER_REAL_STRIDE", MEMBER_REAL_STRIDE),
                ("MEMBER_U32_STRIDE", MEMBER_U32_STRIDE),
                ("STATE_STRIDE", STATE_STRIDE),
                ("STATUS_STRIDE", STATUS_STRIDE),
                ("TANGENT_STRIDE", TANGENT_STRIDE),
            ] {
                assert_eq!(const_u32(&m, name) as usize, stride, "{name}");
            }
        }
    }

    #[test]
    fn the_dispatch_block_matches_its_rust_mirror() {
        let m = module(Precision::F32);
        let (_, ty) = m
            .types
            .iter()
            .find(|(_, t)| t.name.as_deref() == Some("Dispatch"))
            .expect("struct Dispatch");
        let TypeInner::Struct { members, span } = &ty.inner else {
            panic!("Dispatch is not a struct");
        };
        assert_eq!(*span as usize, std::mem::size_of::<DispatchParams>());
        let rust = [
            (
                "member_count",
                std::mem::offset_of!(DispatchParams, member_count),
            ),
            (
                "first_period",
                std::mem::offset_of!(DispatchParams, first_period),
            ),
            ("periods", std::mem::offset_of!(DispatchParams, periods)),
            (
                "record_start",
                std::mem::offset_of!(DispatchParams, record_start),
            ),
            (
                "strobe_slots",
                std::mem::offset_of!(DispatchParams, strobe_slots),
            ),
            (
                "split_index",
                std::mem::offset_of!(DispatchParams, split_index),
            ),
            (
                "split_count",
                std::mem::offset_of!(DispatchParams, split_count),
            ),
            (
                "monodromy_start",
                std::mem::offset_of!(DispatchParams, monodromy_start),
            ),
        ];
        assert_eq!(members.len(), rust.len());
        for (member, (name, offset)) in members.iter().zip(rust) {
            assert_eq!(member.name.as_deref(), Some(name));
            assert_eq!(member.offset as usize, offset, "{name}");
        }
    }

    #[test]
    fn one_source_serves_both_precisions() {
        assert_eq!(KERNEL_SOURCE.matches(PRECISION_LINE_F32).count(), 1);
        let f64_src = kernel_source(Precision::F64);
        assert_eq!(f64_src.matches("alias real = f64;").count(), 1);
        let differing = KERNEL_SOURCE
            .lines()
            .zip(f64_src.lines())
            .filter(|(a, b)| a != b)
            .count();
        assert_eq!(differing, 1);
    }

    #[test]
    fn the_documented_formula_is_the_sum_of_the_bindings() {
        for precision in [Precision::F32, Precision::F64] {
            for slots in [1, 4, 16, 64] {
                for tangents in [false, true] {
                    let one = BatchBytes::new(1, slots, 0, 0, precision, tangents);
                    let uniform = std::mem::size_of::<DispatchParams>() as u64;
                    assert_eq!(
                        one.total() - uniform,
                        member_device_bytes(slots, precision, tangents),
                        "{precision:?}, K = {slots}, tangents {tangents}"
                    );
                }
            }
        }
    }

    #[test]
    fn the_table_repeats_the_start_at_the_end() {
        let t = ForcingTable::new(8);
        let mut v = Vec::new();
        push_table(&t, &mut v);
        assert_eq!(v.len(), TABLE_ENTRY_REALS * table_entries(8));
        assert_eq!(v[..2], v[v.len() - 4..v.len() - 2]);
        // The middle of step 2 is the phase 5/16 of the period.
        let phase = std::f64::consts::TAU * 5.0 / 16.0;
        assert!((v[4 * 2 + 2] - phase.sin()).abs() < 1e-15);
    }
}
