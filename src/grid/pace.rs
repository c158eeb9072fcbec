//! How a started run is doing and when it should end, for `grid status`: a 3000-epoch Humanoid
//! run takes hours, and the one watching it wants its latest evaluation and its own recent
//! pace (evaluation episodes lengthen as it learns, so the start's pace says little).

use crate::run::EpochRecord;
use crate::spec::Cell;
use crate::store::Store;

/// Epochs behind a run's recent pace.
pub const RECENT_EPOCHS: usize = 100;

/// Where a started run stands by its persisted records.
#[derive(Clone, Debug, PartialEq)]
pub struct RunPace {
    /// The last persisted epoch.
    pub epoch: u32,
    /// Its evaluation return (mean over the evaluation episodes).
    pub eval_return: f64,
    /// Its evaluation episodes' mean length (the time limit when the robot stays up).
    pub eval_length: f64,
    /// Wall seconds per epoch over the last [`RECENT_EPOCHS`] persisted epochs (or fewer).
    pub secs_per_epoch: f64,
    /// The epochs that pace is taken over.
    pub pace_epochs: usize,
    /// Wall seconds the epochs left would take at that pace.
    pub secs_left: f64,
}

/// The pace of run `seed_index` of `cell`, from its records; `None` before its first
/// persisted epoch (or if they cannot be read: `grid status` shows the state alone).
pub fn run_pace(store: &Store, cell: &Cell, seed_index: u32) -> Option<RunPace> {
    let records = store.read_records(&cell.hash, seed_index).ok()?;
    pace_of(&records, cell.epochs)
}

/// [`run_pace`] of `records` for a run of `epochs` epochs.
fn pace_of(records: &[EpochRecord], epochs: u32) -> Option<RunPace> {
    let last = records.last()?;
    let k = records.len().min(RECENT_EPOCHS);
    let before = records
        .len()
        .checked_sub(k + 1)
        .map_or(0.0, |i| records[i].wall_s);
    let secs_per_epoch = (last.wall_s - before) / k as f64;
    let lengths = &last.eval_lengths;
    let eval_length = if lengths.is_empty() {
        0.0
    } else {
        lengths.iter().map(|&l| f64::from(l)).sum::<f64>() / lengths.len() as f64
    };
    Some(RunPace {
        epoch: last.epoch,
        eval_return: last.eval_return,
        eval_length,
        secs_per_epoch,
        pace_epochs: k,
        secs_left: secs_per_epoch * f64::from(epochs.saturating_sub(last.epoch)),
    })
}

impl std::fmt::Display for RunPace {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "epoch {}: eval return {:.1} (episodes {:.0} steps)",
            self.epoch, self.eval_return, self.eval_length
        )?;
        if self.secs_left > 0.0 {
            write!(
                f,
                "; {:.2} s an epoch over the last {}, so {} left at that pace",
                self.secs_per_epoch,
                self.pace_epochs,
                crate::store::error::human_age(self.secs_left.round() as u64)
            )?;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn record(epoch: u32, wall_s: f64, lengths: Vec<u32>) -> EpochRecord {
        EpochRecord {
            epoch,
            step: u64::from(epoch) * 1000,
            eval_return: f64::from(epoch),
            eval_returns: vec![f64::from(epoch); lengths.len()],
            eval_lengths: lengths,
            rollout_return: 0.0,
            rollout_episodes: 0,
            actor_loss: 0.0,
            critic_loss: 0.0,
            q_mean: 0.0,
            diagnostics: Default::default(),
            wall_s,
        }
    }

    #[test]
    fn pace_is_the_recent_epochs_not_the_whole_run() {
        // 200 epochs: 1 s each for the first 100, 3 s each for the last 100.
        let records: Vec<_> = (1..=200u32)
            .map(|e| {
                let wall = if e <= 100 {
                    f64::from(e)
                } else {
                    100.0 + 3.0 * f64::from(e - 100)
                };
                record(e, wall, vec![100, 300])
            })
            .collect();
        let p = pace_of(&records, 1000).unwrap();
        assert_eq!(p.epoch, 200);
        assert_eq!(p.pace_epochs, RECENT_EPOCHS);
        assert!((p.secs_per_epoch - 3.0).abs() < 1e-12);
        assert!((p.secs_left - 3.0 * 800.0).abs() < 1e-9);
        assert!((p.eval_length - 200.0).abs() < 1e-12);
        assert_eq!(p.eval_return, 200.0);
    }

    #[test]
    fn a_short_run_paces_by_what_it_has_and_a_done_one_has_nothing_left() {
        let records: Vec<_> = (1..=4u32)
            .map(|e| record(e, 2.0 * f64::from(e), vec![50]))
            .collect();
        let p = pace_of(&records, 4).unwrap();
        assert_eq!(p.pace_epochs, 4);
        assert!((p.secs_per_epoch - 2.0).abs() < 1e-12);
        assert_eq!(p.secs_left, 0.0);
        assert!(!p.to_string().contains("left"));
        assert!(pace_of(&[], 10).is_none());
    }
}
