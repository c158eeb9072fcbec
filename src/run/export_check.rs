//! Test support shared by every trainer's export test: a short run, its policy exported and
//! replayed against its last record (beside `trained.rs`, which the agent interface imports).

use super::trained::{TrainedPolicy, assert_replays_record};
use super::{Agent, EpochRecord, MemorySink, RunSetup};

/// Test support for the trainers' export tests: trains `setup` for `epochs`, exports the
/// policy of its snapshot, and checks with [`assert_replays_record`] that the policy replays
/// the last epoch's evaluation; returns the trainer, the policy and that record.
pub(crate) fn train_export_and_replay<A: Agent>(
    setup: RunSetup<A::Config>,
    epochs: u32,
    what: &str,
) -> (A, TrainedPolicy, EpochRecord) {
    let mut t = A::start(setup).unwrap();
    let mut sink = MemorySink::default();
    t.train_to(epochs, &mut sink).unwrap();
    let p = A::trained_policy(&t.take_snapshot()).expect("the algorithm exports its policy");
    let rec = sink.records.pop().expect("a record per epoch");
    assert_replays_record(&p, &rec.eval_returns, &rec.eval_lengths, what);
    (t, p, rec)
}
