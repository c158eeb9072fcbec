//! Plans a grid (cells x seeds of one or more experiment files) against the store and runs
//! what is missing on a rayon pool, one single-threaded run per worker.
//!
//! Results do not depend on `--jobs`: every run draws only from its own seeded streams.
mod budget;
pub mod calibrate;
mod estimate;
mod interrupt;
mod pace;
mod policies;
mod preflight;
mod progress;
mod resources;
mod runner;
pub mod slurm;

pub use budget::{StartBudget, parse_duration};
pub use estimate::{Estimate, RateKey, RateSource, Throughput, estimate, format_hours};
pub use interrupt::Interrupt;
pub use pace::{RECENT_EPOCHS, RunPace, run_pace};
pub use policies::{PolicyExport, export_policies};
pub use progress::{GridProgress, RunLine};
pub use resources::{FAULT_FREE_DISK_VAR, Resources, resources};
pub use runner::{RunError, RunOptions, RunOutcome, run_one};

use std::sync::Mutex;
use std::sync::atomic::{AtomicUsize, Ordering};

use crate::spec::{Cell, Experiment};
use crate::store::error::LockHolder;
use crate::store::{RunState, Store, StoreError};

/// One run of the plan and where it stands in the store.
#[derive(Clone, Debug)]
pub struct PlannedRun {
    /// Index into [`Plan::cells`].
    pub cell: usize,
    /// Seed index.
    pub seed_index: u32,
    /// State in the store when planned.
    pub state: RunState,
}

impl PlannedRun {
    /// Epochs a new session would not run again (a partial run resumes from its latest
    /// checkpoint, even where records past it were kept).
    pub fn epochs_done(&self) -> u32 {
        match &self.state {
            RunState::Done { epochs } => *epochs,
            RunState::Partial { resumes_from, .. } => *resumes_from,
            RunState::Running { epoch, .. } => *epoch,
            _ => 0,
        }
    }

    /// True if nothing is left to do.
    pub fn is_done(&self) -> bool {
        matches!(self.state, RunState::Done { .. })
    }
}

/// The expanded grid with every run's state.
#[derive(Clone, Debug)]
pub struct Plan {
    /// The cells, in file order.
    pub cells: Vec<Cell>,
    /// Every (cell, seed).
    pub runs: Vec<PlannedRun>,
}

/// A filter from `--only KEY=VALUE`: the same as `wsrl store pack`'s.
pub type Only = crate::store::RunFilter;

/// Expands `experiments` into runs, keeps those every `only` filter accepts, and reads each
/// run's state from `store`. A cell present in two files is planned once, to the larger of
/// their epochs (a run to more epochs holds the shorter one as its prefix).
///
/// A filter value that names nothing in the experiments, or filters that together keep no
/// run, are an error (the message names the filter and what the plan has): a grid that
/// silently plans nothing looks like a grid that is done.
pub fn plan(experiments: &[Experiment], only: &[Only], store: &Store) -> Result<Plan, String> {
    for o in only {
        o.check_names_some(crate::store::filter_runs_of(experiments))?;
    }
    let plan = plan_unchecked(experiments, only, store);
    if plan.runs.is_empty() && !only.is_empty() {
        let given: Vec<String> = only.iter().map(|o| format!("--only {o}")).collect();
        return Err(format!(
            "{}: each names some run of this plan, but no run matches them all",
            given.join(" ")
        ));
    }
    Ok(plan)
}

fn plan_unchecked(experiments: &[Experiment], only: &[Only], store: &Store) -> Plan {
    let mut cells: Vec<Cell> = Vec::new();
    let mut runs = Vec::new();
    for exp in experiments {
        for cell in &exp.cells {
            let idx = match cells.iter().position(|c| c.hash == cell.hash) {
                Some(i) => {
                    cells[i].epochs = cells[i].epochs.max(cell.epochs);
                    i
                }
                None => {
                    cells.push(cell.clone());
                    cells.len() - 1
                }
            };
            for &seed in &cell.seeds {
                if runs
                    .iter()
                    .any(|r: &PlannedRun| r.cell == idx && r.seed_index == seed)
                {
                    continue;
                }
                if only
                    .iter()
                    .all(|o| o.matches_run(cell.spec.env, cell.spec.arch, &cell.hash, seed))
                {
                    runs.push(PlannedRun {
                        cell: idx,
                        seed_index: seed,
                        state: RunState::Missing,
                    });
                }
            }
        }
    }
    // A cell `only` left no seed of is not part of this plan: listing it would count and print
    // cells nothing will run or report on.
    let mut kept = vec![None; cells.len()];
    let mut planned = Vec::new();
    for (i, cell) in cells.into_iter().enumerate() {
        if runs.iter().any(|r| r.cell == i) {
            kept[i] = Some(planned.len());
            planned.push(cell);
        }
    }
    let cells = planned;
    for r in &mut runs {
        r.cell = kept[r.cell].expect("a run's cell is kept");
        let c = &cells[r.cell];
        r.state = store.run_state(&c.hash, r.seed_index, c.epochs);
    }
    Plan { cells, runs }
}

