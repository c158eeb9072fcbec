//! A session on one run: its records, checkpoints (state, replay segments) and how the
//! session ends (finished, failed, suspended). [`super::Store::begin_run`] opens it.

use std::path::{Path, PathBuf};

use serde::Serialize;
use serde::de::DeserializeOwned;

use super::checkpoint::{self, Body, ReplayChunk, SegmentRef};
use super::error::{StoreError, StoreWarning};
use super::layout::{MANIFEST_FILE, RECORDS_FILE};
use super::lock::{LockInfo, RunLock};
use super::manifest::{self, Manifest, RunStatus};
use super::{Loaded, Resume, atomic, records};
use crate::run::EpochRecord;
use crate::spec::CellSpec;

/// A session on one run, holding its lock (released on drop).
#[derive(Debug)]
pub struct RunHandle {
    dir: PathBuf,
    manifest: Manifest,
    lock: RunLock,
    /// The newest checkpoint this session knows to be valid (loaded or saved) and the
    /// segments it covers.
    last: Option<(u32, Vec<SegmentRef>)>,
    /// Transitions covered by `last`.
    replay_total: u64,
    /// Records on disk past the checkpoint this session resumed from (a checkpoint that
    /// failed after its records were kept, a run extended without a final checkpoint): they
    /// stay in `records.parquet` while the session recomputes them, and each recomputed one
    /// must equal its kept one bit for bit.
    kept: Vec<EpochRecord>,
}

impl RunHandle {
    /// A session that has just taken `lock` and written `manifest` in `dir`, before any
    /// checkpoint is loaded or saved.
    pub(super) fn new(dir: PathBuf, manifest: Manifest, lock: RunLock) -> RunHandle {
        RunHandle {
            dir,
            manifest,
            lock,
            last: None,
            replay_total: 0,
            kept: Vec::new(),
        }
    }

    /// The run directory.
    pub fn dir(&self) -> &Path {
        &self.dir
    }

    /// The manifest as last written.
    pub fn manifest(&self) -> &Manifest {
        &self.manifest
    }

    /// The resolved cell.
    pub fn cell(&self) -> &CellSpec {
        &self.manifest.cell
    }

    /// The seed index.
    pub fn seed_index(&self) -> u32 {
        self.manifest.seed_index
    }

    /// The run seed (derived from the index by the cell's seed rule).
    pub fn seed(&self) -> u64 {
        self.manifest.seed
    }

    /// This session's lock.
    pub fn lock(&self) -> &LockInfo {
        self.lock.info()
    }

    /// Tells other processes this session is alive (touches its lock; see [`lock`]).
    pub fn heartbeat(&self) {
        self.lock.heartbeat();
    }

    /// Keeps `records` (epochs `1..=n`, past the latest checkpoint) after a checkpoint could
    /// not be written (a full disk): they are small and may still fit. The run is left
    /// partial, to resume from its latest checkpoint, which recomputes the same records.
    pub fn keep_records(mut self, records: &[EpochRecord]) -> Result<(), StoreError> {
        self.check_records(records, records.len() as u32)?;
        if records.len() <= self.kept.len() {
            // Still recomputing epochs that are kept already: they stay as they are.
            return self.suspend();
        }
        records::write_records(&self.dir.join(RECORDS_FILE), records)?;
        self.manifest.status = RunStatus::Partial;
        self.manifest.epochs_done = records.len() as u32;
        self.write_manifest()
    }

    fn dims(&self) -> (usize, usize) {
        (
            self.manifest.cell.env.obs_dim(),
            self.manifest.cell.env.act_dim(),
        )
    }

    fn invalid(&self, problem: String) -> StoreError {
        StoreError::Invalid {
            path: self.dir.clone(),
            problem,
        }
    }

    fn write_manifest(&mut self) -> Result<(), StoreError> {
        self.manifest.updated = manifest::now_rfc3339();
        atomic::write_json(&self.dir.join(MANIFEST_FILE), &self.manifest)
    }

    fn check_records(&self, records: &[EpochRecord], epoch: u32) -> Result<(), StoreError> {
        if records.len() != epoch as usize {
            return Err(self.invalid(format!(
                "{} records handed for epoch {epoch}: expected one per epoch 1..={epoch}",
                records.len()
            )));
        }
        if let Some((i, r)) = records
            .iter()
            .enumerate()
            .find(|(i, r)| r.epoch as usize != i + 1)
        {
            return Err(self.invalid(format!(
                "record {i} is of epoch {}, expected {}",
                r.epoch,
                i + 1
            )));
        }
        Ok(())
    }

