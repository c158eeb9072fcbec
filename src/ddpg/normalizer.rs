//! Running mean/std observation normalisation (`mpi_running_mean_std.py`, ddpg-spec §3).

use crate::nn::simd::{first_lanes, simd_dispatch};
use serde::{Deserialize, Serialize};

/// Running statistics in f64 with the original's prior (sum 0, sumsq 0.01, count 0.01), and
/// the f32 mean/std derived from them, refreshed after every update.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ObsNormalizer {
    sum: Vec<f64>,
    sumsq: Vec<f64>,
    count: f64,
    clip: f32,
    enabled: bool,
    #[serde(skip)]
    mean: Vec<f32>,
    #[serde(skip)]
    std: Vec<f32>,
}

impl ObsNormalizer {
    /// Fresh statistics for `dim`-dimensional observations, clipping normalised values to
    /// `[-clip, clip]`; when `enabled` is false, [`ObsNormalizer::normalize`] only casts.
    pub fn new(dim: usize, clip: f64, enabled: bool) -> Self {
        let mut n = ObsNormalizer {
            sum: vec![0.0; dim],
            sumsq: vec![0.01; dim],
            count: 0.01,
            clip: clip as f32,
            enabled,
            mean: Vec::new(),
            std: Vec::new(),
        };
        n.refresh();
        n
    }

    /// Recomputes the cached f32 mean/std (after deserialising, or after an update).
    pub fn refresh(&mut self) {
        // As TF did: mean and E[x^2] computed in f64, cast to f32, variance floored at 0.01.
        let d = self.sum.len();
        self.mean.resize(d, 0.0);
        self.std.resize(d, 0.0);
        for i in 0..d {
            let m = (self.sum[i] / self.count) as f32;
            self.mean[i] = m;
            self.std[i] = ((self.sumsq[i] / self.count) as f32 - m * m)
                .max(0.01)
                .sqrt();
        }
    }

    /// Adds one observation to the statistics (the obs0 of each stored training transition).
    pub fn update(&mut self, obs: &[f32]) {
        for ((s, q), &x) in self.sum.iter_mut().zip(&mut self.sumsq).zip(obs) {
            let x = f64::from(x);
            *s += x;
            *q += x * x;
        }
        self.count += 1.0;
        self.refresh();
    }

    /// Writes clip((obs - mean) / std) for a batch of row-major observations.
    pub fn normalize(&self, obs: &[f32], out: &mut [f32]) {
        if !self.enabled {
            out.copy_from_slice(obs);
            return;
        }
        assert_eq!(obs.len(), out.len(), "normalize: lengths");
        #[cfg(target_arch = "x86_64")]
        if crate::nn::simd::has_avx512() {
            // SAFETY: the CPU has AVX-512F; `obs` and `out` are as long as each other.
            return unsafe {
                avx512::normalize(
                    &self.mean,
                    &self.std,
                    self.clip,
                    obs.as_ptr(),
                    out.as_mut_ptr(),
                    obs.len(),
                )
            };
        }
        normalize_rows(&self.mean, &self.std, self.clip, obs, out);
    }

    /// Normalises a batch of row-major observations in place.
    pub fn normalize_in_place(&self, obs: &mut [f32]) {
        if !self.enabled {
            return;
        }
        #[cfg(target_arch = "x86_64")]
        if crate::nn::simd::has_avx512() {
            let p = obs.as_mut_ptr();
            // SAFETY: the CPU has AVX-512F; reading and writing the same slice is allowed.
            return unsafe { avx512::normalize(&self.mean, &self.std, self.clip, p, p, obs.len()) };
        }
        normalize_rows_in_place(&self.mean, &self.std, self.clip, obs);
    }

    /// Current mean (f32, as the networks see it).
    pub fn mean(&self) -> &[f32] {
        &self.mean
    }

    /// Current standard deviation (>= 0.1).
    pub fn std(&self) -> &[f32] {
        &self.std
    }
}

#[inline(always)]
fn normalize_rows_impl(mean: &[f32], std: &[f32], clip: f32, obs: &[f32], out: &mut [f32]) {
    let d = mean.len();
    for (row_in, row_out) in obs.chunks_exact(d).zip(out.chunks_exact_mut(d)) {
        for (((o, &x), &m), &s) in row_out.iter_mut().zip(row_in).zip(mean).zip(std) {
            *o = ((x - m) / s).clamp(-clip, clip);
        }
    }
}

#[inline(always)]
fn normalize_rows_in_place_impl(mean: &[f32], std: &[f32], clip: f32, obs: &mut [f32]) {
    let d = mean.len();
    for row in obs.chunks_exact_mut(d) {
        for ((x, &m), &s) in row.iter_mut().zip(mean).zip(std) {
            *x = ((*x - m) / s).clamp(-clip, clip);
        }
    }
}

simd_dispatch!(
    /// The normalisation of [`ObsNormalizer::normalize`] in the widest vectors the CPU has.
    fn normalize_rows(mean: &[f32], std: &[f32], clip: f32, obs: &[f32], out: &mut [f32])
        => normalize_rows_impl
);

