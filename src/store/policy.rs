//! `policy.safetensors`: a done run's trained policy in the format the ecosystem reads
//! (Hugging Face's safetensors, as rl-zoo's agents and most published weights ship), beside
//! its records. Every actor variable is a tensor under its own scope name
//! (`commander/dense_0/kernel`, `leg/branch_1/ln/gamma`: `[fan_in, fan_out]` kernels, as the
//! original's TensorFlow had them), with `obs_norm/mean` and `obs_norm/std`; the header's
//! metadata (strings) holds the rest an evaluation needs: the layout as JSON, layer norm,
//! the normaliser's clip, the action rule and scale, and the run it came from.
//!
//! `scripts/policy_numpy.py` reads it with numpy alone (`docs/policies.md`).

use std::collections::HashMap;
use std::path::Path;

use safetensors::tensor::{Dtype, SafeTensors, TensorView};

use super::atomic;
use super::error::{StoreError, io};
use crate::nn::{Actor, ActorLayout};
use crate::run::{ActionRule, TrainedPolicy};

/// A run's policy file.
pub const POLICY_FILE: &str = "policy.safetensors";
/// The `format` the header's metadata names.
pub const POLICY_FORMAT: &str = "wsrl-policy/1";
/// The header's one metadata key; its value is a JSON object of everything but the tensors.
pub const META_KEY: &str = "wsrl";

/// Where the policy came from, written into the header for people and tools (not needed to
/// evaluate it).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct PolicyOrigin {
    /// The cell's full hash.
    pub cell: String,
    /// The seed index.
    pub seed_index: u32,
    /// The last recorded eval return (the mean of its episodes), which `wsrl play` re-makes.
    pub eval_return: f64,
}

/// The bytes of `policy`'s file.
pub fn encode(policy: &TrainedPolicy, origin: &PolicyOrigin) -> Result<Vec<u8>, String> {
    let actor = policy.actor()?;
    let mut tensors: Vec<(String, Vec<usize>, Vec<u8>)> = Vec::new();
    for info in actor.params_info() {
        let data = &policy.params[info.range()];
        tensors.push((info.name.clone(), info.shape.clone(), le_bytes(data)));
    }
    let d = policy.layout.obs_dim;
    tensors.push(("obs_norm/mean".into(), vec![d], le_bytes(&policy.obs_mean)));
    tensors.push(("obs_norm/std".into(), vec![d], le_bytes(&policy.obs_std)));
    let views = tensors
        .iter()
        .map(|(name, shape, bytes)| {
            TensorView::new(Dtype::F32, shape.clone(), bytes)
                .map(|v| (name.clone(), v))
                .map_err(|e| format!("tensor {name}: {e}"))
        })
        .collect::<Result<Vec<_>, _>>()?;
    // One metadata entry, a JSON object: safetensors keeps metadata in a HashMap, whose
    // order (and so the file's bytes) would change from one write to the next with more.
    let header = serde_json::json!({
        "format": POLICY_FORMAT,
        "algorithm": policy.algorithm,
        "env": policy.robot.id(),
        "arch": policy.arch.id(),
        "layout": policy.layout,
        "layer_norm": policy.layer_norm,
        "ln_eps": policy.ln_eps,
        "normalize": policy.normalize,
        "obs_clip": policy.obs_clip,
        "action_rule": policy.action_rule.name(),
        "action_high": policy.action_high,
        "seed": policy.seed,
        "epoch": policy.epoch,
        "eval_episodes": policy.eval_episodes,
        "cell": origin.cell,
        "seed_index": origin.seed_index,
        "eval_return": origin.eval_return,
    });
    let meta = HashMap::from([(META_KEY.to_string(), header.to_string())]);
    safetensors::serialize(views, Some(meta)).map_err(|e| e.to_string())
}

/// Writes `policy` to `path` atomically.
pub fn write(path: &Path, policy: &TrainedPolicy, origin: &PolicyOrigin) -> Result<(), StoreError> {
    let bytes = encode(policy, origin).map_err(|problem| StoreError::Corrupt {
        path: path.to_path_buf(),
        problem: format!("cannot encode the policy: {problem}"),
    })?;
    atomic::write_bytes(path, &bytes)
}

