// qcar road kernel: classical RK4 for quarter cars on road tables, one invocation per
// member (a road and a speed), state in registers, a span of steps per dispatch.
//
// Step for step it is the reference road integrator (src/integrate/road.rs) and the CPU
// road kernel (src/backend/cpu/road.rs): the vehicle's four states and the ISO 2631-1 Wk
// filter's eight through the same RK4 stages, the ground at each stage from two samples
// of the member's road with the Hermite weights of its speed's grid (p whole steps per
// sample: half-step 2j + s lies on sample (2j + s) div 2p at fraction (2j + s) mod 2p,
// counted in integers, so f32 positions never drift), the forces of vehicle.wgsl, and the
// ride metrics summed at each step's start over the recorded window (partial sums per
// dispatch, then added to the member's totals, so f32 sums of squares keep their digits).
//
// The bindings and strides are mirrored in src/backend/gpu/road.rs; a test there parses
// this file and checks the two agree.

override WORKGROUP_SIZE: u32 = 64u;

// Constants shared by every member: the vehicle (VEHICLE_STRIDE reals), then the Wk
// filter, FILTER_REALS reals: per section a0, a1, b0 - a0 b2, b1 - a1 b2, b2.
const FILTER_REALS: u32 = 20u;
// Per-member reals: h, h/2, h/6 (s).
const ROAD_MEMBER_REAL_STRIDE: u32 = 3u;
// Per-member u32: road column, steps per sample p, offset of its speed's weights
// (entries), steps before recording, all steps, the sample it starts at.
const ROAD_MEMBER_U32_STRIDE: u32 = 6u;
// Per-member state: y (4), the filter (8), then the sums: squares of body acceleration,
// weighted acceleration, tyre force (N) and travel, peaks of |body acceleration| and
// |travel|.
const ROAD_STATE_STRIDE: u32 = 18u;
// Per-member status: 0 running, 1 diverged; the step of the divergence; the recorded
// samples with F_t > W as low and high 32-bit words.
const ROAD_STATUS_STRIDE: u32 = 4u;

struct RoadDispatch {
    // Members in this batch.
    member_count: u32,
    // The first step this dispatch integrates (members stop at their own last step).
    first_step: u32,
    // Steps this dispatch integrates.
    steps: u32,
    // Roads side by side in the road table.
    columns: u32,
}

@group(0) @binding(0) var<uniform> cfg: RoadDispatch;
@group(0) @binding(1) var<storage, read> constants: array<real>;
@group(0) @binding(2) var<storage, read> member_real: array<real>;
@group(0) @binding(3) var<storage, read> member_u32: array<u32>;
// Sample-major: entry j * columns + r is road r's (height, slope times the spacing) at
// sample j, so members on consecutive roads read consecutive memory.
@group(0) @binding(4) var<storage, read> road: array<vec2<real>>;
// Per speed, 2p entries of two vec4: the Hermite weights of (z_j, dx z'_j, z_j+1,
// dx z'_j+1) for the height, then for the ground velocity.
@group(0) @binding(5) var<storage, read> weights: array<vec4<real>>;
@group(0) @binding(6) var<storage, read_write> state: array<real>;
@group(0) @binding(7) var<storage, read_write> status: array<u32>;

// Ground displacement and velocity of `column` at sample `sample` and half-step fraction
// `frac` (0 <= frac < 2p), with the weights at `woff`.
fn ground(column: u32, sample: u32, frac: u32, woff: u32) -> vec2<real> {
    let k = sample * cfg.columns + column;
    let r0 = road[k];
    let r1 = road[k + cfg.columns];
    let wz = weights[2u * (woff + frac)];
    let wd = weights[2u * (woff + frac) + 1u];
    let z = fma(wz.w, r1.y, fma(wz.z, r1.x, fma(wz.y, r0.y, wz.x * r0.x)));
    let zd = fma(wd.w, r1.y, fma(wd.z, r1.x, fma(wd.y, r0.y, wd.x * r0.x)));
    return vec2<real>(z, zd);
}

struct Filter {
    // Per section (x, y, z, w): -a0, -a1, b0 - a0 b2, b1 - a1 b2; and b2 per section.
    s0: vec4<real>,
    s1: vec4<real>,
    s2: vec4<real>,
    s3: vec4<real>,
    b2: vec4<real>,
}

struct FilterRate {
    // The rates of q0..q3 and of q4..q7 (each section's q0', q1' as a pair).
    da: vec4<real>,
    db: vec4<real>,
    out: real,
}

