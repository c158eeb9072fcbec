//! Progress display: an overall bar with ETA (in env steps) and one line per active run on a
//! terminal; elsewhere (a log, a pipe, CI) one line per run that ends, with the same ETA, so a
//! long grid is never silent.

use indicatif::{MultiProgress, ProgressBar, ProgressDrawTarget, ProgressStyle};

/// The grid's progress bars; hidden when stderr is not a terminal or `--quiet` is given.
pub struct GridProgress {
    multi: MultiProgress,
    overall: ProgressBar,
    visible: bool,
    log: bool,
    ended: std::sync::atomic::AtomicUsize,
    runs: usize,
}

/// The line of one active run.
pub struct RunLine {
    bar: ProgressBar,
    label: String,
}

impl GridProgress {
    /// An overall bar over `total_steps` env steps, of which `done_steps` are already done.
    pub fn new(total_steps: u64, done_steps: u64, visible: bool) -> Self {
        Self::with_log(total_steps, done_steps, visible, false, 0)
    }

    /// [`GridProgress::new`]; with `log` (and no bars visible), a line on stderr as each of
    /// the `runs` to do ends.
    pub fn with_log(
        total_steps: u64,
        done_steps: u64,
        visible: bool,
        log: bool,
        runs: usize,
    ) -> Self {
        let target = if visible {
            ProgressDrawTarget::stderr()
        } else {
            ProgressDrawTarget::hidden()
        };
        let multi = MultiProgress::with_draw_target(target);
        let overall = multi.add(ProgressBar::new(total_steps));
        overall.set_style(
            ProgressStyle::with_template(
                "{prefix:>8} [{elapsed_precise}] {wide_bar} {percent:>3}% ETA {eta_precise} {msg}",
            )
            .unwrap_or_else(|_| ProgressStyle::default_bar()),
        );
        overall.set_prefix("grid");
        overall.set_position(done_steps);
        // The steps done before this grid are not its speed.
        overall.reset_eta();
        GridProgress {
            multi,
            overall,
            visible,
            log: log && !visible,
            ended: Default::default(),
            runs,
        }
    }

    /// Adds a line for a run that starts now.
    pub fn start_run(&self, label: String, epochs: u32, done: u32) -> RunLine {
        let bar = self.multi.add(ProgressBar::new(u64::from(epochs)));
        bar.set_style(
            ProgressStyle::with_template("  {prefix} epoch {pos}/{len} {msg}")
                .unwrap_or_else(|_| ProgressStyle::default_bar()),
        );
        bar.set_prefix(label.clone());
        bar.set_position(u64::from(done));
        RunLine { bar, label }
    }

    /// Advances the overall bar by `steps` env steps.
    pub fn advance(&self, steps: u64) {
        self.overall.inc(steps);
    }

    /// Sets the overall bar's message (e.g. counts of done and failed runs).
    pub fn message(&self, msg: String) {
        self.overall.set_message(msg);
    }

    /// Prints a line above the bars.
    pub fn println(&self, line: &str) {
        // Hidden bars swallow println: warnings must still reach stderr.
        if !self.visible || self.multi.println(line).is_err() {
            eprintln!("{line}");
        }
    }

    /// Says that run `label` ended (`how`: done, failed, ...), with the grid's progress.
    pub fn run_ended(&self, label: &str, how: &str) {
        let n = self
            .ended
            .fetch_add(1, std::sync::atomic::Ordering::Relaxed)
            + 1;
        if !self.log {
            return;
        }
        let len = self.overall.length().unwrap_or(0).max(1);
        let pct = 100 * self.overall.position() / len;
        let eta = self.overall.eta().as_secs();
        eprintln!(
            "grid: [{n}/{}] {label}: {how}; {pct}% of the env steps done, about {} left",
            self.runs,
            if eta >= 120 {
                format!("{} min", eta.div_ceil(60))
            } else {
                format!("{eta} s")
            }
        );
    }

    /// Removes the bars.
    pub fn finish(&self) {
        self.overall.finish_and_clear();
        let _ = self.multi.clear();
    }
}

impl RunLine {
    /// Updates the line after an epoch.
    pub fn epoch(&self, epoch: u32, eval_return: f64) {
        self.bar.set_position(u64::from(epoch));
        self.bar
            .set_message(format!("eval return {eval_return:.1}"));
    }

    /// The run's label (env arch seed).
    pub fn label(&self) -> &str {
        &self.label
    }

    /// Removes the line.
    pub fn finish(self) {
        self.bar.finish_and_clear();
    }
}
