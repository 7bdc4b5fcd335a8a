//! Explicit SIMD vectors for the CPU kernel: one small trait, implemented for AVX-512
//! (8 f64 / 16 f32 lanes), AVX2 (4 / 8 lanes), and a portable array type that the
//! compiler vectorizes as it can (aarch64 NEON, or SSE2). (Pairs of vectors, to
//! interleave two dependency chains, measured no faster once the block loop had no
//! bounds checks: the out-of-order core overlaps consecutive vectors by itself.)
//!
//! Why explicit: the kernel's lane loop autovectorized, but fragilely (a bool mask or the
//! place of one load made it scalar), LLVM chose 256-bit vectors for f32, and branches
//! that skip rare work (parabola vertices, diverged lanes) need "any lane" tests, which
//! only vectors give.
//!
//! The x86 types may only be created and used inside functions compiled with their
//! target features, after those features were detected at run time (see
//! `super::dispatch`); every method is `#[inline(always)]` so that it inlines into such a
//! function and the intrinsics inline with it.

use std::ops::{Add, BitAnd, BitOr, Div, Mul, Sub};

use super::Real;

/// A vector of `WIDTH` lanes of `Scalar`.
pub trait Vector:
    Copy + Add<Output = Self> + Sub<Output = Self> + Mul<Output = Self> + Div<Output = Self>
{
    /// The lane type.
    type Scalar: Real;
    /// A lane mask (comparison result).
    type Mask: Copy + BitAnd<Output = Self::Mask> + BitOr<Output = Self::Mask>;
    /// Lanes.
    const WIDTH: usize;
    /// Every lane `v`.
    fn splat(v: Self::Scalar) -> Self;
    /// The first `WIDTH` values of `s` (panics if `s` is shorter).
    fn load(s: &[Self::Scalar]) -> Self;
    /// Writes the lanes to the first `WIDTH` values of `s` (panics if shorter).
    fn store(self, s: &mut [Self::Scalar]);
    /// `self * a + b`, fused where the instruction set has FMA.
    fn mul_add(self, a: Self, b: Self) -> Self;
    /// Absolute value.
    fn abs(self) -> Self;
    /// `self > o ? self : o` per lane (as the reference's extremes compare).
    fn max(self, o: Self) -> Self;
    /// `self < o ? self : o` per lane.
    fn min(self, o: Self) -> Self;
    /// `self <= o` (false for NaN).
    fn le(self, o: Self) -> Self::Mask;
    /// `self >= o` (false for NaN).
    fn ge(self, o: Self) -> Self::Mask;
    /// `self < o` (false for NaN).
    fn lt(self, o: Self) -> Self::Mask;
    /// `self > o` (false for NaN).
    fn gt(self, o: Self) -> Self::Mask;
    /// `m & (self <= o)`: one masked comparison on AVX-512.
    #[inline(always)]
    fn le_and(self, o: Self, m: Self::Mask) -> Self::Mask {
        m & self.le(o)
    }
    /// Per lane: `a` where `m`, else `b`.
    fn select(m: Self::Mask, a: Self, b: Self) -> Self;
    /// Whether any lane of `m` is set.
    fn any(m: Self::Mask) -> bool;
    /// Whether every lane of `m` is set.
    fn all(m: Self::Mask) -> bool;
    /// Whether `a` and `b` set the same lanes.
    fn same(a: Self::Mask, b: Self::Mask) -> bool;
}

/// `W` lanes as a plain array: the portable fallback (LLVM vectorizes the element loops
/// where it can). Multiply-adds are fused only where FMA is native (a software `fma`
/// would be far slower than a multiply and an add).
#[derive(Clone, Copy, Debug)]
pub struct Portable<T, const W: usize>(pub [T; W]);

/// Lane mask of [`Portable`].
#[derive(Clone, Copy, Debug)]
pub struct PortableMask<const W: usize>(pub [bool; W]);

impl<const W: usize> BitAnd for PortableMask<W> {
    type Output = Self;
    #[inline(always)]
    fn bitand(self, o: Self) -> Self {
        PortableMask(std::array::from_fn(|i| self.0[i] & o.0[i]))
    }
}

