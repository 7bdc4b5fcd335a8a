// qcar ensemble kernel: classical RK4 for independent quarter cars, one invocation per
// member, state in registers, whole forcing periods per dispatch.
//
// Step for step it is the algorithm of the CPU backends (src/integrate/rk4.rs, and the
// same operations as src/backend/cpu/kernel.rs, whose fma(2, s, k1) is (s + s) + k1:
// the same value): forces in the factored form of
// KernelConstants (src/model/dynamics.rs), the first RK4 stage shared with the
// observables, extremes refined by a parabola through the last three samples
// (src/analysis/extrema.rs), stroboscopic points in a ring of K slots.
//
// The bindings, strides and the Dispatch block are mirrored in src/backend/gpu/layout.rs;
// a test there parses this file and checks the two agree. The vehicle's constants and
// forces come first, from vehicle.wgsl, which also selects the precision.

// The workgroup size, set by the host through pipeline-overridable constants.
override WORKGROUP_SIZE: u32 = 64u;
// False for the pipeline that runs transient periods only: the extremes code is then
// compiled out, which makes those periods markedly faster (fewer live registers).
override RECORD: bool = true;
// Tangent dynamics (src/ensemble/mod.rs, Tangents), compiled in only where a run carries
// them: the monodromy over the last K periods (four columns through the same RK4 stages as
// the state, from the identity), and the Lyapunov vector through every period
// (renormalised at the end of each, its growth over the recorded window kept as mantissa
// and exponent).
override MONODROMY: bool = false;
override LYAPUNOV: bool = false;

// Per-member reals: -phi0 (m), -phi0 w (m/s), h, h/2, h/6 (s).
const MEMBER_REAL_STRIDE: u32 = 5u;
// Per-member u32: vehicle index, steps per period N, offset of its forcing table.
const MEMBER_U32_STRIDE: u32 = 3u;
// Per-member state: y (4), min (5), max (5), previous sample (5), the one before (5).
// Observables in order: x1, x2, travel, tyre force, body acceleration; the first four
// travel as a vec4, the body acceleration as a scalar.
const STATE_STRIDE: u32 = 24u;
// Per-member status: 0 running, 1 diverged; then the 0-based period of the divergence;
// then the recorded samples with the tyre force over the wheel load (F_t > W), as low
// and high 32-bit words.
const STATUS_STRIDE: u32 = 4u;
// Per-member tangents: the monodromy's columns 0..3 (4 reals each, column q at 4q), the
// Lyapunov vector (4), the mantissa g of its accumulated growth and the exponent E (a
// whole number, in bits): the growth over the window is g 2^E, whose logarithm the host
// takes in f64 (WGSL has no f64 log).
const TANGENT_STRIDE: u32 = 22u;
// The mantissa is kept within [2^-16, 2^16] by exact powers of two.
const GROWTH_BITS: u32 = 16u;

struct Dispatch {
    // Members in this batch.
    member_count: u32,
    // Global index of the first period this dispatch integrates.
    first_period: u32,
    // Periods this dispatch integrates (fewer at the end of the run).
    periods: u32,
    // First period of the recorded window (extremes are collected from it on).
    record_start: u32,
    // Stroboscopic slots K per member: y(kT) goes to slot k % K.
    strobe_slots: u32,
    // A period too long for one dispatch is split into `split_count` parts, each member's
    // N steps evenly; this dispatch integrates part `split_index` (0 and 1 otherwise).
    // Drivers bound the iterations of a loop (lavapipe: 65535 per invocation), and
    // desktop drivers kill long dispatches, so the host keeps each dispatch short.
    split_index: u32,
    split_count: u32,
    // The first period of the monodromy's span: the last K of the run.
    monodromy_start: u32,
}

@group(0) @binding(0) var<uniform> cfg: Dispatch;
@group(0) @binding(1) var<storage, read> vehicles: array<real>;
@group(0) @binding(2) var<storage, read> member_real: array<real>;
@group(0) @binding(3) var<storage, read> member_u32: array<u32>;
// Per distinct N, at the member's offset, N + 1 entries: entry i holds sin and cos of
// pi j/N at j = 2i (the start of step i) and j = 2i + 1 (its middle), indices mod 2N. One
// load per step: the end of step i is the start of step i + 1. (Six scalar loads per
// step cost lavapipe more than half its time.)
@group(0) @binding(4) var<storage, read> table: array<vec4<real>>;
@group(0) @binding(5) var<storage, read_write> state: array<real>;
@group(0) @binding(6) var<storage, read_write> strobe: array<real>;
@group(0) @binding(7) var<storage, read_write> status: array<u32>;
// TANGENT_STRIDE reals per member where the run carries tangents (else a placeholder).
@group(0) @binding(8) var<storage, read_write> tangent: array<real>;