/// Reads the policy file at `path`.
pub fn read(path: &Path) -> Result<(TrainedPolicy, PolicyOrigin), StoreError> {
    let bytes = std::fs::read(path).map_err(io(path, "read"))?;
    decode(&bytes).map_err(|problem| StoreError::Corrupt {
        path: path.to_path_buf(),
        problem,
    })
}

/// The policy in `bytes` (a policy file's).
pub fn decode(bytes: &[u8]) -> Result<(TrainedPolicy, PolicyOrigin), String> {
    let (_, header) = SafeTensors::read_metadata(bytes).map_err(|e| e.to_string())?;
    let meta = header
        .metadata()
        .clone()
        .ok_or("no metadata in the header: not a wsrl policy file")?;
    let text = meta
        .get(META_KEY)
        .ok_or_else(|| format!("no '{META_KEY}' entry in the header's metadata"))?;
    let doc: serde_json::Value =
        serde_json::from_str(text).map_err(|e| format!("metadata '{META_KEY}': {e}"))?;
    let field = |k: &str| doc.get(k).ok_or_else(|| format!("metadata has no '{k}'"));
    let get = |k: &str| {
        field(k)?
            .as_str()
            .ok_or_else(|| format!("metadata '{k}' is not a string"))
    };
    fn parse<T: serde::de::DeserializeOwned>(
        k: &str,
        v: Result<&serde_json::Value, String>,
    ) -> Result<T, String> {
        let v = v?;
        serde_json::from_value(v.clone()).map_err(|e| format!("metadata '{k}' = {v}: {e}"))
    }
    let format = get("format")?;
    if format != POLICY_FORMAT {
        return Err(format!(
            "format '{format}', this build reads '{POLICY_FORMAT}'"
        ));
    }
    let env = get("env")?;
    let robot = crate::env::Robot::from_id(env).ok_or_else(|| format!("unknown env '{env}'"))?;
    let arch_id = get("arch")?;
    let arch = crate::arch::Arch::from_id(arch_id).ok_or_else(|| {
        format!("architecture '{arch_id}' is not known (a declared one: read its cell first)")
    })?;
    let layout: ActorLayout = parse("layout", field("layout"))?;
    let rule = get("action_rule")?;
    let action_rule =
        ActionRule::from_name(rule).ok_or_else(|| format!("unknown action rule '{rule}'"))?;
    let layer_norm = parse("layer_norm", field("layer_norm"))?;
    let ln_eps = parse("ln_eps", field("ln_eps"))?;
    layout.validate()?;
    let actor = Actor::new(layout.clone(), layer_norm, ln_eps);
    let st = SafeTensors::deserialize(bytes).map_err(|e| e.to_string())?;
    let tensor = |name: &str, shape: &[usize]| -> Result<Vec<f32>, String> {
        let t = st
            .tensor(name)
            .map_err(|e| format!("tensor '{name}': {e}"))?;
        if t.dtype() != Dtype::F32 || t.shape() != shape {
            return Err(format!(
                "tensor '{name}' is {:?} {:?}, expected F32 {shape:?}",
                t.dtype(),
                t.shape()
            ));
        }
        Ok(t.data()
            .chunks_exact(4)
            .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]]))
            .collect())
    };
    let mut params = vec![0.0f32; actor.num_params()];
    for info in actor.params_info() {
        params[info.range()].copy_from_slice(&tensor(&info.name, &info.shape)?);
    }
    let d = layout.obs_dim;
    let policy = TrainedPolicy {
        algorithm: get("algorithm")?.to_string(),
        robot,
        arch,
        layout,
        layer_norm,
        ln_eps,
        params,
        normalize: parse("normalize", field("normalize"))?,
        obs_mean: tensor("obs_norm/mean", &[d])?,
        obs_std: tensor("obs_norm/std", &[d])?,
        obs_clip: parse("obs_clip", field("obs_clip"))?,
        action_rule,
        action_high: parse("action_high", field("action_high"))?,
        seed: parse("seed", field("seed"))?,
        epoch: parse("epoch", field("epoch"))?,
        eval_episodes: parse("eval_episodes", field("eval_episodes"))?,
    };
    let origin = PolicyOrigin {
        cell: get("cell")?.to_string(),
        seed_index: parse("seed_index", field("seed_index"))?,
        eval_return: parse("eval_return", field("eval_return"))?,
    };
    Ok((policy, origin))
}

