//! Frames and numbers -> figures and one self-contained HTML page; diffs between reports.
pub mod figure;
