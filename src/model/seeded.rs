//! Counter-based random numbers: pure functions of their keys, so seeded initial
//! conditions and road phases are the same in every version, on every machine and in
//! every shard.

/// SplitMix64: a small, fixed generator, so seeds give the same values in every version
/// and on every machine.
pub fn splitmix64(mut z: u64) -> u64 {
    z = z.wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// Uniform in [0, 1) from a 64-bit value.
pub fn unit(z: u64) -> f64 {
    (z >> 11) as f64 / (1u64 << 53) as f64
}