impl<const W: usize> BitOr for PortableMask<W> {
    type Output = Self;
    #[inline(always)]
    fn bitor(self, o: Self) -> Self {
        PortableMask(std::array::from_fn(|i| self.0[i] | o.0[i]))
    }
}

macro_rules! portable_op {
    ($trait:ident, $method:ident, $op:tt) => {
        impl<T: Real, const W: usize> $trait for Portable<T, W> {
            type Output = Self;
            #[inline(always)]
            fn $method(self, o: Self) -> Self {
                Portable(std::array::from_fn(|i| self.0[i] $op o.0[i]))
            }
        }
    };
}
portable_op!(Add, add, +);
portable_op!(Sub, sub, -);
portable_op!(Mul, mul, *);
portable_op!(Div, div, /);

const NATIVE_FMA: bool = cfg!(any(target_arch = "aarch64", target_feature = "fma"));

impl<T: Real, const W: usize> Vector for Portable<T, W> {
    type Scalar = T;
    type Mask = PortableMask<W>;
    const WIDTH: usize = W;
    #[inline(always)]
    fn splat(v: T) -> Self {
        Portable([v; W])
    }
    #[inline(always)]
    fn load(s: &[T]) -> Self {
        Portable(std::array::from_fn(|i| s[i]))
    }
    #[inline(always)]
    fn store(self, s: &mut [T]) {
        s[..W].copy_from_slice(&self.0);
    }
    #[inline(always)]
    fn mul_add(self, a: Self, b: Self) -> Self {
        Portable(std::array::from_fn(|i| {
            if NATIVE_FMA {
                self.0[i].fused(a.0[i], b.0[i])
            } else {
                self.0[i] * a.0[i] + b.0[i]
            }
        }))
    }
    #[inline(always)]
    fn abs(self) -> Self {
        Portable(self.0.map(|v| v.abs()))
    }
    #[inline(always)]
    fn max(self, o: Self) -> Self {
        Portable(std::array::from_fn(|i| {
            if self.0[i] > o.0[i] {
                self.0[i]
            } else {
                o.0[i]
            }
        }))
    }
    #[inline(always)]
    fn min(self, o: Self) -> Self {
        Portable(std::array::from_fn(|i| {
            if self.0[i] < o.0[i] {
                self.0[i]
            } else {
                o.0[i]
            }
        }))
    }
    #[inline(always)]
    fn le(self, o: Self) -> Self::Mask {
        PortableMask(std::array::from_fn(|i| self.0[i] <= o.0[i]))
    }
    #[inline(always)]
    fn ge(self, o: Self) -> Self::Mask {
        PortableMask(std::array::from_fn(|i| self.0[i] >= o.0[i]))
    }
    #[inline(always)]
    fn lt(self, o: Self) -> Self::Mask {
        PortableMask(std::array::from_fn(|i| self.0[i] < o.0[i]))
    }
    #[inline(always)]
    fn gt(self, o: Self) -> Self::Mask {
        PortableMask(std::array::from_fn(|i| self.0[i] > o.0[i]))
    }
    #[inline(always)]
    fn select(m: Self::Mask, a: Self, b: Self) -> Self {
        Portable(std::array::from_fn(
            |i| if m.0[i] { a.0[i] } else { b.0[i] },
        ))
    }
    #[inline(always)]
    fn any(m: Self::Mask) -> bool {
        m.0.iter().any(|&b| b)
    }
    #[inline(always)]
    fn all(m: Self::Mask) -> bool {
        m.0.iter().all(|&b| b)
    }
    #[inline(always)]
    fn same(a: Self::Mask, b: Self::Mask) -> bool {
        a.0 == b.0
    }
}

#[cfg(target_arch = "x86_64")]
pub use x86::{Avx2F32, Avx2F64, Avx512F32, Avx512F64};