// One section: q0' = q1, q1' = x - a0 q0 - a1 q1, output (b0 - a0 b2) q0 + (b1 - a1 b2) q1
// + b2 x (the same operations as wk_rate in src/backend/cpu/road.rs).
fn section(c: vec4<real>, b2: real, q0: real, q1: real, x: real) -> vec3<real> {
    let dq1 = fma(c.x, q0, fma(c.y, q1, x));
    let y = fma(c.z, q0, fma(c.w, q1, b2 * x));
    return vec3<real>(q1, dq1, y);
}

// The filter's rates and output at states qa (q0..q3) and qb (q4..q7) and input u.
fn wk_rate(f: Filter, qa: vec4<real>, qb: vec4<real>, u: real) -> FilterRate {
    let a = section(f.s0, f.b2.x, qa.x, qa.y, u);
    let b = section(f.s1, f.b2.y, qa.z, qa.w, a.z);
    let c = section(f.s2, f.b2.z, qb.x, qb.y, b.z);
    let d = section(f.s3, f.b2.w, qb.z, qb.w, c.z);
    return FilterRate(vec4<real>(a.x, a.y, b.x, b.y), vec4<real>(c.x, c.y, d.x, d.y), d.z);
}

@compute @workgroup_size(WORKGROUP_SIZE)
fn main(@builtin(global_invocation_id) gid: vec3<u32>) {
    let member = gid.x;
    if member >= cfg.member_count || status[ROAD_STATUS_STRIDE * member] != 0u {
        return;
    }
    let ub = member * ROAD_MEMBER_U32_STRIDE;
    let column = member_u32[ub];
    let p = member_u32[ub + 1u];
    let woff = member_u32[ub + 2u];
    let transient = member_u32[ub + 3u];
    let total = member_u32[ub + 4u];
    let start = member_u32[ub + 5u];
    let last = min(cfg.first_step + cfg.steps, total);
    if cfg.first_step >= last {
        return;
    }
    let c = Vehicle(
        constants[0], constants[1], constants[2], constants[3], constants[4], constants[5],
        constants[6], constants[7], constants[8], constants[9], constants[10], constants[11],
    );
    let fb = VEHICLE_STRIDE;
    var f: Filter;
    f.s0 = vec4<real>(-constants[fb], -constants[fb + 1u], constants[fb + 2u], constants[fb + 3u]);
    f.s1 = vec4<real>(-constants[fb + 5u], -constants[fb + 6u], constants[fb + 7u], constants[fb + 8u]);
    f.s2 = vec4<real>(-constants[fb + 10u], -constants[fb + 11u], constants[fb + 12u], constants[fb + 13u]);
    f.s3 = vec4<real>(-constants[fb + 15u], -constants[fb + 16u], constants[fb + 17u], constants[fb + 18u]);
    f.b2 = vec4<real>(constants[fb + 4u], constants[fb + 9u], constants[fb + 14u], constants[fb + 19u]);
    let rb = member * ROAD_MEMBER_REAL_STRIDE;
    let h = member_real[rb];
    let hh = member_real[rb + 1u];
    let h6 = member_real[rb + 2u];
    let two = real(2.0);
    let neg_one = real(-1.0);

    let sb = member * ROAD_STATE_STRIDE;
    var y = vec4<real>(state[sb], state[sb + 1u], state[sb + 2u], state[sb + 3u]);
    var qa = vec4<real>(state[sb + 4u], state[sb + 5u], state[sb + 6u], state[sb + 7u]);
    var qb = vec4<real>(state[sb + 8u], state[sb + 9u], state[sb + 10u], state[sb + 11u]);
    // This dispatch's partial sums: squares (x: body acceleration, y: weighted, z: tyre
    // force, w: travel) and peaks (x: |body acceleration|, y: |travel|).
    var squares = vec4<real>(real(0.0));
    var peaks = vec2<real>(state[sb + 16u], state[sb + 17u]);
    var lost = 0u;
    var diverged = false;
    var diverged_step = 0u;
    // Step j starts at sample start + j div p, fraction 2 (j mod p) of 2p: one division
    // here, then counters (integer division is slow on every GPU, and emulated where
    // vectors have none). The ground where a step starts is where the previous one ended:
    // computed once.
    var sample = start + cfg.first_step / p;
    var within = cfg.first_step % p;
    var g0 = ground(column, sample, 2u * within, woff);
    for (var j = cfg.first_step; j < last; j++) {
        let gm = ground(column, sample, 2u * within + 1u, woff);
        let crosses = within + 1u == p;
        let next_sample = select(sample, sample + 1u, crosses);
        let next_within = select(within + 1u, 0u, crosses);
        let g1 = ground(column, next_sample, 2u * next_within, woff);

        let f1 = forces(c, y, neg_one, g0.x, neg_one, g0.y);
        let w1 = wk_rate(f, qa, qb, f1.a1);
        let k1 = vec4<real>(y.y, f1.a1, y.w, f1.a2);
        let yb = fma(vec4<real>(hh), k1, y);
        let qab = fma(vec4<real>(hh), w1.da, qa);
        let qbb = fma(vec4<real>(hh), w1.db, qb);

        let f2 = forces(c, yb, neg_one, gm.x, neg_one, gm.y);
        let w2 = wk_rate(f, qab, qbb, f2.a1);
        let k2 = vec4<real>(yb.y, f2.a1, yb.w, f2.a2);
        let yc = fma(vec4<real>(hh), k2, y);
        let qac = fma(vec4<real>(hh), w2.da, qa);
        let qbc = fma(vec4<real>(hh), w2.db, qb);

        let f3 = forces(c, yc, neg_one, gm.x, neg_one, gm.y);
        let w3 = wk_rate(f, qac, qbc, f3.a1);
        let k3 = vec4<real>(yc.y, f3.a1, yc.w, f3.a2);
        let yd = fma(vec4<real>(h), k3, y);
        let qad = fma(vec4<real>(h), w3.da, qa);
        let qbd = fma(vec4<real>(h), w3.db, qb);

        let f4 = forces(c, yd, neg_one, g1.x, neg_one, g1.y);
        let w4 = wk_rate(f, qad, qbd, f4.a1);
        let k4 = vec4<real>(yd.y, f4.a1, yd.w, f4.a2);

        let ny = fma(vec4<real>(h6), fma(vec4<real>(two), k2 + k3, k1) + k4, y);
        let nqa = fma(vec4<real>(h6), fma(vec4<real>(two), w2.da + w3.da, w1.da) + w4.da, qa);
        let nqb = fma(vec4<real>(h6), fma(vec4<real>(two), w2.db + w3.db, w1.db) + w4.db, qb);

        if j >= transient {
            let force = f1.tyre * c.m_wheel;
            let sample = vec4<real>(f1.a1, w1.out, force, f1.travel);
            squares = fma(sample, sample, squares);
            peaks = max(peaks, abs(vec2<real>(f1.a1, f1.travel)));
            lost += select(0u, 1u, f1.free > c.wheel_load);
        }
        // Comparisons are false for NaN: a NaN state fails them too. The filter's sections
        // are a cascade, so a non-finite state anywhere reaches the last section's two in
        // the same step (as in src/backend/cpu/road.rs).
        let filter_size = abs(nqb.z) + abs(nqb.w);
        let keep = abs(ny.x) <= c.limit && abs(ny.z) <= c.limit && abs(ny.y) <= c.v_limit
            && abs(ny.w) <= c.v_limit && filter_size <= c.v_limit;
        if !keep {
            diverged = true;
            diverged_step = j;
            break;
        }
        y = ny;
        qa = nqa;
        qb = nqb;
        g0 = g1;
        sample = next_sample;
        within = next_within;
    }
    state[sb] = y.x;
    state[sb + 1u] = y.y;
    state[sb + 2u] = y.z;
    state[sb + 3u] = y.w;
    state[sb + 4u] = qa.x;
    state[sb + 5u] = qa.y;
    state[sb + 6u] = qa.z;
    state[sb + 7u] = qa.w;
    state[sb + 8u] = qb.x;
    state[sb + 9u] = qb.y;
    state[sb + 10u] = qb.z;
    state[sb + 11u] = qb.w;
    state[sb + 12u] += squares.x;
    state[sb + 13u] += squares.y;
    state[sb + 14u] += squares.z;
    state[sb + 15u] += squares.w;
    state[sb + 16u] = peaks.x;
    state[sb + 17u] = peaks.y;
    let st = ROAD_STATUS_STRIDE * member;
    let lo = status[st + 2u];
    let sum = lo + lost;
    status[st + 2u] = sum;
    status[st + 3u] += select(0u, 1u, sum < lo);
    if diverged {
        status[st] = 1u;
        status[st + 1u] = diverged_step;
    }
}
