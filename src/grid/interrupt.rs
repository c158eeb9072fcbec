//! Ctrl-C and SIGTERM (Slurm's time limit, `scancel`) as a flag the runs poll at their next
//! safe point (an epoch boundary), where they checkpoint and stop.

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};

/// A shared "stop at the next safe point" flag.
#[derive(Clone, Debug, Default)]
pub struct Interrupt(Arc<AtomicBool>);

impl Interrupt {
    /// A flag wired to SIGINT and SIGTERM. A second Ctrl-C while stopping exits at once
    /// (results already checkpointed stay valid; the newest epochs are lost).
    pub fn install() -> std::io::Result<Self> {
        let flag = Arc::new(AtomicBool::new(false));
        for sig in [signal_hook::consts::SIGINT, signal_hook::consts::SIGTERM] {
            signal_hook::flag::register_conditional_shutdown(sig, 130, Arc::clone(&flag))?;
            signal_hook::flag::register(sig, Arc::clone(&flag))?;
        }
        Ok(Interrupt(flag))
    }

    /// A flag no signal sets (library use, tests).
    pub fn manual() -> Self {
        Interrupt::default()
    }

    /// Requests a stop.
    pub fn trigger(&self) {
        self.0.store(true, Ordering::SeqCst);
    }

    /// True once a stop was requested.
    pub fn is_set(&self) -> bool {
        self.0.load(Ordering::SeqCst)
    }
}