#[cfg(target_arch = "x86_64")]
mod x86 {
    //! SAFETY (every `unsafe` block here): the intrinsics need AVX-512F (the `Avx512*`
    //! types) or AVX2 and FMA (the `Avx2*` types). Values of these types are only made
    //! inside the kernels that `CpuBackend::dispatch` (src/backend/cpu/mod.rs) runs under
    //! `#[target_feature]` for exactly those features, after run-time detection. Loads
    //! and stores are unaligned and go through slices whose length is checked first.

    use std::arch::x86_64::*;
    use std::ops::{Add, BitAnd, BitOr, Div, Mul, Sub};

    use super::Vector;

    /// A mask of up to 16 lanes, one bit each (AVX-512 `k` registers).
    #[derive(Clone, Copy, Debug)]
    pub struct Bits<T>(T);

    impl<T: BitAnd<Output = T>> BitAnd for Bits<T> {
        type Output = Self;
        #[inline(always)]
        fn bitand(self, o: Self) -> Self {
            Bits(self.0 & o.0)
        }
    }

    impl<T: BitOr<Output = T>> BitOr for Bits<T> {
        type Output = Self;
        #[inline(always)]
        fn bitor(self, o: Self) -> Self {
            Bits(self.0 | o.0)
        }
    }

    macro_rules! ops {
        ($ty:ident, $add:ident, $sub:ident, $mul:ident, $div:ident) => {
            impl Add for $ty {
                type Output = Self;
                #[inline(always)]
                fn add(self, o: Self) -> Self {
                    $ty(unsafe { $add(self.0, o.0) })
                }
            }
            impl Sub for $ty {
                type Output = Self;
                #[inline(always)]
                fn sub(self, o: Self) -> Self {
                    $ty(unsafe { $sub(self.0, o.0) })
                }
            }
            impl Mul for $ty {
                type Output = Self;
                #[inline(always)]
                fn mul(self, o: Self) -> Self {
                    $ty(unsafe { $mul(self.0, o.0) })
                }
            }
            impl Div for $ty {
                type Output = Self;
                #[inline(always)]
                fn div(self, o: Self) -> Self {
                    $ty(unsafe { $div(self.0, o.0) })
                }
            }
        };
    }

    /// 8 f64 lanes of AVX-512.
    #[derive(Clone, Copy, Debug)]
    pub struct Avx512F64(__m512d);
    /// 16 f32 lanes of AVX-512.
    #[derive(Clone, Copy, Debug)]
    pub struct Avx512F32(__m512);
    /// 4 f64 lanes of AVX2.
    #[derive(Clone, Copy, Debug)]
    pub struct Avx2F64(__m256d);
    /// 8 f32 lanes of AVX2.
    #[derive(Clone, Copy, Debug)]
    pub struct Avx2F32(__m256);

    ops!(
        Avx512F64,
        _mm512_add_pd,
        _mm512_sub_pd,
        _mm512_mul_pd,
        _mm512_div_pd
    );
    ops!(
        Avx512F32,
        _mm512_add_ps,
        _mm512_sub_ps,
        _mm512_mul_ps,
        _mm512_div_ps
    );
    ops!(
        Avx2F64,
        _mm256_add_pd,
        _mm256_sub_pd,
        _mm256_mul_pd,
        _mm256_div_pd
    );
    ops!(
        Avx2F32,
        _mm256_add_ps,
        _mm256_sub_ps,
        _mm256_mul_ps,
        _mm256_div_ps
    );