impl Plan {
    /// Runs still to do (missing, partial, failed, or interrupted), seed by seed: every
    /// cell's first seed before any cell's second, so a grid stopped part way leaves every
    /// cell with the same seeds and its report compares like with like (cell by cell, a
    /// stopped grid left the last cells no seed at all).
    pub fn todo(&self) -> impl Iterator<Item = &PlannedRun> {
        let mut todo: Vec<&PlannedRun> = self.runs.iter().filter(|r| !r.is_done()).collect();
        // Stable: within a seed, cells stay in file order.
        todo.sort_by_key(|r| r.seed_index);
        todo.into_iter()
    }

    /// Counts of (done, partial, failed, missing) runs.
    pub fn counts(&self) -> (usize, usize, usize, usize) {
        let mut c = (0, 0, 0, 0);
        for r in &self.runs {
            match r.state {
                RunState::Done { .. } => c.0 += 1,
                RunState::Partial { .. } | RunState::Running { .. } => c.1 += 1,
                RunState::Failed { .. } | RunState::Unreadable { .. } => c.2 += 1,
                RunState::Missing => c.3 += 1,
            }
        }
        c
    }

    /// Cost of what is left, from this store's measured throughput, else rates timed on this
    /// machine (cached; with `calibrate`, an epoch of each cell without one is timed now, and
    /// `on_calibrate` told which), else the reference table.
    pub fn estimate(
        &self,
        store: &Store,
        jobs: usize,
        calibrate: bool,
        on_calibrate: &dyn Fn(&str),
    ) -> Estimate {
        let tp = self.throughput(store, calibrate, on_calibrate);
        let runs: Vec<_> = self.todo().map(|r| self.remaining(r)).collect();
        estimate(&tp, &runs, jobs)
    }

    /// [`store_throughput`] with this machine's rates for the cells the store has no runs of.
    pub fn throughput(
        &self,
        store: &Store,
        calibrate: bool,
        on_calibrate: &dyn Fn(&str),
    ) -> Throughput {
        let mut tp = store_throughput(store);
        let mut rates = calibrate::Rates::load();
        let mut seen = Vec::new();
        for r in self.todo() {
            let c = &self.cells[r.cell].spec;
            let key = (c.env, c.arch, c.algorithm.name());
            if tp.is_measured(key) || seen.contains(&key) {
                continue;
            }
            seen.push(key);
            let timing = match rates.get(c.env, c.arch, &c.algorithm) {
                Some(t) => Some(t),
                None if calibrate => {
                    on_calibrate(&format!("{} {}", c.env, c.arch));
                    rates.measure(c.env, c.arch, &c.algorithm, c.physics).ok()
                }
                None => None,
            };
            if let Some(t) = timing {
                tp.calibrated(key, t.rate);
                tp.calibrated_eval(key, t.eval_s_per_step, t.eval_steps);
            }
        }
        tp
    }

    /// What is left of one run, as [`estimate`] prices it.
    pub fn remaining(&self, r: &PlannedRun) -> estimate::RunLeft {
        let cell = &self.cells[r.cell];
        let c = &cell.spec;
        let epochs = cell.epochs.saturating_sub(r.epochs_done());
        estimate::RunLeft {
            key: (c.env, c.arch, c.algorithm.name()),
            train_steps: c.algorithm.updates_per_kilostep() / 20,
            steps: c.steps_of(epochs),
            epochs: epochs.into(),
            eval_steps_max: (c.algorithm.eval_episodes() * crate::env::TIME_LIMIT) as f64,
            end_epoch: cell.epochs.into(),
        }
    }
}

