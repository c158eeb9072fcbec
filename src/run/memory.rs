//! The replay memory (`memory.py`, ddpg-spec §9): a FIFO ring buffer of raw f32
//! transitions, sampled with replacement from all but the oldest and newest entry.

use rand::Rng;

/// A replay log that does not hold the transitions its snapshot says it covers.
#[derive(Debug, thiserror::Error)]
#[error("replay log holds {held} transitions, snapshot expects {expected}")]
pub struct LogMismatch {
    /// Transitions in the log.
    pub held: usize,
    /// Transitions the snapshot says were ever appended.
    pub expected: u64,
}

/// A minibatch of raw (unnormalised) transitions, row-major.
#[derive(Clone, Debug, Default)]
pub struct Batch {
    /// Observations before the step, `batch x obs_dim`.
    pub obs0: Vec<f32>,
    /// Actions in [-1, 1], `batch x act_dim`.
    pub actions: Vec<f32>,
    /// Rewards.
    pub rewards: Vec<f32>,
    /// Observations after the step.
    pub obs1: Vec<f32>,
    /// 1.0 where the step ended the episode as terminal, else 0.0.
    pub terminals: Vec<f32>,
}

/// Fixed-capacity ring buffers; once full the oldest entry is overwritten.
#[derive(Clone, Debug)]
pub struct ReplayMemory {
    capacity: usize,
    obs_dim: usize,
    act_dim: usize,
    start: usize,
    len: usize,
    total_added: u64,
    /// One row of `stride` floats per transition: `[obs0 | obs1 | action | reward |
    /// terminal]`. A sampled transition is then one contiguous run of cache lines, which the
    /// hardware prefetcher follows; stored as five parallel arrays (the original's layout),
    /// each transition was three scattered runs, and gathering an Ant-v2 batch from a
    /// cache-cold memory took 1.5-2.6x as long.
    rows: Vec<f32>,
    stride: usize,
}

/// An empty vector with room for `rows x width` values if the system grants it.
fn reserved(rows: usize, width: usize) -> Vec<f32> {
    let mut v = Vec::new();
    // Refused (or overflowing) reservations are not an error: `push` grows the vector instead.
    let _ = v.try_reserve_exact(rows.saturating_mul(width));
    v
}

impl ReplayMemory {
    /// Empty memory for `capacity` transitions. The whole capacity is reserved at once, so
    /// filling it never copies what is held. The reservation is address space, not memory: the
    /// system maps a page when it is first written, so a short run stays small. A capacity the
    /// system refuses to reserve falls back to growing on demand.
    ///
    /// (Grown on demand always, the vectors were copied at every doubling, each copy into
    /// freshly faulted pages; that was ~2 % of an Ant-v2 `bench train`.)
    pub fn new(capacity: usize, obs_dim: usize, act_dim: usize) -> Self {
        let stride = 2 * obs_dim + act_dim + 2;
        ReplayMemory {
            capacity,
            obs_dim,
            act_dim,
            start: 0,
            len: 0,
            total_added: 0,
            rows: reserved(capacity, stride),
            stride,
        }
    }

    /// Entries currently held.
    pub fn len(&self) -> usize {
        self.len
    }

    /// True before the first transition.
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// Transitions ever appended (the checkpoint log's length).
    pub fn total_added(&self) -> u64 {
        self.total_added
    }

    /// Appends one transition, overwriting the oldest when full.
    pub fn push(
        &mut self,
        obs0: &[f32],
        action: &[f32],
        reward: f32,
        obs1: &[f32],
        terminal: bool,
    ) {
        let t = if terminal { 1.0 } else { 0.0 };
        let i = if self.len < self.capacity {
            // Still filling: the slot is the next one in storage order (start == 0).
            self.rows.resize((self.len + 1) * self.stride, 0.0);
            self.len += 1;
            self.len - 1
        } else {
            let i = self.start;
            self.start = (self.start + 1) % self.capacity;
            i
        };
        let (d, a) = (self.obs_dim, self.act_dim);
        let row = &mut self.rows[i * self.stride..(i + 1) * self.stride];
        row[..d].copy_from_slice(obs0);
        row[d..2 * d].copy_from_slice(obs1);
        row[2 * d..2 * d + a].copy_from_slice(action);
        row[2 * d + a] = reward;
        row[2 * d + a + 1] = t;
        self.total_added += 1;
    }

    /// Draws `n` indices as NumPy's `random_integers(len - 2, size=n)` did: uniform on
    /// 1..=len-2 counted from the oldest entry, with replacement. Needs `len >= 3`.
    pub fn sample_indices(&self, rng: &mut impl Rng, n: usize, out: &mut Vec<usize>) {
        out.clear();
        let hi = self.len - 2;
        out.extend((0..n).map(|_| (self.start + rng.random_range(1..=hi)) % self.capacity));
    }