    macro_rules! avx512 {
        ($ty:ident, $t:ty, $w:literal, $k:ty, $set1:ident, $loadu:ident, $storeu:ident, $fmadd:ident,
         $abs:ident, $max:ident, $min:ident, $cmp:ident, $mask_cmp:ident, $blend:ident) => {
            impl Vector for $ty {
                type Scalar = $t;
                type Mask = Bits<$k>;
                const WIDTH: usize = $w;
                #[inline(always)]
                fn splat(v: $t) -> Self {
                    $ty(unsafe { $set1(v) })
                }
                #[inline(always)]
                fn load(s: &[$t]) -> Self {
                    let s = &s[..$w];
                    $ty(unsafe { $loadu(s.as_ptr()) })
                }
                #[inline(always)]
                fn store(self, s: &mut [$t]) {
                    let s = &mut s[..$w];
                    unsafe { $storeu(s.as_mut_ptr(), self.0) }
                }
                #[inline(always)]
                fn mul_add(self, a: Self, b: Self) -> Self {
                    $ty(unsafe { $fmadd(self.0, a.0, b.0) })
                }
                #[inline(always)]
                fn abs(self) -> Self {
                    $ty(unsafe { $abs(self.0) })
                }
                #[inline(always)]
                fn max(self, o: Self) -> Self {
                    // MAXPD returns the second operand unless the first is greater.
                    $ty(unsafe { $max(self.0, o.0) })
                }
                #[inline(always)]
                fn min(self, o: Self) -> Self {
                    $ty(unsafe { $min(self.0, o.0) })
                }
                #[inline(always)]
                fn le(self, o: Self) -> Self::Mask {
                    Bits(unsafe { $cmp::<_CMP_LE_OQ>(self.0, o.0) })
                }
                #[inline(always)]
                fn ge(self, o: Self) -> Self::Mask {
                    Bits(unsafe { $cmp::<_CMP_GE_OQ>(self.0, o.0) })
                }
                #[inline(always)]
                fn lt(self, o: Self) -> Self::Mask {
                    Bits(unsafe { $cmp::<_CMP_LT_OQ>(self.0, o.0) })
                }
                #[inline(always)]
                fn gt(self, o: Self) -> Self::Mask {
                    Bits(unsafe { $cmp::<_CMP_GT_OQ>(self.0, o.0) })
                }
                #[inline(always)]
                fn le_and(self, o: Self, m: Self::Mask) -> Self::Mask {
                    Bits(unsafe { $mask_cmp::<_CMP_LE_OQ>(m.0, self.0, o.0) })
                }
                #[inline(always)]
                fn select(m: Self::Mask, a: Self, b: Self) -> Self {
                    // Blend takes the second source where the mask bit is set.
                    $ty(unsafe { $blend(m.0, b.0, a.0) })
                }
                #[inline(always)]
                fn any(m: Self::Mask) -> bool {
                    m.0 != 0
                }
                #[inline(always)]
                fn all(m: Self::Mask) -> bool {
                    m.0 == <$k>::MAX
                }
                #[inline(always)]
                fn same(a: Self::Mask, b: Self::Mask) -> bool {
                    a.0 == b.0
                }
            }
        };
    }

    avx512!(
        Avx512F64,
        f64,
        8,
        u8,
        _mm512_set1_pd,
        _mm512_loadu_pd,
        _mm512_storeu_pd,
        _mm512_fmadd_pd,
        _mm512_abs_pd,
        _mm512_max_pd,
        _mm512_min_pd,
        _mm512_cmp_pd_mask,
        _mm512_mask_cmp_pd_mask,
        _mm512_mask_blend_pd
    );
    avx512!(
        Avx512F32,
        f32,
        16,
        u16,
        _mm512_set1_ps,
        _mm512_loadu_ps,
        _mm512_storeu_ps,
        _mm512_fmadd_ps,
        _mm512_abs_ps,
        _mm512_max_ps,
        _mm512_min_ps,
        _mm512_cmp_ps_mask,
        _mm512_mask_cmp_ps_mask,
        _mm512_mask_blend_ps
    );

    /// A mask as a vector of all-ones / all-zeros lanes (AVX2 comparisons).
    #[derive(Clone, Copy, Debug)]
    pub struct Lanes<V>(V);

