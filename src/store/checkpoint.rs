//! Checkpoint files: a small state blob per checkpoint plus append-only replay segments.
//!
//! Every file is framed the same way: `header || payload || BLAKE3(header || payload)`, the
//! header starting with an 8-byte magic and a format version, so truncation (length), bit
//! flips (checksum) and foreign files (magic, version) are all detected before anything is
//! decoded.
//!
//! - `checkpoint-<epoch>.bin`: header `WSRLCKPT`, version, reserved, payload length (u64);
//!   payload = bincode (serde, standard config) of [`Body`]: the trainer's state, the records
//!   up to that epoch, and the list of replay segments (with their checksums) it covers.
//!   Version 3 (the records laid out as `record::RecordV3`, each diagnostic by name);
//!   versions 2 (a fixed array of four diagnostics, `v2`) and 1 (records without the
//!   exploration diagnostics, `v1`) are still read.
//! - `replay-<start>-<end>.seg`: header `WSRLSEGM`, version, obs_dim, act_dim, reserved,
//!   start, count (u64 each); payload = the transitions `start..end` as raw little-endian
//!   blocks: obs0 `[count x obs_dim]` f32, actions `[count x act_dim]` f32, rewards `[count]`
//!   f32, obs1 `[count x obs_dim]` f32, terminals `[count]` u8 (0 or 1). Each checkpoint
//!   writes one segment with the transitions added since the previous one.

use std::fs;
use std::io::{Read, Write};
use std::path::{Path, PathBuf};

use serde::de::DeserializeOwned;
use serde::{Deserialize, Serialize};

use super::atomic;
use super::error::{StoreError, io};
use crate::run::EpochRecord;

const BLOB_MAGIC: &[u8; 8] = b"WSRLCKPT";
const SEGMENT_MAGIC: &[u8; 8] = b"WSRLSEGM";
/// The replay segments' format version.
const FORMAT_VERSION: u32 = 1;
/// The checkpoint blobs' format version (2: the records keep `ent_coef` and `action_std`; 3:
/// each record's diagnostics by name, so a new algorithm's columns need no new version).
const BLOB_VERSION: u32 = 3;
const BLOB_HEADER: usize = 24;
const SEGMENT_HEADER: usize = 40;
const CHECKSUM: usize = 32;

/// Transitions handed to [`save_checkpoint`](super::RunHandle::save_checkpoint): the ones
/// added since the previous checkpoint, as column slices (row-major per transition).
#[derive(Clone, Copy, Debug, Default)]
pub struct ReplayChunk<'a> {
    /// Observations before the step, `len x obs_dim`.
    pub obs0: &'a [f32],
    /// Actions in [-1, 1] (unscaled), `len x act_dim`.
    pub actions: &'a [f32],
    /// Rewards (after reward_scale), `len`.
    pub rewards: &'a [f32],
    /// Observations after the step, `len x obs_dim`.
    pub obs1: &'a [f32],
    /// Terminal flags as stored in the memory, `len`.
    pub terminals: &'a [bool],
}

impl ReplayChunk<'_> {
    /// No transitions.
    pub const EMPTY: ReplayChunk<'static> = ReplayChunk {
        obs0: &[],
        actions: &[],
        rewards: &[],
        obs1: &[],
        terminals: &[],
    };

    /// Number of transitions.
    pub fn len(&self) -> usize {
        self.rewards.len()
    }

    /// No transitions?
    pub fn is_empty(&self) -> bool {
        self.rewards.is_empty()
    }

    /// Checks that every column has `len` rows of the right width.
    pub fn check(&self, obs_dim: usize, act_dim: usize) -> Result<(), String> {
        let n = self.len();
        let want = [
            ("obs0", self.obs0.len(), n * obs_dim),
            ("actions", self.actions.len(), n * act_dim),
            ("obs1", self.obs1.len(), n * obs_dim),
            ("terminals", self.terminals.len(), n),
        ];
        for (name, got, expected) in want {
            if got != expected {
                return Err(format!(
                    "replay chunk of {n} transitions (obs_dim {obs_dim}, act_dim {act_dim}): \
                     `{name}` has {got} values, expected {expected}"
                ));
            }
        }
        Ok(())
    }
}