fn rate(y: vec4<real>, f: Forces) -> vec4<real> {
    return vec4<real>(y.y, f.a1, y.w, f.a2);
}

// The Jacobian of the rate at one RK4 stage applied to a tangent column v: with the
// stage's tangent stiffnesses ks = (k_s + 3 e_s d^2)/m and kt = (k_t + 3 e_t e^2)/m,
// (dv1, -(m/M) dfs, dv2, dfs - dft), dfs = ks (dx1 - dx2) + bs (dv1 - dv2),
// dft = kt dx2 + bt dv2 (docs/model.md's J per unit wheel mass; kt and bt are zero at a
// stage where an unilateral tyre is airborne).
fn jacobian_times(c: Vehicle, ks: real, kt: real, bt: real, v: vec4<real>) -> vec4<real> {
    let dfs = fma(ks, v.x - v.z, c.b_s * (v.y - v.w));
    let dft = fma(kt, v.z, bt * v.w);
    return vec4<real>(v.y, dfs * c.body_ratio, v.w, dfs - dft);
}

// One tangent column through one RK4 step with the stages' stiffnesses (x, y, z, w:
// stages 1..4): the exact derivative of the discrete step, the same operations as
// tangent_column in src/backend/cpu/kernel.rs (whose fma(2, s, t1) is (s + s) + t1:
// the same value).
fn tangent_step(c: Vehicle, ks: vec4<real>, kt: vec4<real>, bt: vec4<real>, v: vec4<real>, h: real, hh: real, h6: real) -> vec4<real> {
    let t1 = jacobian_times(c, ks.x, kt.x, bt.x, v);
    let t2 = jacobian_times(c, ks.y, kt.y, bt.y, fma(vec4<real>(hh), t1, v));
    let t3 = jacobian_times(c, ks.z, kt.z, bt.z, fma(vec4<real>(hh), t2, v));
    let t4 = jacobian_times(c, ks.w, kt.w, bt.w, fma(vec4<real>(h), t3, v));
    return fma(vec4<real>(h6), fma(vec4<real>(real(2.0)), t2 + t3, t1) + t4, v);
}

// Extremum refinement (src/analysis/extrema.rs, parabola_extremum): where the middle of
// three equally spaced samples a, b, c is a local maximum (minimum), the vertex of the
// parabola through them, b + (c - a)^2 / (8 (2b - a - c)), is a candidate extreme.
// Everything is computed branch-free (a branch here costs more than the arithmetic);
// where no vertex is needed the denominator is replaced by 1, so no infinity or NaN is
// ever formed.
fn is_peak(a: vec4<real>, b: vec4<real>, c: vec4<real>) -> vec4<bool> {
    return (b >= a) & (b >= c) & (real(2.0) * b - a - c > vec4<real>(real(0.0)));
}

fn is_trough(a: vec4<real>, b: vec4<real>, c: vec4<real>) -> vec4<bool> {
    return (b <= a) & (b <= c) & (real(2.0) * b - a - c < vec4<real>(real(0.0)));
}

fn vertex(a: vec4<real>, b: vec4<real>, c: vec4<real>, used: vec4<bool>) -> vec4<real> {
    let slope = c - a;
    let denominator = select(vec4<real>(real(1.0)), real(8.0) * (real(2.0) * b - a - c), used);
    return b + slope * slope / denominator;
}

fn vertex1(a: real, b: real, c: real, used: bool) -> real {
    let slope = c - a;
    let denominator = select(real(1.0), real(8.0) * (real(2.0) * b - a - c), used);
    return b + slope * slope / denominator;
}