    /// Saves a checkpoint after `epoch` (so `records` holds epochs `1..=epoch`): writes the
    /// transitions added since the previous checkpoint as a new replay segment, the state blob,
    /// the records and the manifest, each atomically and in that order, then prunes what no
    /// kept checkpoint needs (the newest two are kept).
    pub fn save_checkpoint<S: Serialize>(
        &mut self,
        epoch: u32,
        state: &S,
        new_transitions: ReplayChunk<'_>,
        records: &[EpochRecord],
    ) -> Result<(), StoreError> {
        let (obs_dim, act_dim) = self.dims();
        if let Some((last, _)) = &self.last
            && epoch <= *last
        {
            return Err(self.invalid(format!(
                "checkpoint epoch {epoch} is not after the latest one, {last}"
            )));
        }
        if epoch > self.manifest.epochs_goal {
            return Err(self.invalid(format!(
                "checkpoint epoch {epoch} is past the {} epochs this session runs to",
                self.manifest.epochs_goal
            )));
        }
        self.check_records(records, epoch)?;
        self.check_against_kept(records)?;
        new_transitions
            .check(obs_dim, act_dim)
            .map_err(|p| self.invalid(p))?;

        let segment = if new_transitions.is_empty() {
            None
        } else {
            Some(checkpoint::write_segment(
                &self.dir,
                self.replay_total,
                obs_dim,
                act_dim,
                &new_transitions,
            )?)
        };
        let total = self.replay_total + new_transitions.len() as u64;
        let window = self.manifest.cell.algorithm.replay_capacity() as u64;
        let prev_segments = self.last.as_ref().map_or(&[][..], |(_, s)| s.as_slice());
        let segments = checkpoint::live_segments(prev_segments, segment, total, window);
        let body = Body {
            cell_hash: self.manifest.cell_hash.to_hex(),
            seed_index: self.manifest.seed_index,
            epoch,
            state_type: std::any::type_name::<S>().to_string(),
            obs_dim: obs_dim as u32,
            act_dim: act_dim as u32,
            replay_total: total,
            segments: segments.clone(),
            records: records.to_vec(),
            state,
        };
        checkpoint::write_blob(&self.dir.join(checkpoint::blob_name(epoch)), &body)?;
        self.write_records_past_kept(records)?;
        self.manifest.status = RunStatus::Running;
        self.manifest.checkpoint_epoch = Some(epoch);
        self.write_manifest()?;

        let previous = self.last.replace((epoch, segments));
        self.replay_total = total;
        self.prune(previous.as_ref())
    }

    /// Refuses records that differ from the kept ones they recompute: the code or the machine
    /// no longer gives the bits that were stored.
    fn check_against_kept(&self, records: &[EpochRecord]) -> Result<(), StoreError> {
        match records
            .iter()
            .zip(&self.kept)
            .find(|(new, old)| !new.same_result(old))
        {
            Some((r, _)) => Err(StoreError::Corrupt {
                path: self.dir.join(RECORDS_FILE),
                problem: format!(
                    "the recomputed record of epoch {} differs from the one stored: this code or \
                     machine does not give the bits of the session that wrote it (see the \
                     manifest's sessions); move the run away to recompute it from scratch",
                    r.epoch
                ),
            }),
            None => Ok(()),
        }
    }

    /// Writes `records` unless the kept ones are longer (they stay, being the same results);
    /// sets `epochs_done` to what `records.parquet` then holds.
    fn write_records_past_kept(&mut self, records: &[EpochRecord]) -> Result<(), StoreError> {
        if records.len() > self.kept.len() {
            records::write_records(&self.dir.join(RECORDS_FILE), records)?;
            self.kept.clear();
            self.manifest.epochs_done = records.len() as u32;
        } else {
            self.manifest.epochs_done = self.kept.len() as u32;
        }
        Ok(())
    }

