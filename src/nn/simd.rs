//! Run-time CPU dispatch for the element-wise kernels.
//!
//! The crate is compiled for baseline x86-64 (SSE2), so auto-vectorised loops use 4-lane
//! vectors. [`simd_dispatch!`] defines a function that runs the same (`#[inline(always)]`)
//! body compiled with AVX-512 (16 lanes) or AVX2 (8 lanes) when the CPU has it. No
//! floating-point contraction is enabled, and reductions use a fixed lane layout, so every
//! version computes bit-identical results.

/// `simd_dispatch!(pub(crate) fn name<T: Bound>(a: A, ...) => body_fn);` defines `name`, which calls
/// `body_fn` compiled with AVX-512 or AVX2 when available and as is otherwise. The body must
/// be `#[inline(always)]` so that it is compiled into each version. (`fn name(..)` without a
/// type parameter works the same.)
macro_rules! simd_dispatch {
    ($(#[$m:meta])* $vis:vis fn $name:ident $(<$T:ident : $B:path>)? ($($arg:ident : $ty:ty),* $(,)?) => $imp:ident) => {
        $(#[$m])*
        $vis fn $name$(<$T: $B>)?($($arg: $ty),*) {
            #[cfg(target_arch = "x86_64")]
            {
                #[target_feature(enable = "avx512f,avx512vl,avx512bw,avx512dq")]
                #[allow(clippy::too_many_arguments)]
                unsafe fn avx512$(<$T: $B>)?($($arg: $ty),*) {
                    $imp($($arg),*)
                }
                #[target_feature(enable = "avx2")]
                #[allow(clippy::too_many_arguments)]
                unsafe fn avx2$(<$T: $B>)?($($arg: $ty),*) {
                    $imp($($arg),*)
                }
                if $crate::nn::simd::has_avx512() {
                    // SAFETY: the CPU supports the features `avx512` is compiled with.
                    return unsafe { avx512($($arg),*) };
                }
                if std::arch::is_x86_feature_detected!("avx2") {
                    // SAFETY: the CPU supports AVX2, the only requirement of `avx2`.
                    return unsafe { avx2($($arg),*) };
                }
            }
            $imp($($arg),*)
        }
    };
}
pub(crate) use simd_dispatch;

/// Whether the CPU has the AVX-512 subsets the dispatched kernels are compiled with.
#[cfg(target_arch = "x86_64")]
#[inline]
pub(crate) fn has_avx512() -> bool {
    std::arch::is_x86_feature_detected!("avx512f")
        && std::arch::is_x86_feature_detected!("avx512vl")
        && std::arch::is_x86_feature_detected!("avx512bw")
        && std::arch::is_x86_feature_detected!("avx512dq")
}

/// The mask of the first `min(count, 16)` lanes of a 16-lane vector: the part of a vector
/// that lies inside a row, a column or a slice with `count` elements left.
#[inline(always)]
pub(crate) fn first_lanes(count: usize) -> u16 {
    if count >= 16 {
        0xffff
    } else {
        (1u16 << count) - 1
    }
}
