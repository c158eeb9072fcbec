//! The run's random streams: one ChaCha8 stream per purpose, all derived from the run seed,
//! so adding a draw in one place never shifts the draws of another.

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

/// The seed the original runs used for seed index `i` (`72314 + 347 i`, MPI rank 0).
pub fn original_seed(index: u32) -> u64 {
    72314 + 347 * u64::from(index)
}

/// What a stream is for; its discriminant is the ChaCha stream id.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[repr(u64)]
pub enum Purpose {
    /// Initial weights of actor and critic.
    Init = 1,
    /// Replay minibatch indices (training and sigma-adaptation batches).
    Replay = 2,
    /// Parameter-noise perturbations.
    Noise = 3,
    /// Reset noise of the training env.
    TrainEnv = 4,
    /// Reset noise of the evaluation env.
    EvalEnv = 5,
    /// A stochastic policy's draws inside its updates (SAC's reparameterised actions).
    Update = 6,
}

/// Creates the stream for `purpose` from the run seed.
pub fn stream(seed: u64, purpose: Purpose) -> ChaCha8Rng {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    rng.set_stream(purpose as u64);
    rng
}

/// A stream's position, enough to continue it exactly after a checkpoint.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct StreamPos {
    /// ChaCha word position (u128 as two halves, for portable serialisation).
    pub word_pos_hi: u64,
    /// Low half of the word position.
    pub word_pos_lo: u64,
}

/// Saves a stream's position.
pub fn save(rng: &ChaCha8Rng) -> StreamPos {
    let w = rng.get_word_pos();
    StreamPos {
        word_pos_hi: (w >> 64) as u64,
        word_pos_lo: w as u64,
    }
}

/// Recreates a stream of `purpose` at a saved position.
pub fn restore(seed: u64, purpose: Purpose, pos: StreamPos) -> ChaCha8Rng {
    let mut rng = stream(seed, purpose);
    rng.set_word_pos((u128::from(pos.word_pos_hi) << 64) | u128::from(pos.word_pos_lo));
    rng
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::Rng;

    #[test]
    fn original_seeds_match_the_logs() {
        assert_eq!(original_seed(0), 72314);
        assert_eq!(original_seed(3), 73355);
        assert_eq!(original_seed(7), 74743);
    }

    #[test]
    fn restored_stream_continues_exactly() {
        let mut a = stream(5, Purpose::Replay);
        for _ in 0..37 {
            a.random::<u32>();
        }
        let mut b = restore(5, Purpose::Replay, save(&a));
        for _ in 0..100 {
            assert_eq!(a.random::<u64>(), b.random::<u64>());
        }
    }

    #[test]
    fn purposes_give_different_streams() {
        let mut a = stream(5, Purpose::Replay);
        let mut b = stream(5, Purpose::Noise);
        assert_ne!(a.random::<u64>(), b.random::<u64>());
    }
}