/// Throughput measured by the store's finished and partial runs, and by the persisted epochs of
/// those running now (a long run's own epochs price its rest best).
pub fn store_throughput(store: &Store) -> Throughput {
    let mut tp = Throughput::default();
    if let Ok(all) = store.list() {
        for s in all {
            if let (
                Some(m),
                RunState::Done { .. } | RunState::Partial { .. } | RunState::Running { .. },
            ) = (&s.manifest, &s.state)
                && let Ok(recs) = store.read_records(&m.cell_hash, s.seed_index)
                && let Some(last) = recs.last()
            {
                let key = (m.cell.env, m.cell.arch, m.cell.algorithm.name());
                tp.observe(key, last.step, last.wall_s);
                // Each epoch's wall seconds (the records' are cumulative, across resumes too).
                let walls = recs.iter().scan(0.0, |before, r| {
                    let epoch = r.wall_s - *before;
                    *before = r.wall_s;
                    Some(epoch)
                });
                let evals = recs
                    .iter()
                    .map(|r| r.eval_lengths.iter().map(|&l| f64::from(l)).sum::<f64>());
                tp.observe_epochs(key, evals.zip(walls));
                if matches!(s.state, RunState::Done { .. }) {
                    tp.observe_done(key, recs.iter().map(|r| r.wall_s).collect());
                }
            }
        }
    }
    tp
}

/// What a grid run did.
#[derive(Clone, Debug, Default)]
pub struct GridSummary {
    /// Runs completed in this invocation.
    pub completed: usize,
    /// Runs that were already complete.
    pub cached: usize,
    /// Runs stopped by the interrupt (checkpointed).
    pub interrupted: usize,
    /// Runs that failed, with their reasons.
    pub failed: Vec<String>,
    /// Store or setup errors (a full disk, a lock whose holder has gone silent).
    pub errors: Vec<String>,
    /// Runs another live process holds (another grid, a Slurm task), with who holds them:
    /// not errors of this grid. Empty after waiting for them.
    pub elsewhere: Vec<String>,
    /// Runs another process held and finished while this grid waited for them.
    pub finished_elsewhere: usize,
    /// Runs not started because they would not have ended within `--finish-within`.
    pub not_started: Vec<String>,
}

/// How often a waiting grid looks at the runs other processes hold.
const WAIT_POLL: std::time::Duration = std::time::Duration::from_millis(500);

/// Who holds a run's lock, in a few words for the summary.
fn holder_note(pid: u32, host: &str, since: &str, holder: LockHolder) -> String {
    match holder {
        LockHolder::Here => format!("pid {pid} on this host, since {since}"),
        LockHolder::Heard { heard_s } | LockHolder::Silent { heard_s } => format!(
            "pid {pid} on host {host}, since {since}, last heard from {} ago",
            crate::store::error::human_age(heard_s)
        ),
    }
}

/// How a grid runs its plan; none of it changes a run's results.
#[derive(Clone, Debug)]
pub struct GridOptions {
    /// Workers (runs at once).
    pub jobs: usize,
    /// Each run's checkpointing.
    pub run: RunOptions,
    /// Wait for runs other processes hold, and run those whose holder stops before the end.
    pub wait: bool,
    /// Start a run only if it is expected to end within this budget (`--finish-within`).
    pub budget: Option<StartBudget>,
}

impl GridOptions {
    /// `jobs` workers, default checkpointing, no waiting, no time budget.
    pub fn with_jobs(jobs: usize) -> Self {
        GridOptions {
            jobs,
            run: RunOptions::default(),
            wait: false,
            budget: None,
        }
    }
}

