//! Ctrl-C and SIGTERM (Slurm's time limit, `scancel`), and `grid run --stop-after`'s deadline,
//! as a flag the runs poll at their next safe point (an epoch boundary), where they checkpoint
//! and stop.

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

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

    /// A flag wired to SIGINT and SIGTERM for a batch task (`wsrl grid run-one` under Slurm):
    /// every signal only sets the flag, a second one included. Slurm may send SIGTERM twice (an
    /// early `--signal` warning, then the time limit) and follows with SIGKILL after its
    /// `KillWait`: that, not a second SIGTERM, is the hard stop, so the epoch in progress gets
    /// every second there is to reach its checkpoint.
    pub fn install_batch() -> std::io::Result<Self> {
        let flag = Arc::new(AtomicBool::new(false));
        for sig in [signal_hook::consts::SIGINT, signal_hook::consts::SIGTERM] {
            signal_hook::flag::register(sig, Arc::clone(&flag))?;
        }
        Ok(Interrupt(flag))
    }

    /// A flag no signal sets (library use, tests).
    pub fn manual() -> Self {
        Interrupt::default()
    }

    /// Requests a stop once `after` has passed, as Ctrl-C would (`grid run --stop-after`: a
    /// session's end that leaves every running run checkpointed). The returned flag says
    /// whether the deadline, rather than a signal, stopped the grid.
    pub fn trigger_after(&self, after: Duration) -> Arc<AtomicBool> {
        let (stop, fired) = (self.clone(), Arc::new(AtomicBool::new(false)));
        let flag = Arc::clone(&fired);
        // Detached: it only sleeps, and the process ends with the grid whichever comes first.
        std::thread::spawn(move || {
            std::thread::sleep(after);
            if !stop.is_set() {
                flag.store(true, Ordering::SeqCst);
                stop.trigger();
            }
        });
        fired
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
