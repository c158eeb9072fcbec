//! Store contents -> frames and numbers: learning curves as the paper drew them, per-seed
//! final performance, statistics and the per-seed audit. Nothing here re-runs anything.
pub mod stats;