/// Runs every unfinished run of `plan` on `opts.jobs` workers. A run another live process
/// holds is left to it; with `opts.wait`, the grid then waits until each such run is done,
/// and runs it itself if its holder stops before the end. With a budget, a run that would
/// not end within it is not started (listed in [`GridSummary::not_started`]).
pub fn run_plan(
    plan: &Plan,
    store: &Store,
    grid_opts: &GridOptions,
    interrupt: &Interrupt,
    progress: &GridProgress,
) -> Result<GridSummary, rayon::ThreadPoolBuildError> {
    let (jobs, opts, wait) = (grid_opts.jobs, &grid_opts.run, grid_opts.wait);
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(jobs.max(1))
        .build()?;
    let summary = Mutex::new(GridSummary {
        cached: plan.runs.len() - plan.todo().count(),
        ..Default::default()
    });
    // Runs found locked by a live process: (cell, seed index, who holds it).
    let held: Mutex<Vec<(usize, u32, String)>> = Mutex::new(Vec::new());
    let run = |r: &'_ PlannedRun| {
        if interrupt.is_set() {
            return;
        }
        let cell = &plan.cells[r.cell];
        let label = format!("{} {} seed {}", cell.spec.env, cell.spec.arch, r.seed_index);
        if let Some(why) = grid_opts
            .budget
            .as_ref()
            .and_then(|b| b.may_start(plan, r).err())
        {
            progress.println(&format!("not started: {label}: {why}"));
            let mut s = summary.lock().unwrap_or_else(|p| p.into_inner());
            s.not_started.push(format!("{label}: {why}"));
            return;
        }
        let line = progress.start_run(label.clone(), cell.epochs, r.epochs_done());
        let steps_per_epoch = cell.spec.algorithm.steps_per_epoch() as u64;
        let on_epoch = |rec: &crate::run::EpochRecord| {
            line.epoch(rec.epoch, rec.eval_return);
            progress.advance(steps_per_epoch);
        };
        let warn = |w: String| progress.println(&format!("warning: {label}: {w}"));
        let outcome = run_one(
            store,
            &cell.spec,
            cell.epochs,
            r.seed_index,
            opts,
            interrupt,
            &on_epoch,
            &warn,
        );
        line.finish();
        let how = match &outcome {
            Ok(RunOutcome::Done { .. }) => "done".to_string(),
            Ok(RunOutcome::Cached) => "already done".to_string(),
            Ok(RunOutcome::Interrupted { epoch }) => format!("interrupted at epoch {epoch}"),
            Ok(RunOutcome::Failed { epoch, .. }) => format!("failed at epoch {epoch}"),
            Err(_) => "not run (see below)".to_string(),
        };
        progress.run_ended(&label, &how);
        let mut s = summary.lock().unwrap_or_else(|p| p.into_inner());
        match outcome {
            Ok(RunOutcome::Done { .. }) => s.completed += 1,
            Ok(RunOutcome::Cached) => s.cached += 1,
            Ok(RunOutcome::Interrupted { .. }) => s.interrupted += 1,
            Ok(RunOutcome::Failed { reason, epoch }) => {
                progress.println(&format!("failed: {label} at epoch {epoch}: {reason}"));
                s.failed.push(format!("{label}: epoch {epoch}: {reason}"));
            }
            Err(RunError::Store(StoreError::Locked {
                pid,
                host,
                since,
                holder,
                ..
            })) if holder.is_active() => {
                let who = holder_note(pid, &host, &since, holder);
                progress.println(&format!("running elsewhere: {label} ({who})"));
                held.lock().unwrap_or_else(|p| p.into_inner()).push((
                    r.cell,
                    r.seed_index,
                    format!("{label}: {who}"),
                ));
            }
            Err(e) => {
                progress.println(&format!("error: {label}: {e}"));
                s.errors.push(format!("{label}: {e}"));
            }
        }
        progress.message(format!(
            "{} done, {} failed",
            s.completed + s.cached,
            s.failed.len()
        ));
    };
    // One loop per worker, each taking the next run until none is left. A worker
    // blocked inside a run (polars writes Parquet on its own pool) steals from this pool
    // while it waits; with a task per run it would start another run there and suspend the
    // first, so runs nested, their wall times grew with everything run meanwhile, and
    // several replay memories stayed alive per core. A broadcast runs the loop exactly once
    // on each worker, so there is nothing left to steal.
    let drain = |todo: &[&PlannedRun]| {
        let next = AtomicUsize::new(0);
        pool.broadcast(|_| {
            while let Some(r) = todo.get(next.fetch_add(1, Ordering::Relaxed)) {
                run(r);
            }
        });
    };
    drain(&plan.todo().collect::<Vec<_>>());
    while wait && !interrupt.is_set() {
        let waiting = std::mem::take(&mut *held.lock().unwrap_or_else(|p| p.into_inner()));
        if waiting.is_empty() {
            break;
        }
        progress.message(format!(
            "waiting for {} runs other processes hold",
            waiting.len()
        ));
        std::thread::sleep(WAIT_POLL);
        let mut again = Vec::new();
        let mut orphaned = Vec::new();
        for (ci, seed, who) in waiting {
            let cell = &plan.cells[ci];
            let label = format!("{} {} seed {seed}", cell.spec.env, cell.spec.arch);
            match store.run_state(&cell.hash, seed, cell.epochs) {
                RunState::Running {
                    heard_s: Some(h), ..
                } if h > crate::store::lock::SILENT_AFTER_S => {
                    let mut s = summary.lock().unwrap_or_else(|p| p.into_inner());
                    s.errors.push(format!(
                        "{who}: its holder fell silent (no heartbeat for {}) while this grid \
                         waited",
                        crate::store::error::human_age(h)
                    ));
                }
                RunState::Running { .. } => again.push((ci, seed, who)),
                RunState::Done { .. } => {
                    let mut s = summary.lock().unwrap_or_else(|p| p.into_inner());
                    s.finished_elsewhere += 1;
                }
                RunState::Failed { reason, epoch } => {
                    let mut s = summary.lock().unwrap_or_else(|p| p.into_inner());
                    s.failed
                        .push(format!("{label}: epoch {epoch}: {reason} (run elsewhere)"));
                }
                // Its holder stopped before the end: run (resume) it here.
                _ => orphaned.extend(
                    plan.runs
                        .iter()
                        .find(|r| r.cell == ci && r.seed_index == seed),
                ),
            }
        }
        held.lock().unwrap_or_else(|p| p.into_inner()).extend(again);
        if !orphaned.is_empty() {
            drain(&orphaned);
        }
    }
    let mut s = summary.into_inner().unwrap_or_else(|p| p.into_inner());
    s.elsewhere = held
        .into_inner()
        .unwrap_or_else(|p| p.into_inner())
        .into_iter()
        .map(|(_, _, who)| who)
        .collect();
    Ok(s)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Walker2d and Ant x baseline and commander2-controller1, 3 seeds, over an empty store
    /// (kept alive by the returned folder).
    fn two_robots_two_actors() -> (Experiment, tempfile::TempDir, Store) {
        let exp = crate::spec::resolve_str(
            "envs = [\"Walker2d-v2\", \"Ant-v2\"]\narchs = [\"baseline\", \"commander2-controller1\"]\nepochs = 2\nseeds = \"0..3\"\n",
            std::path::Path::new("t.toml"),
            None,
        )
        .unwrap();
        let dir = tempfile::tempdir().unwrap();
        let store = Store::open(dir.path()).unwrap();
        (exp, dir, store)
    }

    #[test]
    fn runs_are_done_seed_by_seed_across_cells() {
        let (exp, _dir, store) = two_robots_two_actors();
        let plan = plan(&[exp], &[], &store).unwrap();
        let order: Vec<(u32, usize)> = plan.todo().map(|r| (r.seed_index, r.cell)).collect();
        let cells = plan.cells.len();
        assert_eq!(cells, 4);
        let expected: Vec<(u32, usize)> = (0..3)
            .flat_map(|s| (0..cells).map(move |c| (s, c)))
            .collect();
        assert_eq!(order, expected);
    }

    #[test]
    fn a_filter_plans_only_the_cells_it_keeps_seeds_of() {
        let (exp, _dir, store) = two_robots_two_actors();
        let only: Only = "env=Ant-v2".parse().unwrap();
        let plan = plan(std::slice::from_ref(&exp), &[only], &store).unwrap();
        let cells: Vec<_> = plan.cells.iter().map(|c| c.hash).collect();
        let ant: Vec<_> = exp
            .cells
            .iter()
            .filter(|c| c.spec.env == crate::env::Robot::ANT)
            .map(|c| c.hash)
            .collect();
        assert_eq!(cells, ant);
        assert_eq!(plan.runs.len(), 6);
        for r in &plan.runs {
            assert_eq!(plan.cells[r.cell].spec.env, crate::env::Robot::ANT);
        }
    }

    #[test]
    fn a_seed_filter_takes_an_index_or_a_range() {
        let exp = crate::spec::resolve_str(
            "envs = [\"Walker2d-v2\"]\narchs = [\"baseline\"]\nepochs = 2\nseeds = \"0..10\"\n",
            std::path::Path::new("t.toml"),
            None,
        )
        .unwrap();
        let cell = &exp.cells[0];
        let kept = |filter: &str| -> Vec<u32> {
            let o: Only = filter.parse().unwrap();
            (0..10)
                .filter(|&s| o.matches_run(cell.spec.env, cell.spec.arch, &cell.hash, s))
                .collect()
        };
        assert_eq!(kept("seed=7"), [7]);
        assert_eq!(kept("seed=3..6"), [3, 4, 5]);
        assert_eq!(kept("seed = 8..=9"), [8, 9]);
        for bad in ["seed=x", "seed=3..x", "seed=-1"] {
            let e = bad.parse::<Only>().unwrap_err();
            assert!(e.starts_with(&format!("--only {bad}: ")), "{e}");
        }
    }
}