/// The replay memory as restored from a checkpoint's segments: the transitions with global
/// indices `first..total` in the order they were added, at most `memory_limit` of them.
/// A ring buffer of capacity C puts transition `g` in slot `g % C`; with the columns in a
/// `Vec` of capacity C, one `rotate_right((first % C) as usize * width)` restores that layout
/// without another copy.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct ReplayColumns {
    /// Observation width.
    pub obs_dim: usize,
    /// Action width.
    pub act_dim: usize,
    /// Global index (0 = the run's first transition) of the first transition here.
    pub first: u64,
    /// Transitions added over the whole run.
    pub total: u64,
    /// `len x obs_dim`.
    pub obs0: Vec<f32>,
    /// `len x act_dim`.
    pub actions: Vec<f32>,
    /// `len`.
    pub rewards: Vec<f32>,
    /// `len x obs_dim`.
    pub obs1: Vec<f32>,
    /// `len`.
    pub terminals: Vec<bool>,
}

impl ReplayColumns {
    /// Number of transitions held.
    pub fn len(&self) -> usize {
        self.rewards.len()
    }

    /// None held?
    pub fn is_empty(&self) -> bool {
        self.rewards.is_empty()
    }

    /// The columns as a chunk (to save them again, in tests).
    pub fn as_chunk(&self) -> ReplayChunk<'_> {
        ReplayChunk {
            obs0: &self.obs0,
            actions: &self.actions,
            rewards: &self.rewards,
            obs1: &self.obs1,
            terminals: &self.terminals,
        }
    }

    /// Drops the oldest `n` transitions.
    fn drop_front(&mut self, n: usize) {
        let n = n.min(self.len());
        self.obs0.drain(..n * self.obs_dim);
        self.actions.drain(..n * self.act_dim);
        self.rewards.drain(..n);
        self.obs1.drain(..n * self.obs_dim);
        self.terminals.drain(..n);
        self.first += n as u64;
    }
}

/// A replay segment a checkpoint covers.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub(crate) struct SegmentRef {
    /// File name inside the run directory.
    pub file: String,
    /// Global index of its first transition.
    pub start: u64,
    /// Transitions in it.
    pub count: u64,
    /// BLAKE3 of the file's header and payload (hex), as in its footer.
    pub checksum: String,
}

/// What a checkpoint blob holds.
#[derive(Serialize, Deserialize)]
pub(crate) struct Body<S> {
    pub cell_hash: String,
    pub seed_index: u32,
    pub epoch: u32,
    /// `std::any::type_name` of the state, a cheap guard against decoding the wrong type.
    pub state_type: String,
    pub obs_dim: u32,
    pub act_dim: u32,
    /// Transitions added over the whole run up to this checkpoint.
    pub replay_total: u64,
    /// Segments covering the last `min(replay_total, memory_limit)` transitions, oldest first.
    pub segments: Vec<SegmentRef>,
    /// Records of epochs `1..=epoch`, in the layout of [`record::RecordV3`].
    #[serde(with = "record")]
    pub records: Vec<EpochRecord>,
    pub state: S,
}

/// `checkpoint-<epoch>.bin`.
pub(crate) fn blob_name(epoch: u32) -> String {
    format!("checkpoint-{epoch}.bin")
}

/// Epoch of a `checkpoint-<epoch>.bin` name.
pub(crate) fn parse_blob_name(name: &str) -> Option<u32> {
    name.strip_prefix("checkpoint-")?
        .strip_suffix(".bin")?
        .parse()
        .ok()
}

fn segment_name(start: u64, end: u64) -> String {
    format!("replay-{start}-{end}.seg")
}

pub(crate) fn is_segment_name(name: &str) -> bool {
    name.starts_with("replay-") && name.ends_with(".seg")
}

/// A blob's header: magic, format `version`, reserved, payload length.
fn blob_header(version: u32, payload_len: usize) -> [u8; BLOB_HEADER] {
    let mut header = [0u8; BLOB_HEADER];
    header[..8].copy_from_slice(BLOB_MAGIC);
    header[8..12].copy_from_slice(&version.to_le_bytes());
    header[16..24].copy_from_slice(&(payload_len as u64).to_le_bytes());
    header
}