    macro_rules! avx2 {
        ($ty:ident, $t:ty, $w:literal, $v:ty, $set1:ident, $loadu:ident, $storeu:ident, $fmadd:ident,
         $and:ident, $andnot:ident, $or:ident, $max:ident, $min:ident, $cmp:ident, $blendv:ident,
         $movemask:ident, $full:literal) => {
            impl BitAnd for Lanes<$v> {
                type Output = Self;
                #[inline(always)]
                fn bitand(self, o: Self) -> Self {
                    Lanes(unsafe { $and(self.0, o.0) })
                }
            }
            impl BitOr for Lanes<$v> {
                type Output = Self;
                #[inline(always)]
                fn bitor(self, o: Self) -> Self {
                    Lanes(unsafe { $or(self.0, o.0) })
                }
            }
            impl Vector for $ty {
                type Scalar = $t;
                type Mask = Lanes<$v>;
                const WIDTH: usize = $w;
                #[inline(always)]
                fn splat(v: $t) -> Self {
                    $ty(unsafe { $set1(v) })
                }
                #[inline(always)]
                fn load(s: &[$t]) -> Self {
                    let s = &s[..$w];
                    $ty(unsafe { $loadu(s.as_ptr()) })
                }
                #[inline(always)]
                fn store(self, s: &mut [$t]) {
                    let s = &mut s[..$w];
                    unsafe { $storeu(s.as_mut_ptr(), self.0) }
                }
                #[inline(always)]
                fn mul_add(self, a: Self, b: Self) -> Self {
                    $ty(unsafe { $fmadd(self.0, a.0, b.0) })
                }
                #[inline(always)]
                fn abs(self) -> Self {
                    // Clear the sign bit.
                    $ty(unsafe { $andnot($set1(-0.0), self.0) })
                }
                #[inline(always)]
                fn max(self, o: Self) -> Self {
                    $ty(unsafe { $max(self.0, o.0) })
                }
                #[inline(always)]
                fn min(self, o: Self) -> Self {
                    $ty(unsafe { $min(self.0, o.0) })
                }
                #[inline(always)]
                fn le(self, o: Self) -> Self::Mask {
                    Lanes(unsafe { $cmp::<_CMP_LE_OQ>(self.0, o.0) })
                }
                #[inline(always)]
                fn ge(self, o: Self) -> Self::Mask {
                    Lanes(unsafe { $cmp::<_CMP_GE_OQ>(self.0, o.0) })
                }
                #[inline(always)]
                fn lt(self, o: Self) -> Self::Mask {
                    Lanes(unsafe { $cmp::<_CMP_LT_OQ>(self.0, o.0) })
                }
                #[inline(always)]
                fn gt(self, o: Self) -> Self::Mask {
                    Lanes(unsafe { $cmp::<_CMP_GT_OQ>(self.0, o.0) })
                }
                #[inline(always)]
                fn select(m: Self::Mask, a: Self, b: Self) -> Self {
                    // BLENDV takes the second source where the mask's sign bit is set.
                    $ty(unsafe { $blendv(b.0, a.0, m.0) })
                }
                #[inline(always)]
                fn any(m: Self::Mask) -> bool {
                    unsafe { $movemask(m.0) != 0 }
                }
                #[inline(always)]
                fn all(m: Self::Mask) -> bool {
                    unsafe { $movemask(m.0) == $full }
                }
                #[inline(always)]
                fn same(a: Self::Mask, b: Self::Mask) -> bool {
                    unsafe { $movemask(a.0) == $movemask(b.0) }
                }
            }
        };
    }

    avx2!(
        Avx2F64,
        f64,
        4,
        __m256d,
        _mm256_set1_pd,
        _mm256_loadu_pd,
        _mm256_storeu_pd,
        _mm256_fmadd_pd,
        _mm256_and_pd,
        _mm256_andnot_pd,
        _mm256_or_pd,
        _mm256_max_pd,
        _mm256_min_pd,
        _mm256_cmp_pd,
        _mm256_blendv_pd,
        _mm256_movemask_pd,
        0xf
    );
    avx2!(
        Avx2F32,
        f32,
        8,
        __m256,
        _mm256_set1_ps,
        _mm256_loadu_ps,
        _mm256_storeu_ps,
        _mm256_fmadd_ps,
        _mm256_and_ps,
        _mm256_andnot_ps,
        _mm256_or_ps,
        _mm256_max_ps,
        _mm256_min_ps,
        _mm256_cmp_ps,
        _mm256_blendv_ps,
        _mm256_movemask_ps,
        0xff
    );
}
