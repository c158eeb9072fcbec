//! The core's f32 multiply-add peak, measured in the same run as a benchmark.
//!
//! A throughput figure means little without the speed of the core it ran on, and on shared
//! hosts that speed is not fixed: on this project's 2-core VMs the same loop gave 67 and
//! 124 G multiply-adds/s twenty minutes apart (`scripts/fma-peak.c` agrees), and
//! `bench train` moved with it (Ant-v2 ~2,000 against ~3,270 steps/s). So `bench train`
//! measures this peak just before and just after its timed run and reports both: a figure
//! taken while the two disagree, or while the peak is low, was taken on a shared core.

use std::time::{Duration, Instant};

/// Independent FMA chains: enough to cover the latency of two FMA units (4 cycles x 2 x 3).
const CHAINS: usize = 24;
/// Iterations between clock reads.
const BLOCK: u64 = 1 << 20;

/// The factor and addend of every chain: `a <- a * B + C` stays finite and normal for
/// billions of iterations (it converges to `C / (1 - B)`).
const B: f32 = 0.999_999_9;
const C: f32 = 1e-7;

/// Multiply-adds per second of [`CHAINS`] chains of FMAs in the widest vectors the CPU has,
/// run for at least `min_time`; `None` without AVX-512 or AVX2+FMA (no fused vector
/// multiply-add to measure).
pub fn fma_peak(min_time: Duration) -> Option<f64> {
    #[cfg(target_arch = "x86_64")]
    {
        let lanes = if crate::nn::simd::has_avx512() {
            16
        } else if is_x86_feature_detected!("avx2") && is_x86_feature_detected!("fma") {
            8
        } else {
            return None;
        };
        let start = Instant::now();
        let mut acc = [0.0f32; CHAINS];
        let mut iterations = 0u64;
        while start.elapsed() < min_time {
            // SAFETY: the CPU has the features the kernel for `lanes` is compiled with.
            acc = unsafe { chains(lanes, acc, BLOCK) };
            iterations += BLOCK;
        }
        std::hint::black_box(acc);
        let macs = iterations as f64 * (CHAINS * lanes) as f64;
        Some(macs / start.elapsed().as_secs_f64())
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        let _ = min_time;
        None
    }
}

/// Runs `iterations` of `a <- a * B + C` on every chain, each lane of a chain starting at
/// `start[chain]`, and returns lane 0 of each chain.
///
/// # Safety
/// `lanes` is 16 on a CPU with AVX-512F, or 8 on one with AVX2 and FMA.
#[cfg(target_arch = "x86_64")]
unsafe fn chains(lanes: usize, start: [f32; CHAINS], iterations: u64) -> [f32; CHAINS] {
    // SAFETY: the caller's contract.
    unsafe {
        if lanes == 16 {
            chains_512(start, iterations)
        } else {
            chains_256(start, iterations)
        }
    }
}

/// [`chains`] in 16-lane vectors.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
fn chains_512(start: [f32; CHAINS], iterations: u64) -> [f32; CHAINS] {
    use std::arch::x86_64::*;
    let (b, c) = (_mm512_set1_ps(B), _mm512_set1_ps(C));
    let mut a = start.map(|x| _mm512_set1_ps(x));
    for _ in 0..iterations {
        for x in &mut a {
            *x = _mm512_fmadd_ps(*x, b, c);
        }
    }
    a.map(|x| _mm_cvtss_f32(_mm512_castps512_ps128(x)))
}

/// [`chains`] in 8-lane vectors, half the chains at a time (AVX2 has 16 registers).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
fn chains_256(start: [f32; CHAINS], iterations: u64) -> [f32; CHAINS] {
    use std::arch::x86_64::*;
    let (b, c) = (_mm256_set1_ps(B), _mm256_set1_ps(C));
    let mut out = start;
    for half in out.chunks_exact_mut(CHAINS / 2) {
        let mut a: [__m256; CHAINS / 2] = std::array::from_fn(|i| _mm256_set1_ps(half[i]));
        for _ in 0..iterations {
            for x in &mut a {
                *x = _mm256_fmadd_ps(*x, b, c);
            }
        }
        for (o, x) in half.iter_mut().zip(a) {
            *o = _mm_cvtss_f32(_mm256_castps256_ps128(x));
        }
    }
    out
}

#[cfg(all(test, target_arch = "x86_64"))]
mod tests {
    use super::*;

    /// The kernels really run every iteration: their chains end where scalar FMAs do.
    #[test]
    fn the_chains_compute_what_scalar_fmas_compute() {
        let start: [f32; CHAINS] = std::array::from_fn(|i| i as f32 - 7.5);
        let n = 1000;
        let want = start.map(|mut x| {
            for _ in 0..n {
                x = x.mul_add(B, C);
            }
            x
        });
        for lanes in [16, 8] {
            let supported = if lanes == 16 {
                crate::nn::simd::has_avx512()
            } else {
                is_x86_feature_detected!("avx2") && is_x86_feature_detected!("fma")
            };
            if supported {
                // SAFETY: checked just above.
                let got = unsafe { chains(lanes, start, n) };
                assert_eq!(
                    got.map(f32::to_bits),
                    want.map(f32::to_bits),
                    "{lanes} lanes"
                );
            }
        }
        assert_ne!(want, start, "the chains move");
    }
}