    /// Fills `batch` with `n` sampled transitions.
    pub fn sample(&self, rng: &mut impl Rng, n: usize, idx: &mut Vec<usize>, batch: &mut Batch) {
        self.sample_indices(rng, n, idx);
        self.gather(idx, batch);
    }

    /// Fills `batch` with `n` transitions drawn uniformly, with replacement, from all held (as
    /// Stable-Baselines3's `ReplayBuffer.sample`; SAC). Needs `len >= 1`.
    pub fn sample_uniform(
        &self,
        rng: &mut impl Rng,
        n: usize,
        idx: &mut Vec<usize>,
        batch: &mut Batch,
    ) {
        idx.clear();
        idx.extend((0..n).map(|_| rng.random_range(0..self.len)));
        self.gather(idx, batch);
    }

    /// Fills only `obs0` with `n` sampled observations (the sigma-adaptation batch).
    pub fn sample_obs(
        &self,
        rng: &mut impl Rng,
        n: usize,
        idx: &mut Vec<usize>,
        out: &mut Vec<f32>,
    ) {
        self.sample_indices(rng, n, idx);
        let d = self.obs_dim;
        out.clear();
        for &i in idx.iter() {
            out.extend_from_slice(&self.row(i)[..d]);
        }
    }

    fn gather(&self, idx: &[usize], b: &mut Batch) {
        let (d, a) = (self.obs_dim, self.act_dim);
        b.obs0.clear();
        b.actions.clear();
        b.rewards.clear();
        b.obs1.clear();
        b.terminals.clear();
        // The rows are scattered over a memory of up to a million transitions, so most are
        // cache misses: ask for a row's lines a few rows before copying it.
        for &i in idx.iter().take(PREFETCH_AHEAD) {
            self.prefetch_row(i);
        }
        for (j, &i) in idx.iter().enumerate() {
            if let Some(&ahead) = idx.get(j + PREFETCH_AHEAD) {
                self.prefetch_row(ahead);
            }
            let row = self.row(i);
            b.obs0.extend_from_slice(&row[..d]);
            b.obs1.extend_from_slice(&row[d..2 * d]);
            b.actions.extend_from_slice(&row[2 * d..2 * d + a]);
            b.rewards.push(row[2 * d + a]);
            b.terminals.push(row[2 * d + a + 1]);
        }
    }

    /// Transition `i`'s row.
    #[inline(always)]
    fn row(&self, i: usize) -> &[f32] {
        &self.rows[i * self.stride..(i + 1) * self.stride]
    }

    /// Hints the cache to load transition `i`.
    #[inline(always)]
    fn prefetch_row(&self, i: usize) {
        prefetch(self.row(i));
    }

    /// The transitions appended since the first `since` ones, oldest first, as columns
    /// (what a checkpoint adds to the replay log). Only those still held can be returned.
    pub fn appended_since(&self, since: u64) -> Batch {
        let new = (self.total_added - since).min(self.len as u64) as usize;
        let first = self.len - new;
        let idx: Vec<usize> = (first..self.len)
            .map(|k| (self.start + k) % self.capacity)
            .collect();
        let mut b = Batch::default();
        self.gather(&idx, &mut b);
        b
    }

    /// The memory of a resumed run: rebuilt from the replay log its snapshot covers, which
    /// must hold the last `min(total_added, capacity)` transitions.
    pub fn resume(
        capacity: usize,
        obs_dim: usize,
        act_dim: usize,
        log: &Batch,
        total_added: u64,
    ) -> Result<Self, LogMismatch> {
        if log.rewards.len() as u64 != total_added.min(capacity as u64) {
            return Err(LogMismatch {
                held: log.rewards.len(),
                expected: total_added,
            });
        }
        Ok(Self::from_log(capacity, obs_dim, act_dim, log, total_added))
    }

    /// Rebuilds a memory from its log: every transition ever appended, oldest first, as
    /// columns (only the last `capacity` matter).
    fn from_log(
        capacity: usize,
        obs_dim: usize,
        act_dim: usize,
        log: &Batch,
        total_added: u64,
    ) -> Self {
        let mut m = ReplayMemory::new(capacity, obs_dim, act_dim);
        let n = log.rewards.len();
        for k in 0..n {
            m.push(
                &log.obs0[k * obs_dim..(k + 1) * obs_dim],
                &log.actions[k * act_dim..(k + 1) * act_dim],
                log.rewards[k],
                &log.obs1[k * obs_dim..(k + 1) * obs_dim],
                log.terminals[k] != 0.0,
            );
        }
        m.total_added = total_added;
        m
    }
}

/// Rows requested ahead of the one being copied by [`ReplayMemory::sample`].
const PREFETCH_AHEAD: usize = 4;