    /// Deletes checkpoint blobs other than the newest and `previous`, and segments neither
    /// covers.
    fn prune(&self, previous: Option<&(u32, Vec<SegmentRef>)>) -> Result<(), StoreError> {
        let mut keep_blobs = Vec::new();
        let mut keep_segments: Vec<&str> = Vec::new();
        for (e, segs) in self.last.iter().chain(previous) {
            keep_blobs.push(*e);
            keep_segments.extend(segs.iter().map(|s| s.file.as_str()));
        }
        for (name, path) in checkpoint::list_dir(&self.dir)? {
            let stale = match checkpoint::parse_blob_name(&name) {
                Some(e) => !keep_blobs.contains(&e),
                None => {
                    checkpoint::is_segment_name(&name) && !keep_segments.contains(&name.as_str())
                }
            };
            if stale {
                atomic::remove(&path)?;
            }
        }
        Ok(())
    }

    /// Loads the newest valid checkpoint. A corrupt, truncated or undecodable one is skipped
    /// with a warning naming its path, and the previous one is tried, down to a fresh start.
    /// Records on disk past the loaded epoch are kept when the checkpoint's records are their
    /// prefix (the session recomputes them and checks each against its kept one); otherwise
    /// `records.parquet` is made to match the checkpoint. The manifest follows.
    pub fn load_latest_checkpoint<S: DeserializeOwned>(&mut self) -> Result<Resume<S>, StoreError> {
        let mut warnings = Vec::new();
        let mut found = None;
        for (epoch, path) in checkpoint::list_blobs(&self.dir)? {
            match self.try_load::<S>(epoch, &path) {
                Ok(l) => {
                    found = Some(l);
                    break;
                }
                Err((bad, problem)) => warnings.push(StoreWarning {
                    path: bad,
                    problem,
                    action: String::new(),
                }),
            }
        }
        let action = match &found {
            Some((l, _, _)) => format!("resuming from the older {} instead", l.path.display()),
            None => "starting the run afresh".to_string(),
        };
        for w in &mut warnings {
            w.action = action.clone();
        }
        let records_path = self.dir.join(RECORDS_FILE);
        let on_disk = match records_path.exists() {
            true => match records::read_records(&records_path) {
                Ok(r) => r,
                Err(e) => {
                    warnings.push(StoreWarning {
                        path: records_path.clone(),
                        problem: e.to_string(),
                        action: "recomputing its records".into(),
                    });
                    Vec::new()
                }
            },
            false => Vec::new(),
        };
        let from = found.as_ref().map_or(&[][..], |(l, _, _)| &l.records[..]);
        let keeps = on_disk.len() > from.len() && records::is_prefix(from, &on_disk);
        if !keeps && !on_disk.is_empty() && on_disk.len() > from.len() {
            warnings.push(StoreWarning {
                path: records_path.clone(),
                problem: format!(
                    "its first {} records differ from the checkpoint's",
                    from.len()
                ),
                action: "keeping the checkpoint's and recomputing the rest".into(),
            });
        }
        self.kept = if keeps { on_disk } else { Vec::new() };
        match found {
            Some((loaded, segments, total)) => {
                if self.kept.is_empty() {
                    records::write_records(&records_path, &loaded.records)?;
                }
                self.manifest.epochs_done = loaded.epoch.max(self.kept.len() as u32);
                self.manifest.checkpoint_epoch = Some(loaded.epoch);
                self.write_manifest()?;
                self.last = Some((loaded.epoch, segments));
                self.replay_total = total;
                Ok(Resume {
                    checkpoint: Some(loaded),
                    warnings,
                })
            }
            None => {
                if self.kept.is_empty() {
                    atomic::remove(&records_path)?;
                }
                self.manifest.epochs_done = self.kept.len() as u32;
                self.manifest.checkpoint_epoch = None;
                self.write_manifest()?;
                self.last = None;
                self.replay_total = 0;
                Ok(Resume {
                    checkpoint: None,
                    warnings,
                })
            }
        }
    }