/// Encodes and writes a checkpoint blob atomically.
pub(crate) fn write_blob<S: Serialize>(path: &Path, body: &Body<&S>) -> Result<(), StoreError> {
    let payload =
        bincode::serde::encode_to_vec(body, bincode::config::standard()).map_err(|e| {
            StoreError::Encode {
                path: path.to_path_buf(),
                problem: e.to_string(),
            }
        })?;
    let header = blob_header(BLOB_VERSION, payload.len());
    let mut h = blake3::Hasher::new();
    h.update(&header);
    h.update(&payload);
    let sum = h.finalize();
    atomic::write_with(path, |w| {
        w.write_all(&header)
            .and_then(|()| w.write_all(&payload))
            .and_then(|()| w.write_all(sum.as_bytes()))
            .map_err(io(path, "write"))
    })
}

/// Reads and verifies a checkpoint blob; the `Err` is the problem, for a warning.
pub(crate) fn read_blob<S: DeserializeOwned>(path: &Path) -> Result<Body<S>, String> {
    let bytes = fs::read(path).map_err(|e| format!("cannot read: {e}"))?;
    let (version, payload) = unframe(&bytes, BLOB_MAGIC, BLOB_HEADER, "checkpoint")?;
    let declared = u64::from_le_bytes(bytes[16..24].try_into().unwrap_or_default());
    if declared != payload.len() as u64 {
        return Err(format!(
            "truncated or padded: header says {declared} payload bytes, file has {}",
            payload.len()
        ));
    }
    let undecodable = |e: bincode::error::DecodeError| {
        format!(
            "checksum is valid but the state does not decode ({e}): written by another version of the trainer?"
        )
    };
    let config = bincode::config::standard();
    let (body, used): (Body<S>, usize) = match version {
        1 => {
            let (b, used): (v1::BodyV1<S>, usize) =
                bincode::serde::decode_from_slice(payload, config).map_err(undecodable)?;
            (b.into_body()?, used)
        }
        2 => {
            let (b, used): (v2::BodyV2<S>, usize) =
                bincode::serde::decode_from_slice(payload, config).map_err(undecodable)?;
            (b.into_body()?, used)
        }
        _ => bincode::serde::decode_from_slice(payload, config).map_err(undecodable)?,
    };
    if used != payload.len() {
        return Err(format!(
            "checksum is valid but the state decodes from {used} of {} bytes: written by another version of the trainer?",
            payload.len()
        ));
    }
    Ok(body)
}

/// Checks magic, version (1 to this one), minimum length and checksum; returns the version
/// and the payload.
fn unframe<'a>(
    bytes: &'a [u8],
    magic: &[u8; 8],
    header: usize,
    what: &str,
) -> Result<(u32, &'a [u8]), String> {
    if bytes.len() < header + CHECKSUM {
        return Err(format!(
            "truncated: {} bytes, shorter than a {what} header",
            bytes.len()
        ));
    }
    if &bytes[..8] != magic {
        return Err(format!("not a {what} file (bad magic)"));
    }
    let version = u32::from_le_bytes(bytes[8..12].try_into().unwrap_or_default());
    let body_end = bytes.len() - CHECKSUM;
    let sum = blake3::hash(&bytes[..body_end]);
    if sum.as_bytes() != &bytes[body_end..] {
        return Err("checksum mismatch (truncated or corrupted)".to_string());
    }
    if !(1..=BLOB_VERSION).contains(&version) {
        return Err(format!(
            "{what} format version {version}, this wsrl reads 1 to {BLOB_VERSION}"
        ));
    }
    Ok((version, &bytes[header..body_end]))
}

fn segment_payload_len(count: u64, obs_dim: usize, act_dim: usize) -> Option<u64> {
    let floats_per = (2 * obs_dim + act_dim + 1) as u64;
    count.checked_mul(floats_per * 4 + 1)
}

