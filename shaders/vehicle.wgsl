// qcar's vehicle in WGSL: the precision, the per-vehicle constants and the forces,
// shared by the ensemble kernel (ensemble.wgsl) and the road kernel (road.wgsl); the host
// puts this file in front of each.
//
// One source serves both precisions: for f64 runs the host substitutes f64 for f32 in
// the next line, and only there.
alias real = f32;

// Per-vehicle constants, VEHICLE_STRIDE reals each, per unit wheel mass (KernelConstants
// in src/model/dynamics.rs): -m/M, m, ks/m, bs/m, es/m, kt/m, bt/m, et/m, runaway limit
// on |x|, limit on |v| (largest finite real), W/m (the wheel load over m), the clamp on
// the tyre force over m (W/m with unilateral contact, the largest finite real otherwise,
// which leaves every finite force as it is).
const VEHICLE_STRIDE: u32 = 12u;

struct Vehicle {
    body_ratio: real,
    m_wheel: real,
    k_s: real,
    b_s: real,
    e_s: real,
    k_t: real,
    b_t: real,
    e_t: real,
    limit: real,
    v_limit: real,
    wheel_load: real,
    tyre_clamp: real,
}

// Body acceleration, wheel acceleration, travel, tyre force over m and tyre deflection
// at state y with the ground input given as -phi0, sin, -phi0 w, cos (and the tyre force
// over m before its clamp): the forces of src/model/dynamics.rs in the factored form of
// KernelConstants, the same operations as the CPU backend (src/backend/cpu/kernel.rs,
// accel_with).
struct Forces {
    a1: real,
    a2: real,
    travel: real,
    tyre: real,
    deflection: real,
    free: real,
}

fn forces(c: Vehicle, y: vec4<real>, neg_phi0: real, s: real, neg_pw: real, co: real) -> Forces {
    let d = y.x - y.z;
    let fs = fma(d, fma(c.e_s, d * d, c.k_s), c.b_s * (y.y - y.w));
    let e = fma(neg_phi0, s, y.z);
    let free = fma(e, fma(c.e_t, e * e, c.k_t), c.b_t * fma(neg_pw, co, y.w));
    let ft = min(free, c.tyre_clamp);
    return Forces(fs * c.body_ratio, fs - ft, d, ft, e, free);
}
