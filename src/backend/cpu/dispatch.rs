//! Which kernel runs: the block kernels compiled for each instruction set (each under its
//! `#[target_feature]`, entered only after the features were detected), and the tables
//! that pick the vectors and kernel for an instruction set and precision.

use super::isa::Simd;
use super::kernel::{Block, Table, TangentOut, Window};
use super::road::RoadBlock;
use super::simd;
use super::simd::{Portable, Vector};
use super::{CpuBackend, kernel, road};
use crate::backend::{Backend, Progress};
use crate::ensemble::road::{RoadOutcome, RoadPlan, RoadRun};
use crate::ensemble::{EnsembleResult, MemberOutcome, Plan, Precision, Spare};
use crate::error::{QcarError, Result};
use crate::model::State;

/// A block kernel: runs one block through every period and writes its members' outcomes
/// and stroboscopic points.
pub(super) type Kernel<T> =
    fn(&Block<T>, &Table<T>, Window<'_>, &mut [MemberOutcome], &mut [State], TangentOut<'_>);

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f,avx2,fma")]
fn block_avx512<V: Vector>(
    b: &Block<V::Scalar>,
    t: &Table<V::Scalar>,
    c: Window<'_>,
    out: &mut [MemberOutcome],
    strobe: &mut [State],
    tangents: TangentOut<'_>,
) {
    kernel::run_block::<V>(b, t, c, out, strobe, tangents)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
fn block_avx2<V: Vector>(
    b: &Block<V::Scalar>,
    t: &Table<V::Scalar>,
    c: Window<'_>,
    out: &mut [MemberOutcome],
    strobe: &mut [State],
    tangents: TangentOut<'_>,
) {
    kernel::run_block::<V>(b, t, c, out, strobe, tangents)
}

fn block_portable<V: Vector>(
    b: &Block<V::Scalar>,
    t: &Table<V::Scalar>,
    c: Window<'_>,
    out: &mut [MemberOutcome],
    strobe: &mut [State],
    tangents: TangentOut<'_>,
) {
    kernel::run_block::<V>(b, t, c, out, strobe, tangents)
}

/// A road block kernel.
pub(super) type RoadKernel<T> = fn(&RoadBlock<'_, T>, &mut [RoadOutcome]);

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f,avx2,fma")]
fn road_avx512<V: Vector>(b: &RoadBlock<'_, V::Scalar>, out: &mut [RoadOutcome]) {
    road::run_road_block::<V>(b, out)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
fn road_avx2<V: Vector>(b: &RoadBlock<'_, V::Scalar>, out: &mut [RoadOutcome]) {
    road::run_road_block::<V>(b, out)
}

fn road_portable<V: Vector>(b: &RoadBlock<'_, V::Scalar>, out: &mut [RoadOutcome]) {
    road::run_road_block::<V>(b, out)
}

impl CpuBackend {
    /// Picks the vectors and road kernel for the instruction set and precision.
    pub(super) fn dispatch_road(
        &self,
        plan: &RoadPlan,
        progress: &dyn Progress,
    ) -> Result<RoadRun> {
        let simd = self.checked_simd()?;
        let precision = plan.precision_on(&self.capabilities())?;
        let (e, c, p) = (plan, precision, progress);
        match (simd, precision) {
            #[cfg(target_arch = "x86_64")]
            (Simd::Avx512, Precision::F64) => {
                type V = simd::Avx512F64;
                // SAFETY: AVX-512F, AVX2 and FMA were detected (checked_simd).
                self.run_road_vectors::<V>(e, c, p, |b, o| unsafe { road_avx512::<V>(b, o) })
            }
            #[cfg(target_arch = "x86_64")]
            (Simd::Avx512, Precision::F32) => {
                type V = simd::Avx512F32;
                // SAFETY: as above.
                self.run_road_vectors::<V>(e, c, p, |b, o| unsafe { road_avx512::<V>(b, o) })
            }
            #[cfg(target_arch = "x86_64")]
            (Simd::Avx2, Precision::F64) => {
                type V = simd::Avx2F64;
                // SAFETY: AVX2 and FMA were detected.
                self.run_road_vectors::<V>(e, c, p, |b, o| unsafe { road_avx2::<V>(b, o) })
            }
            #[cfg(target_arch = "x86_64")]
            (Simd::Avx2, Precision::F32) => {
                type V = simd::Avx2F32;
                // SAFETY: as above.
                self.run_road_vectors::<V>(e, c, p, |b, o| unsafe { road_avx2::<V>(b, o) })
            }
            (_, Precision::F64) => self.run_road_vectors::<Portable<f64, 4>>(
                e,
                c,
                p,
                road_portable::<Portable<f64, 4>>,
            ),
            (_, Precision::F32) => self.run_road_vectors::<Portable<f32, 8>>(
                e,
                c,
                p,
                road_portable::<Portable<f32, 8>>,
            ),
        }
    }

    /// The instruction set, or an error when this machine lacks it.
    fn checked_simd(&self) -> Result<Simd> {
        let simd = self.simd();
        if !simd.is_supported() {
            return Err(QcarError::UnsupportedSimd {
                requested: simd.to_string(),
                supported: Simd::supported()
                    .iter()
                    .map(|s| s.to_string())
                    .collect::<Vec<_>>()
                    .join(", "),
            });
        }
        Ok(simd)
    }

    /// Picks the vectors and kernel for the instruction set and precision.
    pub(super) fn dispatch(
        &self,
        plan: &Plan<'_>,
        progress: &dyn Progress,
        spare: &mut Spare,
    ) -> Result<EnsembleResult> {
        let simd = self.checked_simd()?;
        let precision = plan.precision_on(&self.capabilities())?;
        let (e, c, p, r) = (plan, precision, progress, spare);
        match (simd, precision) {
            #[cfg(target_arch = "x86_64")]
            (Simd::Avx512, Precision::F64) => {
                type V = simd::Avx512F64;
                // SAFETY: AVX-512F, AVX2 and FMA were detected (is_supported above).
                self.run_vectors::<V>(
                    e,
                    c,
                    p,
                    |b, t, c, o, s, g| unsafe { block_avx512::<V>(b, t, c, o, s, g) },
                    r,
                )
            }
            #[cfg(target_arch = "x86_64")]
            (Simd::Avx512, Precision::F32) => {
                type V = simd::Avx512F32;
                // SAFETY: as above.
                self.run_vectors::<V>(
                    e,
                    c,
                    p,
                    |b, t, c, o, s, g| unsafe { block_avx512::<V>(b, t, c, o, s, g) },
                    r,
                )
            }
            #[cfg(target_arch = "x86_64")]
            (Simd::Avx2, Precision::F64) => {
                type V = simd::Avx2F64;
                // SAFETY: AVX2 and FMA were detected.
                self.run_vectors::<V>(
                    e,
                    c,
                    p,
                    |b, t, c, o, s, g| unsafe { block_avx2::<V>(b, t, c, o, s, g) },
                    r,
                )
            }
            #[cfg(target_arch = "x86_64")]
            (Simd::Avx2, Precision::F32) => {
                type V = simd::Avx2F32;
                // SAFETY: as above.
                self.run_vectors::<V>(
                    e,
                    c,
                    p,
                    |b, t, c, o, s, g| unsafe { block_avx2::<V>(b, t, c, o, s, g) },
                    r,
                )
            }
            (_, Precision::F64) => {
                self.run_vectors::<Portable<f64, 4>>(e, c, p, block_portable::<Portable<f64, 4>>, r)
            }
            (_, Precision::F32) => {
                self.run_vectors::<Portable<f32, 8>>(e, c, p, block_portable::<Portable<f32, 8>>, r)
            }
        }
    }
}