/// Writes the chunk as the segment starting at global index `start`; returns its reference.
pub(crate) fn write_segment(
    dir: &Path,
    start: u64,
    obs_dim: usize,
    act_dim: usize,
    chunk: &ReplayChunk<'_>,
) -> Result<SegmentRef, StoreError> {
    let count = chunk.len() as u64;
    let file = segment_name(start, start + count);
    let path = dir.join(&file);
    let mut header = [0u8; SEGMENT_HEADER];
    header[..8].copy_from_slice(SEGMENT_MAGIC);
    header[8..12].copy_from_slice(&FORMAT_VERSION.to_le_bytes());
    header[12..16].copy_from_slice(&(obs_dim as u32).to_le_bytes());
    header[16..20].copy_from_slice(&(act_dim as u32).to_le_bytes());
    header[24..32].copy_from_slice(&start.to_le_bytes());
    header[32..40].copy_from_slice(&count.to_le_bytes());
    let mut hasher = blake3::Hasher::new();
    atomic::write_with(&path, |w| {
        let mut put = |bytes: &[u8]| -> Result<(), StoreError> {
            hasher.update(bytes);
            w.write_all(bytes).map_err(io(&path, "write"))
        };
        put(&header)?;
        let mut buf = Vec::with_capacity(1 << 16);
        for column in [chunk.obs0, chunk.actions, chunk.rewards, chunk.obs1] {
            for block in column.chunks(1 << 14) {
                buf.clear();
                for x in block {
                    buf.extend_from_slice(&x.to_le_bytes());
                }
                put(&buf)?;
            }
        }
        buf.clear();
        buf.extend(chunk.terminals.iter().map(|&t| u8::from(t)));
        put(&buf)?;
        let sum = hasher.finalize();
        w.write_all(sum.as_bytes()).map_err(io(&path, "write"))
    })?;
    Ok(SegmentRef {
        file,
        start,
        count,
        checksum: hasher.finalize().to_hex().to_string(),
    })
}

/// Reads and verifies a segment against its reference, appending its transitions. The file
/// is streamed (hashed and decoded block by block), so a large segment costs no second copy
/// in memory. On error `into` holds a partial segment and must be discarded.
pub(crate) fn read_segment(
    path: &Path,
    r: &SegmentRef,
    into: &mut ReplayColumns,
) -> Result<(), String> {
    let cannot = |e: std::io::Error| format!("cannot read: {e}");
    let file = fs::File::open(path).map_err(cannot)?;
    let len = file.metadata().map_err(cannot)?.len();
    if len < (SEGMENT_HEADER + CHECKSUM) as u64 {
        return Err(format!(
            "truncated: {len} bytes, shorter than a replay segment header"
        ));
    }
    let mut reader = std::io::BufReader::with_capacity(1 << 20, file);
    let mut header = [0u8; SEGMENT_HEADER];
    reader.read_exact(&mut header).map_err(cannot)?;
    if &header[..8] != SEGMENT_MAGIC {
        return Err("not a replay segment file (bad magic)".into());
    }
    let u32_at =
        |i: usize| u32::from_le_bytes([header[i], header[i + 1], header[i + 2], header[i + 3]]);
    let u64_at = |i: usize| {
        let mut b = [0u8; 8];
        b.copy_from_slice(&header[i..i + 8]);
        u64::from_le_bytes(b)
    };
    let version = u32_at(8);
    if version != FORMAT_VERSION {
        return Err(format!(
            "replay segment format version {version}, this wsrl reads {FORMAT_VERSION}"
        ));
    }
    let (obs_dim, act_dim) = (u32_at(12) as usize, u32_at(16) as usize);
    let (start, count) = (u64_at(24), u64_at(32));
    if (obs_dim, act_dim) != (into.obs_dim, into.act_dim) || (start, count) != (r.start, r.count) {
        return Err(format!(
            "header says transitions {start}..{} with obs_dim {obs_dim}, act_dim {act_dim}; \
             expected {}..{} with {}, {}",
            start.saturating_add(count),
            r.start,
            r.start + r.count,
            into.obs_dim,
            into.act_dim
        ));
    }
    let want = segment_payload_len(count, obs_dim, act_dim)
        .and_then(|p| p.checked_add((SEGMENT_HEADER + CHECKSUM) as u64));
    if want != Some(len) {
        return Err(format!(
            "truncated or padded: {len} bytes, a segment of {count} transitions has {}",
            want.map_or("more".to_string(), |w| w.to_string())
        ));
    }
    if start != into.first + into.len() as u64 {
        return Err(format!(
            "starts at transition {start}, but the previous segment ends at {}",
            into.first + into.len() as u64
        ));
    }
    let mut hasher = blake3::Hasher::new();
    hasher.update(&header);
    let mut buf = vec![0u8; 1 << 20];
    let n = count as usize;
    let mut floats = |values: usize, out: &mut Vec<f32>| -> Result<(), String> {
        let mut left = values * 4;
        while left > 0 {
            let take = left.min(buf.len());
            reader.read_exact(&mut buf[..take]).map_err(cannot)?;
            hasher.update(&buf[..take]);
            out.extend(
                buf[..take]
                    .chunks_exact(4)
                    .map(|b| f32::from_le_bytes([b[0], b[1], b[2], b[3]])),
            );
            left -= take;
        }
        Ok(())
    };
    floats(n * obs_dim, &mut into.obs0)?;
    floats(n * act_dim, &mut into.actions)?;
    floats(n, &mut into.rewards)?;
    floats(n * obs_dim, &mut into.obs1)?;
    let mut terminals = vec![0u8; n];
    reader.read_exact(&mut terminals).map_err(cannot)?;
    hasher.update(&terminals);
    let mut footer = [0u8; CHECKSUM];
    reader.read_exact(&mut footer).map_err(cannot)?;
    let sum = hasher.finalize();
    if sum.as_bytes() != &footer {
        return Err("checksum mismatch (corrupted)".to_string());
    }
    if sum.to_hex().as_str() != r.checksum {
        return Err(
            "is a valid segment but not the one the checkpoint wrote (checksum differs)".into(),
        );
    }
    if let Some(bad) = terminals.iter().find(|&&b| b > 1) {
        return Err(format!("terminal flag {bad} is neither 0 nor 1"));
    }
    into.terminals.extend(terminals.iter().map(|&b| b == 1));
    Ok(())
}

