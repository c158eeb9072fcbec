//! `wsrl diff A B`: what a change of code (or platform) did to every number of a study.
//!
//! A and B are stores or report folders; each is read into a [`Side`] through the
//! [`DiffInput`] it is ([`input::open`] decides), and [`diff`] compares the two:
//!
//! - per cell (matched by spec hash) and seed: identical (every value of every epoch's record
//!   equal, wall-clock time aside, and the final parameter digests equal when both sides have
//!   them), changed (the first epoch where the records part, the fields that differ there, the
//!   largest difference of eval return), only in A, only in B;
//! - per cell: the change of final performance (mean and IQM of the per-seed mean eval return
//!   over the last 100 epochs) with Welch's t-test and a permutation test across seeds, and a
//!   verdict ([`compare::VERDICT_RULE`]);
//! - a headline naming the code versions, MuJoCo versions and platforms compared, and what
//!   can explain a bit change ([`Attribution`]: same clean commit on another CPU can only be
//!   the platform).
//!
//! [`render`] writes the terminal table and the HTML page.
//!
//! This is its own stage rather than a part of `report`: it reads stores and report folders
//! alike and only borrows the report's chart drawing ([`crate::report::figure`]).
pub mod attribution;
pub mod compare;
pub mod input;
pub mod render;

pub use attribution::{Attribution, attribute};
pub use compare::{
    ALPHA, CellDiff, Diff, FINAL_WINDOW, FinalStats, Headline, ReproductionChange, SeedDiff,
    SeedStatus, Verdict, diff,
};
pub use input::{
    DiffInput, InputError, InputKind, Provenance, REPORT_FILE, REPORT_KEY, ReportInput, Side,
    SideCell, SideRun, SideVerdict, StoreInput, epoch_fingerprint, open, records_digest,
};

#[cfg(test)]
mod tests;