/// The trainer state of the checkpoint a done run keeps at its last epoch, without its
/// replay (a few MB of the blob, not the GB of segments), and the last recorded eval return:
/// what a policy file is made from for a run done before runs kept one. `None` if the run
/// keeps no checkpoint there (`--no-final-checkpoint`, or done before final checkpoints).
pub fn final_state<S: serde::de::DeserializeOwned>(
    run_dir: &Path,
    manifest: &super::Manifest,
) -> Result<Option<(S, f64)>, StoreError> {
    let epoch = manifest.epochs_goal;
    let path = run_dir.join(super::checkpoint::blob_name(epoch));
    if !path.exists() {
        return Ok(None);
    }
    let body: super::checkpoint::Body<S> =
        super::checkpoint::read_blob(&path).map_err(|problem| StoreError::Corrupt {
            path: path.clone(),
            problem,
        })?;
    let ours = body.cell_hash == manifest.cell_hash.to_hex()
        && body.seed_index == manifest.seed_index
        && body.epoch == epoch;
    if !ours || body.state_type != std::any::type_name::<S>() {
        return Err(StoreError::Corrupt {
            path,
            problem: format!(
                "holds cell {} seed {} epoch {} ({}), not this run's last epoch",
                &body.cell_hash[..body.cell_hash.len().min(12)],
                body.seed_index,
                body.epoch,
                body.state_type
            ),
        });
    }
    let last = body.records.last().map_or(f64::NAN, |r| r.eval_return);
    Ok(Some((body.state, last)))
}

fn le_bytes(v: &[f32]) -> Vec<u8> {
    v.iter().flat_map(|x| x.to_le_bytes()).collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::arch::Arch;
    use crate::env::Robot;

    fn policy(arch: Arch) -> TrainedPolicy {
        let robot = Robot::ANT;
        let layout = crate::arch::layout(arch, robot, 128).unwrap();
        let actor = Actor::new(layout.clone(), true, 1e-12);
        let params = (0..actor.num_params())
            .map(|i| (i as f32 * 0.731).sin() * 1e-3)
            .collect();
        let d = robot.obs_dim();
        TrainedPolicy {
            algorithm: "ddpg".into(),
            robot,
            arch,
            layout,
            layer_norm: true,
            ln_eps: 1e-12,
            params,
            normalize: true,
            obs_mean: (0..d).map(|i| i as f32 / 7.0).collect(),
            obs_std: vec![0.3; d],
            obs_clip: 5.0,
            action_rule: ActionRule::ClipTanh,
            action_high: robot.action_high(),
            seed: 72314,
            epoch: 1000,
            eval_episodes: 5,
        }
    }

    #[test]
    fn a_policy_file_reads_back_to_the_same_bits() {
        for arch in [Arch::BASELINE, Arch::COMMANDER2_CONTROLLER2] {
            let p = policy(arch);
            let origin = PolicyOrigin {
                cell: "ab".repeat(32),
                seed_index: 3,
                eval_return: 1234.5678901234,
            };
            let bytes = encode(&p, &origin).unwrap();
            let (back, o) = decode(&bytes).unwrap();
            assert_eq!(back, p);
            assert_eq!(o, origin);
            assert_eq!(back.ln_eps.to_bits(), p.ln_eps.to_bits());
            // Encoding is deterministic: a re-pack writes the same bytes.
            assert!(encode(&back, &o).unwrap() == bytes, "the bytes differ");
        }
    }

    #[test]
    fn a_file_that_is_not_a_policy_is_refused_with_why() {
        assert!(decode(b"not a safetensors file").is_err());
        let p = policy(Arch::BASELINE);
        let mut bytes = encode(&p, &PolicyOrigin::default()).unwrap();
        let n = bytes.len();
        bytes.truncate(n - 4);
        assert!(decode(&bytes).is_err(), "truncated data");
    }
}