simd_dispatch!(
    /// In place, as [`normalize_rows`].
    fn normalize_rows_in_place(mean: &[f32], std: &[f32], clip: f32, obs: &mut [f32])
        => normalize_rows_in_place_impl
);

/// The normalisation in AVX-512 registers, a row at a time, its last partial vector
/// masked.
///
/// # Why by hand
/// The compiled loop covers a row sixteen lanes at a time but leaves the rest of the row to
/// scalar code: 15 of Ant-v2's 111 entries, each a scalar division. A masked vector does them
/// at once. The operations are the same (a true division, correctly rounded like the scalar
/// one, then the clamp), so the bits are too.
#[cfg(target_arch = "x86_64")]
mod avx512 {
    use super::first_lanes;
    use std::arch::x86_64::*;

    /// `dst[k] = clamp((src[k] - mean[k % d]) / std[k % d], -clip, clip)` for `k < len`,
    /// `d = mean.len()`. `src` may be `dst`.
    ///
    /// # Safety
    /// AVX-512F; `src` and `dst` address `len` floats, `len` a multiple of `d`, and `std`
    /// is as long as `mean`.
    #[target_feature(enable = "avx512f")]
    pub(super) unsafe fn normalize(
        mean: &[f32],
        std: &[f32],
        clip: f32,
        src: *const f32,
        dst: *mut f32,
        len: usize,
    ) {
        let d = mean.len();
        assert!(
            std.len() == d && d > 0 && len.is_multiple_of(d),
            "normalize: lengths"
        );
        let (lo, hi) = (_mm512_set1_ps(-clip), _mm512_set1_ps(clip));
        for r in (0..len).step_by(d) {
            for c in (0..d).step_by(16) {
                let k = first_lanes(d - c);
                // SAFETY: the mask keeps every access inside row `r` and inside `mean`/`std`.
                unsafe {
                    let x = _mm512_maskz_loadu_ps(k, src.add(r + c));
                    let m = _mm512_maskz_loadu_ps(k, mean.as_ptr().add(c));
                    let s = _mm512_mask_loadu_ps(_mm512_set1_ps(1.0), k, std.as_ptr().add(c));
                    let y = _mm512_div_ps(_mm512_sub_ps(x, m), s);
                    // `f32::clamp` keeps a NaN; max/min return their second operand then.
                    let y = _mm512_min_ps(hi, _mm512_max_ps(lo, y));
                    _mm512_mask_storeu_ps(dst.add(r + c), k, y);
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn prior_is_mean_zero_std_one() {
        let n = ObsNormalizer::new(3, 5.0, true);
        assert_eq!(n.mean(), &[0.0; 3]);
        assert_eq!(n.std(), &[1.0; 3]);
    }

    #[test]
    fn std_is_floored_and_values_clipped() {
        let mut n = ObsNormalizer::new(1, 5.0, true);
        for _ in 0..1000 {
            n.update(&[2.0]);
        }
        // Constant input: variance -> 0, floored at 0.01, so std = 0.1.
        assert!((n.std()[0] - 0.1).abs() < 1e-3, "{}", n.std()[0]);
        let mut out = [0.0];
        n.normalize(&[100.0], &mut out);
        assert_eq!(out[0], 5.0);
    }

    #[test]
    fn every_dispatched_path_gives_the_generic_bits() {
        for d in [1, 15, 16, 17, 111] {
            let mut n = ObsNormalizer::new(d, 5.0, true);
            for k in 0..40 {
                let x: Vec<f32> = (0..d)
                    .map(|i| ((k * 31 + i * 17) % 23) as f32 * 0.37 - 3.0)
                    .collect();
                n.update(&x);
            }
            let obs: Vec<f32> = (0..7 * d)
                .map(|i| ((i * 7919) % 1013) as f32 / 23.0 - 20.0)
                .chain([f32::NAN, -0.0, f32::INFINITY].into_iter().cycle().take(d))
                .collect();
            let mut want = vec![0.0; obs.len()];
            normalize_rows_impl(&n.mean, &n.std, n.clip, &obs, &mut want);
            let mut out = vec![0.0; obs.len()];
            n.normalize(&obs, &mut out);
            let mut in_place = obs.clone();
            n.normalize_in_place(&mut in_place);
            let bits = |v: &[f32]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
            assert_eq!(bits(&out), bits(&want), "d = {d}");
            assert_eq!(bits(&in_place), bits(&want), "d = {d} in place");
        }
    }

    #[test]
    fn matches_the_formula_on_a_sequence() {
        let mut n = ObsNormalizer::new(2, 5.0, true);
        let xs = [[1.0f32, -2.0], [3.0, 0.5], [-1.0, 4.0]];
        for x in &xs {
            n.update(x);
        }
        let count = 0.01 + 3.0;
        let s0: f64 = xs.iter().map(|x| f64::from(x[0])).sum();
        let q0: f64 = 0.01 + xs.iter().map(|x| f64::from(x[0]).powi(2)).sum::<f64>();
        let m = (s0 / count) as f32;
        let sd = ((q0 / count) as f32 - m * m).max(0.01).sqrt();
        assert_eq!(n.mean()[0], m);
        assert_eq!(n.std()[0], sd);
    }
}
