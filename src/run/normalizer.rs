//! Running mean/std observation normalisation (`mpi_running_mean_std.py`, ddpg-spec §3), and
//! `VecNormalize`'s formula with fixed statistics ([`normalize_mean_var`]).

use crate::nn::simd::simd_dispatch;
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

    /// A normaliser with fixed f32 `mean` and `std`, as a trained policy ships them: for
    /// evaluation only (it keeps no statistics to update).
    pub fn from_mean_std(mean: Vec<f32>, std: Vec<f32>, clip: f32, enabled: bool) -> Self {
        ObsNormalizer {
            sum: Vec::new(),
            sumsq: Vec::new(),
            count: 0.0,
            clip,
            enabled,
            mean,
            std,
        }
    }

    /// Normalised values are clipped to `[-clip, clip]`.
    pub fn clip(&self) -> f32 {
        self.clip
    }

    /// Whether observations are normalised (else only cast).
    pub fn enabled(&self) -> bool {
        self.enabled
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
        normalize_rows(&self.mean, &self.std, self.clip, obs, out);
    }

    /// Normalises a batch of row-major observations in place.
    pub fn normalize_in_place(&self, obs: &mut [f32]) {
        if !self.enabled {
            return;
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

/// `VecNormalize`'s observation normalisation (Stable-Baselines3, one env) with fixed
/// statistics: `clip((obs - mean) / sqrt(var + eps), ±clip)` in f64, then cast to f32. PPO's
/// normaliser (`ppo::normalize`) and a PPO policy file's replay both call it, so the two
/// cannot round differently.
pub fn normalize_mean_var(
    obs: &[f64],
    mean: &[f64],
    var: &[f64],
    clip: f64,
    eps: f64,
    out: &mut [f32],
) {
    for (((y, &x), &m), &v) in out.iter_mut().zip(obs).zip(mean).zip(var) {
        *y = ((x - m) / (v + eps).sqrt()).clamp(-clip, clip) as f32;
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