@compute @workgroup_size(WORKGROUP_SIZE)
fn main(@builtin(global_invocation_id) gid: vec3<u32>) {
    let member = gid.x;
    if member >= cfg.member_count || status[STATUS_STRIDE * member] != 0u {
        return;
    }
    let ub = member * MEMBER_U32_STRIDE;
    let vb = member_u32[ub] * VEHICLE_STRIDE;
    let n = member_u32[ub + 1u];
    let table_base = member_u32[ub + 2u];
    let c = Vehicle(
        vehicles[vb], vehicles[vb + 1u], vehicles[vb + 2u], vehicles[vb + 3u], vehicles[vb + 4u],
        vehicles[vb + 5u], vehicles[vb + 6u], vehicles[vb + 7u], vehicles[vb + 8u], vehicles[vb + 9u],
        vehicles[vb + 10u], vehicles[vb + 11u],
    );
    let rb = member * MEMBER_REAL_STRIDE;
    let neg_phi0 = member_real[rb];
    let neg_pw = member_real[rb + 1u];
    let h = member_real[rb + 2u];
    let hh = member_real[rb + 3u];
    let h6 = member_real[rb + 4u];

    let sb = member * STATE_STRIDE;
    var y = vec4<real>(state[sb], state[sb + 1u], state[sb + 2u], state[sb + 3u]);
    var mn = vec4<real>(state[sb + 4u], state[sb + 5u], state[sb + 6u], state[sb + 7u]);
    var mn_acc = state[sb + 8u];
    var mx = vec4<real>(state[sb + 9u], state[sb + 10u], state[sb + 11u], state[sb + 12u]);
    var mx_acc = state[sb + 13u];
    var prev = vec4<real>(state[sb + 14u], state[sb + 15u], state[sb + 16u], state[sb + 17u]);
    var prev_acc = state[sb + 18u];
    var prev2 = vec4<real>(state[sb + 19u], state[sb + 20u], state[sb + 21u], state[sb + 22u]);
    var prev2_acc = state[sb + 23u];

    // Tangents (loaded only where carried; the compiler drops them otherwise).
    let carried = MONODROMY || LYAPUNOV;
    let tb = member * TANGENT_STRIDE;
    var m0 = vec4<real>(real(0.0));
    var m1 = m0;
    var m2 = m0;
    var m3 = m0;
    var lv = m0;
    var growth = real(1.0);
    var growth_exp = real(0.0);
    if carried {
        m0 = vec4<real>(tangent[tb], tangent[tb + 1u], tangent[tb + 2u], tangent[tb + 3u]);
        m1 = vec4<real>(tangent[tb + 4u], tangent[tb + 5u], tangent[tb + 6u], tangent[tb + 7u]);
        m2 = vec4<real>(tangent[tb + 8u], tangent[tb + 9u], tangent[tb + 10u], tangent[tb + 11u]);
        m3 = vec4<real>(tangent[tb + 12u], tangent[tb + 13u], tangent[tb + 14u], tangent[tb + 15u]);
        lv = vec4<real>(tangent[tb + 16u], tangent[tb + 17u], tangent[tb + 18u], tangent[tb + 19u]);
        growth = tangent[tb + 20u];
        growth_exp = tangent[tb + 21u];
    }
    let es3 = real(3.0) * c.e_s;
    let et3 = real(3.0) * c.e_t;
    let two_bits = real(f32(1u << GROWTH_BITS));
    let inv_two_bits = real(1.0) / two_bits;

    var diverged = false;
    var diverged_period = 0u;
    // Samples with F_t > W so far (two words: a window may hold more than 2^32 samples).
    var lost_lo = status[STATUS_STRIDE * member + 2u];
    var lost_hi = status[STATUS_STRIDE * member + 3u];
    for (var p = 0u; p < cfg.periods; p++) {
        let k = cfg.first_period + p;
        let record = RECORD && k >= cfg.record_start;
        // Past the recorded window's first period, at least N >= 4 samples precede.
        let later_period = k > cfg.record_start;
        // Steps [i_begin, i_end) of this period: part split_index of split_count.
        let part = n / cfg.split_count;
        let extra = n % cfg.split_count;
        let i_begin = cfg.split_index * part + min(cfg.split_index, extra);
        let i_end = i_begin + part + select(0u, 1u, cfg.split_index < extra);
        var here = table[table_base + i_begin];
        // This part's samples with F_t > W (at most N < 2^32).
        var lost = 0u;
        let mono = MONODROMY && k >= cfg.monodromy_start;
        // The Lyapunov vector runs through the transient too (the transient pipeline is
        // compiled with LYAPUNOV where the run carries it), aligning it with the most
        // expanding direction; its growth counts in the recorded window only.
        let lyap = LYAPUNOV;
        if mono && k == cfg.monodromy_start && i_begin == 0u {
            m0 = vec4<real>(real(1.0), real(0.0), real(0.0), real(0.0));
            m1 = vec4<real>(real(0.0), real(1.0), real(0.0), real(0.0));
            m2 = vec4<real>(real(0.0), real(0.0), real(1.0), real(0.0));
            m3 = vec4<real>(real(0.0), real(0.0), real(0.0), real(1.0));
        }
        for (var i = i_begin; i < i_end; i++) {
            let next_entry = table[table_base + i + 1u];
            let f = forces(c, y, neg_phi0, here.x, neg_pw, here.y);
            if record && !diverged {
                let obs = vec4<real>(y.x, y.z, f.travel, f.tyre * c.m_wheel);
                let acc = f.a1;
                // prev and prev2 are samples of this window once two have been taken.
                let warm = vec4<bool>(later_period || i >= 2u);
                let peak = is_peak(prev2, prev, obs) & warm;
                let trough = is_trough(prev2, prev, obs) & warm;
                let v = vertex(prev2, prev, obs, peak | trough);
                // prev itself entered the extremes as the previous sample, so the candidates
                // are this sample and, at an extremum, the vertex (which lies beyond both).
                mx = max(mx, select(obs, v, peak));
                mn = min(mn, select(obs, v, trough));
                let warm1 = warm.x;
                let curvature_acc = real(2.0) * prev_acc - prev2_acc - acc;
                let peak_acc = warm1 && prev_acc >= prev2_acc && prev_acc >= acc && curvature_acc > real(0.0);
                let trough_acc = warm1 && prev_acc <= prev2_acc && prev_acc <= acc && curvature_acc < real(0.0);
                let v_acc = vertex1(prev2_acc, prev_acc, acc, peak_acc || trough_acc);
                mx_acc = max(mx_acc, select(acc, v_acc, peak_acc));
                mn_acc = min(mn_acc, select(acc, v_acc, trough_acc));
                prev2 = prev;
                prev = obs;
                prev2_acc = prev_acc;
                prev_acc = acc;
                lost += select(0u, 1u, f.free > c.wheel_load);
            }

            let k1 = rate(y, f);
            let y2 = fma(vec4<real>(hh), k1, y);
            let f2 = forces(c, y2, neg_phi0, here.z, neg_pw, here.w);
            let k2 = rate(y2, f2);
            let y3 = fma(vec4<real>(hh), k2, y);
            let f3 = forces(c, y3, neg_phi0, here.z, neg_pw, here.w);
            let k3 = rate(y3, f3);
            let y4 = fma(vec4<real>(h), k3, y);
            let f4 = forces(c, y4, neg_phi0, next_entry.x, neg_pw, next_entry.y);
            let k4 = rate(y4, f4);
            let next = fma(vec4<real>(h6), fma(vec4<real>(real(2.0)), k2 + k3, k1) + k4, y);
            here = next_entry;
            if mono || lyap {
                let d = vec4<real>(f.travel, f2.travel, f3.travel, f4.travel);
                let e = vec4<real>(f.deflection, f2.deflection, f3.deflection, f4.deflection);
                let ks = fma(vec4<real>(es3), d * d, vec4<real>(c.k_s));
                // Stages where the tyre force is at its clamp (an airborne unilateral tyre;
                // never for smooth contact's finite forces) lose the tyre's terms.
                let one_sided = vec4<bool>(c.tyre_clamp < c.v_limit);
                let airborne = (vec4<real>(f.free, f2.free, f3.free, f4.free) > vec4<real>(c.tyre_clamp)) & one_sided;
                let zero4 = vec4<real>(real(0.0));
                let kt = select(fma(vec4<real>(et3), e * e, vec4<real>(c.k_t)), zero4, airborne);
                let bt = select(vec4<real>(c.b_t), zero4, airborne);
                if mono {
                    m0 = tangent_step(c, ks, kt, bt, m0, h, hh, h6);
                    m1 = tangent_step(c, ks, kt, bt, m1, h, hh, h6);
                    m2 = tangent_step(c, ks, kt, bt, m2, h, hh, h6);
                    m3 = tangent_step(c, ks, kt, bt, m3, h, hh, h6);
                }
                if lyap {
                    lv = tangent_step(c, ks, kt, bt, lv, h, hh, h6);
                }
            }

            // Comparisons are false for NaN, so a NaN state fails them too.
            let bounded = abs(next.x) <= c.limit && abs(next.z) <= c.limit
                && abs(next.y) <= c.v_limit && abs(next.w) <= c.v_limit;
            // A member that diverges keeps its last good state and stops recording; it
            // runs on to the end of the period rather than leaving the loop, because a
            // loop exit taken by some invocations only is far slower (lavapipe: -30 %).
            diverged_period = select(diverged_period, k, !bounded && !diverged);
            diverged = diverged || !bounded;
            y = select(y, next, !diverged);
        }
        let lost_sum = lost_lo + lost;
        lost_hi += select(0u, 1u, lost_sum < lost_lo);
        lost_lo = lost_sum;
        if diverged {
            break;
        }
        if i_end < n {
            break;
        }
        if lyap {
            // The end of a period: renormalise the Lyapunov vector and, in the recorded
            // window, take its length into the growth (as the CPU backend's renormalise).
            let norm = sqrt(lv.x * lv.x + lv.y * lv.y + lv.z * lv.z + lv.w * lv.w);
            lv = lv * (real(1.0) / norm);
            growth = growth * select(real(1.0), norm, record);
            for (var j = 0u; j < 16u && growth > two_bits; j++) {
                growth = growth * inv_two_bits;
                growth_exp = growth_exp + real(f32(GROWTH_BITS));
            }
            for (var j = 0u; j < 16u && growth < inv_two_bits; j++) {
                growth = growth * two_bits;
                growth_exp = growth_exp - real(f32(GROWTH_BITS));
            }
        }
        let slot = (k + 1u) % cfg.strobe_slots;
        let gb = (member * cfg.strobe_slots + slot) * 4u;
        strobe[gb] = y.x;
        strobe[gb + 1u] = y.y;
        strobe[gb + 2u] = y.z;
        strobe[gb + 3u] = y.w;
    }

    state[sb] = y.x;
    state[sb + 1u] = y.y;
    state[sb + 2u] = y.z;
    state[sb + 3u] = y.w;
    state[sb + 4u] = mn.x;
    state[sb + 5u] = mn.y;
    state[sb + 6u] = mn.z;
    state[sb + 7u] = mn.w;
    state[sb + 8u] = mn_acc;
    state[sb + 9u] = mx.x;
    state[sb + 10u] = mx.y;
    state[sb + 11u] = mx.z;
    state[sb + 12u] = mx.w;
    state[sb + 13u] = mx_acc;
    state[sb + 14u] = prev.x;
    state[sb + 15u] = prev.y;
    state[sb + 16u] = prev.z;
    state[sb + 17u] = prev.w;
    state[sb + 18u] = prev_acc;
    state[sb + 19u] = prev2.x;
    state[sb + 20u] = prev2.y;
    state[sb + 21u] = prev2.z;
    state[sb + 22u] = prev2.w;
    state[sb + 23u] = prev2_acc;
    if carried {
        tangent[tb] = m0.x;
        tangent[tb + 1u] = m0.y;
        tangent[tb + 2u] = m0.z;
        tangent[tb + 3u] = m0.w;
        tangent[tb + 4u] = m1.x;
        tangent[tb + 5u] = m1.y;
        tangent[tb + 6u] = m1.z;
        tangent[tb + 7u] = m1.w;
        tangent[tb + 8u] = m2.x;
        tangent[tb + 9u] = m2.y;
        tangent[tb + 10u] = m2.z;
        tangent[tb + 11u] = m2.w;
        tangent[tb + 12u] = m3.x;
        tangent[tb + 13u] = m3.y;
        tangent[tb + 14u] = m3.z;
        tangent[tb + 15u] = m3.w;
        tangent[tb + 16u] = lv.x;
        tangent[tb + 17u] = lv.y;
        tangent[tb + 18u] = lv.z;
        tangent[tb + 19u] = lv.w;
        tangent[tb + 20u] = growth;
        tangent[tb + 21u] = growth_exp;
    }
    status[STATUS_STRIDE * member + 2u] = lost_lo;
    status[STATUS_STRIDE * member + 3u] = lost_hi;
    if diverged {
        status[STATUS_STRIDE * member] = 1u;
        status[STATUS_STRIDE * member + 1u] = diverged_period;
    }
}