/// A prefetch hint for every cache line of `x` (a no-op off x86-64).
#[inline(always)]
fn prefetch(x: &[f32]) {
    #[cfg(target_arch = "x86_64")]
    {
        use std::arch::x86_64::{_MM_HINT_T0, _mm_prefetch};
        let p = x.as_ptr_range();
        let mut at = p.start as usize & !63;
        while at < p.end as usize {
            // SAFETY: a prefetch never faults and reads nothing architecturally.
            unsafe { _mm_prefetch::<_MM_HINT_T0>(at as *const i8) };
            at += 64;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    fn filled(cap: usize, n: usize) -> ReplayMemory {
        let mut m = ReplayMemory::new(cap, 1, 1);
        for k in 0..n {
            let x = k as f32;
            m.push(&[x], &[x], x, &[x + 0.5], false);
        }
        m
    }

    #[test]
    fn never_samples_the_oldest_or_newest() {
        let m = filled(100, 50);
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(1);
        let mut idx = Vec::new();
        let mut seen = [false; 50];
        for _ in 0..200 {
            m.sample_indices(&mut rng, 128, &mut idx);
            for &i in &idx {
                seen[i] = true;
            }
        }
        assert!(!seen[0] && !seen[49]);
        assert!(seen[1..49].iter().all(|&s| s), "every middle entry drawn");
    }

    #[test]
    fn a_sampled_transition_keeps_its_fields_together() {
        let mut m = ReplayMemory::new(50, 3, 2);
        for k in 0..80u32 {
            let x = k as f32;
            m.push(
                &[x, x, x],
                &[-x, -x],
                10.0 * x,
                &[x + 0.5; 3],
                k.is_multiple_of(3),
            );
        }
        let (mut b, mut idx) = (Batch::default(), Vec::new());
        m.sample(
            &mut rand_chacha::ChaCha8Rng::seed_from_u64(5),
            64,
            &mut idx,
            &mut b,
        );
        for j in 0..64 {
            let x = b.obs0[3 * j];
            assert!((31.0..=78.0).contains(&x), "{x}");
            assert_eq!(&b.obs0[3 * j..3 * j + 3], &[x; 3]);
            assert_eq!(&b.obs1[3 * j..3 * j + 3], &[x + 0.5; 3]);
            assert_eq!(&b.actions[2 * j..2 * j + 2], &[-x; 2]);
            assert_eq!(b.rewards[j], 10.0 * x);
            assert_eq!(
                b.terminals[j],
                if (x as u32).is_multiple_of(3) {
                    1.0
                } else {
                    0.0
                }
            );
        }
    }

    #[test]
    fn filling_never_moves_what_is_held() {
        let mut m = ReplayMemory::new(1000, 3, 2);
        m.push(&[1.0; 3], &[1.0; 2], 1.0, &[1.0; 3], false);
        let rows = m.rows.as_ptr();
        for k in 0..1500 {
            let x = k as f32;
            m.push(&[x; 3], &[x; 2], x, &[x; 3], false);
        }
        assert_eq!(m.rows.as_ptr(), rows);
    }

    #[test]
    fn a_capacity_too_large_to_reserve_still_works() {
        let mut m = ReplayMemory::new(usize::MAX / 4, 3, 2);
        for k in 0..10 {
            let x = k as f32;
            m.push(&[x; 3], &[x; 2], x, &[x; 3], k == 9);
        }
        let (mut b, mut idx) = (Batch::default(), Vec::new());
        m.sample(
            &mut rand_chacha::ChaCha8Rng::seed_from_u64(4),
            8,
            &mut idx,
            &mut b,
        );
        assert!(
            b.obs0.iter().all(|&x| (1.0..=8.0).contains(&x)),
            "{:?}",
            b.obs0
        );
    }

    #[test]
    fn ring_overwrites_oldest_and_counts_from_it() {
        let m = filled(10, 25);
        assert_eq!(m.len(), 10);
        // Oldest held is 15, newest 24: indices count from 15, so 15 and 24 are excluded.
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(2);
        let mut b = Batch::default();
        let mut idx = Vec::new();
        for _ in 0..50 {
            m.sample(&mut rng, 64, &mut idx, &mut b);
            assert!(
                b.obs0.iter().all(|&x| (16.0..=23.0).contains(&x)),
                "{:?}",
                b.obs0
            );
        }
    }

    #[test]
    fn log_round_trip_rebuilds_the_same_memory() {
        let m = filled(10, 25);
        let log = filled(100, 25).appended_since(0);
        let r = ReplayMemory::from_log(10, 1, 1, &log, 25);
        let (mut a, mut b) = (Batch::default(), Batch::default());
        let mut idx = Vec::new();
        m.sample(
            &mut rand_chacha::ChaCha8Rng::seed_from_u64(3),
            32,
            &mut idx,
            &mut a,
        );
        r.sample(
            &mut rand_chacha::ChaCha8Rng::seed_from_u64(3),
            32,
            &mut idx,
            &mut b,
        );
        assert_eq!(a.obs0, b.obs0);
        assert_eq!(a.obs1, b.obs1);
        assert_eq!(
            m.appended_since(20).rewards,
            vec![20.0, 21.0, 22.0, 23.0, 24.0]
        );
    }
}
