//! Run-time CPU dispatch for the element-wise kernels.
//!
//! The crate is compiled for baseline x86-64 (SSE2), so auto-vectorised loops use 4-lane
//! vectors. [`avx2_dispatch!`] defines a function that runs the same (`#[inline(always)]`)
//! body compiled with AVX2 when the CPU has it, which doubles the vector width. No
//! floating-point contraction is enabled, and reductions use a fixed lane layout, so both
//! versions compute bit-identical results.

/// `avx2_dispatch!(pub(crate) fn name<T>(a: A, ...) => body_fn);` defines `name`, which calls
/// `body_fn` compiled with AVX2 when available and as is otherwise. The body must be
/// `#[inline(always)]` so that it is compiled into each version.
macro_rules! avx2_dispatch {
    ($(#[$m:meta])* $vis:vis fn $name:ident <$T:ident> ($($arg:ident : $ty:ty),* $(,)?) => $imp:ident) => {
        $(#[$m])*
        $vis fn $name<$T: $crate::nn::gemm::Real>($($arg: $ty),*) {
            #[cfg(target_arch = "x86_64")]
            {
                #[target_feature(enable = "avx2")]
                #[allow(clippy::too_many_arguments)]
                unsafe fn avx2<$T: $crate::nn::gemm::Real>($($arg: $ty),*) {
                    $imp($($arg),*)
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
pub(crate) use avx2_dispatch;
