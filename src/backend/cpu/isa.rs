//! The instruction sets the kernels run with, and which of them this machine has.

use std::fmt;

/// An instruction set the kernel can run with.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub enum Simd {
    /// Plain arrays that the compiler vectorizes as it can (any machine).
    Portable,
    /// x86-64 AVX2 with FMA: 4 f64 or 8 f32 lanes per vector.
    Avx2,
    /// x86-64 AVX-512F with FMA: 8 f64 or 16 f32 lanes per vector.
    Avx512,
}

impl fmt::Display for Simd {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            Simd::Portable if cfg!(target_arch = "aarch64") => "portable (neon)",
            Simd::Portable => "portable",
            Simd::Avx2 => "avx2+fma",
            Simd::Avx512 => "avx512+fma",
        })
    }
}

impl Simd {
    /// Whether this machine can run it.
    pub fn is_supported(self) -> bool {
        match self {
            Simd::Portable => true,
            #[cfg(target_arch = "x86_64")]
            Simd::Avx2 => {
                std::arch::is_x86_feature_detected!("avx2")
                    && std::arch::is_x86_feature_detected!("fma")
            }
            #[cfg(target_arch = "x86_64")]
            Simd::Avx512 => {
                std::arch::is_x86_feature_detected!("avx512f")
                    && std::arch::is_x86_feature_detected!("avx2")
                    && std::arch::is_x86_feature_detected!("fma")
            }
            #[cfg(not(target_arch = "x86_64"))]
            _ => false,
        }
    }

    /// Every instruction set this machine can run, best last.
    pub fn supported() -> Vec<Simd> {
        [Simd::Portable, Simd::Avx2, Simd::Avx512]
            .into_iter()
            .filter(|s| s.is_supported())
            .collect()
    }

    /// The best instruction set of this machine.
    pub fn best() -> Simd {
        Simd::supported().pop().unwrap_or(Simd::Portable)
    }
}