    #[allow(clippy::type_complexity)]
    fn try_load<S: DeserializeOwned>(
        &self,
        epoch: u32,
        path: &Path,
    ) -> Result<(Loaded<S>, Vec<SegmentRef>, u64), (PathBuf, String)> {
        let bad = |p: String| (path.to_path_buf(), p);
        let body: Body<S> = checkpoint::read_blob(path).map_err(bad)?;
        let (obs_dim, act_dim) = self.dims();
        let m = &self.manifest;
        let ours = std::iter::once(&m.cell_hash)
            .chain(&m.former_cell_hashes)
            .any(|h| h.to_hex() == body.cell_hash);
        if !ours || body.seed_index != m.seed_index {
            return Err(bad(format!(
                "belongs to cell {} seed {}, not this run",
                &body.cell_hash[..body.cell_hash.len().min(12)],
                body.seed_index
            )));
        }
        if body.epoch != epoch {
            return Err(bad(format!(
                "holds epoch {}, its name says {epoch}",
                body.epoch
            )));
        }
        let want_type = std::any::type_name::<S>();
        if body.state_type != want_type {
            return Err(bad(format!(
                "holds state of type {}, expected {want_type}",
                body.state_type
            )));
        }
        if (body.obs_dim as usize, body.act_dim as usize) != (obs_dim, act_dim) {
            return Err(bad(format!(
                "replay dimensions {}x{} do not fit {}",
                body.obs_dim, body.act_dim, m.cell.env
            )));
        }
        if body.records.len() != epoch as usize {
            return Err(bad(format!(
                "holds {} records for epoch {epoch}",
                body.records.len()
            )));
        }
        let window = m.cell.algorithm.replay_capacity() as u64;
        let replay = checkpoint::load_replay(
            &self.dir,
            obs_dim,
            act_dim,
            body.replay_total,
            window,
            &body.segments,
        )
        .map_err(|(p, problem)| (p, format!("{problem} (needed by {})", path.display())))?;
        Ok((
            Loaded {
                epoch,
                path: path.to_path_buf(),
                state: body.state,
                records: body.records,
                replay,
            },
            body.segments,
            body.replay_total,
        ))
    }

    /// Ends the run as done: writes all its records (one per epoch asked for), marks the
    /// manifest done, deletes its checkpoints and replay segments but the one saved at the
    /// last epoch, if any (what an extension resumes from), releases the lock.
    pub fn finish(self, records: &[EpochRecord]) -> Result<(), StoreError> {
        self.finish_with_params(records, Default::default())
    }

    /// [`RunHandle::finish`], recording digests of the final parameters in the manifest.
    pub fn finish_with_params(
        mut self,
        records: &[EpochRecord],
        final_params: std::collections::BTreeMap<String, String>,
    ) -> Result<(), StoreError> {
        self.manifest.final_params = final_params;
        let epochs = self.manifest.epochs_goal;
        self.check_records(records, epochs)?;
        self.check_against_kept(records)?;
        records::write_records(&self.dir.join(RECORDS_FILE), records)?;
        self.kept.clear();
        self.manifest.status = RunStatus::Done;
        self.manifest.epochs_done = epochs;
        if self.last.as_ref().is_none_or(|(e, _)| *e != epochs) {
            self.last = None;
        }
        self.manifest.checkpoint_epoch = self.last.as_ref().map(|(e, _)| *e);
        self.write_manifest()?;
        self.prune(None)
    }

    /// Writes the run's trained policy (`policy.safetensors`) beside its records, before
    /// [`RunHandle::finish`]: what a packed run ships and `wsrl play` replays.
    pub fn write_policy(
        &self,
        policy: &crate::run::TrainedPolicy,
        eval_return: f64,
    ) -> Result<(), StoreError> {
        let origin = super::policy::PolicyOrigin {
            cell: self.manifest.cell_hash.to_hex(),
            seed_index: self.manifest.seed_index,
            eval_return,
        };
        super::policy::write(&self.dir.join(super::policy::POLICY_FILE), policy, &origin)
    }

    /// Whether the newest checkpoint of this session is at `epoch`.
    pub fn has_checkpoint_at(&self, epoch: u32) -> bool {
        self.last.as_ref().is_some_and(|(e, _)| *e == epoch)
    }

    /// Ends the session with an error at `epoch`; checkpoints are kept for a later resume.
    pub fn fail(mut self, reason: &str, epoch: u32) -> Result<(), StoreError> {
        self.manifest.status = RunStatus::Failed {
            reason: reason.to_string(),
            epoch,
        };
        self.write_manifest()
    }

    /// Ends the session cleanly before the end (after a checkpoint, on SIGTERM say).
    pub fn suspend(mut self) -> Result<(), StoreError> {
        self.manifest.status = RunStatus::Partial;
        self.write_manifest()
    }
}