/// Loads the replay a checkpoint covers, trimmed to its window; `Err((file, problem))`.
pub(crate) fn load_replay(
    dir: &Path,
    obs_dim: usize,
    act_dim: usize,
    total: u64,
    window: u64,
    segments: &[SegmentRef],
) -> Result<ReplayColumns, (PathBuf, String)> {
    let first = segments.first().map_or(total, |s| s.start);
    let mut out = ReplayColumns {
        obs_dim,
        act_dim,
        first,
        total,
        ..Default::default()
    };
    let held: u64 = segments.iter().map(|s| s.count).sum();
    let reserve = held as usize;
    out.obs0.reserve_exact(reserve * obs_dim);
    out.obs1.reserve_exact(reserve * obs_dim);
    out.actions.reserve_exact(reserve * act_dim);
    out.rewards.reserve_exact(reserve);
    out.terminals.reserve_exact(reserve);
    for s in segments {
        let path = dir.join(&s.file);
        read_segment(&path, s, &mut out).map_err(|p| (path, p))?;
    }
    if out.first + out.len() as u64 != total {
        return Err((
            dir.to_path_buf(),
            format!(
                "segments hold transitions {}..{}, the checkpoint says {total} were added",
                out.first,
                out.first + out.len() as u64
            ),
        ));
    }
    let keep = window.min(total);
    let excess = (out.len() as u64).saturating_sub(keep);
    out.drop_front(excess as usize);
    Ok(out)
}

/// The segments still needed after adding `new` to `prev`: those overlapping the last
/// `window` transitions of `total`.
pub(crate) fn live_segments(
    prev: &[SegmentRef],
    new: Option<SegmentRef>,
    total: u64,
    window: u64,
) -> Vec<SegmentRef> {
    let from = total.saturating_sub(window);
    prev.iter()
        .cloned()
        .chain(new)
        .filter(|s| s.start + s.count > from)
        .collect()
}

/// `(epoch, path)` of every checkpoint blob in `dir`, newest first.
pub(crate) fn list_blobs(dir: &Path) -> Result<Vec<(u32, PathBuf)>, StoreError> {
    let mut out = Vec::new();
    for (name, path) in list_dir(dir)? {
        if let Some(e) = parse_blob_name(&name) {
            out.push((e, path));
        }
    }
    out.sort_by_key(|b| std::cmp::Reverse(b.0));
    Ok(out)
}

/// `(name, path)` of the entries of `dir` (none if it does not exist).
pub(crate) fn list_dir(dir: &Path) -> Result<Vec<(String, PathBuf)>, StoreError> {
    let entries = match fs::read_dir(dir) {
        Ok(e) => e,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(Vec::new()),
        Err(e) => return Err(io(dir, "list")(e)),
    };
    let mut out = Vec::new();
    for entry in entries {
        let entry = entry.map_err(io(dir, "list"))?;
        out.push((
            entry.file_name().to_string_lossy().into_owned(),
            entry.path(),
        ));
    }
    Ok(out)
}

mod record;
#[cfg(test)]
pub(crate) mod tests;
mod v1;
mod v2;
