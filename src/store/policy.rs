//! `policy.safetensors`: a done run's trained policy in the format the ecosystem reads
//! (Hugging Face's safetensors, as rl-zoo's agents and most published weights ship), beside
//! its records. Every actor variable is a tensor under its own scope name
//! (`commander/dense_0/kernel`, `leg/branch_1/ln/gamma`: `[fan_in, fan_out]` kernels, as the
//! original's TensorFlow had them), with the observation statistics (`obs_norm/mean` and
//! `obs_norm/std` in f32 for DDPG's normaliser, `obs_norm/mean` and `obs_norm/var` in f64 for
//! PPO's `VecNormalize`, none for SAC's raw observations); the header's metadata (strings)
//! holds the rest an evaluation needs: the layout as JSON, layer norm, the normaliser's
//! kind and clip, the action rule and scale, and the run it came from.
//!
//! Two format versions: `wsrl-policy/1` (DDPG's normaliser and action rule, the published
//! paper runs' files) and `wsrl-policy/2`, which adds the `obs_norm` field and the rules of
//! SAC and PPO. A policy that version 1 describes is written as version 1, byte for byte as
//! before version 2 existed; everything else as version 2, which a reader of version 1
//! refuses by its `format` instead of misreading.
//!
//! `scripts/policy_numpy.py` reads it with numpy alone (`docs/policies.md`).

use std::collections::HashMap;
use std::path::Path;

use safetensors::tensor::{Dtype, SafeTensors, TensorView};
use serde_json::{Map, Value, json};

use super::atomic;
use super::error::{StoreError, io};
use crate::nn::{Actor, ActorLayout};
use crate::run::{ActionRule, ObsNorm, TrainedPolicy};

/// A run's policy file.
pub const POLICY_FILE: &str = "policy.safetensors";
/// The `format` of a file version 1 describes: DDPG's normaliser (`mean-std`) and action rule
/// (`clip-tanh`), with no `obs_norm` field.
pub const POLICY_FORMAT: &str = "wsrl-policy/1";
/// The `format` of every other file: `obs_norm` names the observation rule, and the action
/// rules include SAC's and PPO's.
pub const POLICY_FORMAT_2: &str = "wsrl-policy/2";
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
    let mut tensors: Vec<(String, Dtype, Vec<usize>, Vec<u8>)> = Vec::new();
    for info in actor.params_info() {
        let data = &policy.params[info.range()];
        tensors.push((
            info.name.clone(),
            Dtype::F32,
            info.shape.clone(),
            le_bytes(data),
        ));
    }
    let d = policy.layout.obs_dim;
    // One metadata entry, a JSON object: safetensors keeps metadata in a HashMap, whose
    // order (and so the file's bytes) would change from one write to the next with more.
    // serde_json's objects keep their keys sorted, so the order is fixed whatever is added.
    let mut header = match json!({
        "algorithm": policy.algorithm,
        "env": policy.robot.id(),
        "arch": policy.arch.id(),
        "layout": policy.layout,
        "layer_norm": policy.layer_norm,
        "ln_eps": policy.ln_eps,
        "action_rule": policy.action_rule.name(),
        "action_high": policy.action_high,
        "seed": policy.seed,
        "epoch": policy.epoch,
        "eval_episodes": policy.eval_episodes,
        "cell": origin.cell,
        "seed_index": origin.seed_index,
        "eval_return": origin.eval_return,
    }) {
        Value::Object(m) => m,
        _ => unreachable!("json! of an object"),
    };
    let mut put = |k: &str, v: Value| header.insert(k.to_string(), v);
    match &policy.obs_norm {
        ObsNorm::MeanStd {
            enabled,
            mean,
            std,
            clip,
        } => {
            put("normalize", json!(enabled));
            put("obs_clip", json!(clip));
            tensors.push(("obs_norm/mean".into(), Dtype::F32, vec![d], le_bytes(mean)));
            tensors.push(("obs_norm/std".into(), Dtype::F32, vec![d], le_bytes(std)));
        }
        ObsNorm::MeanVar {
            mean,
            var,
            clip,
            eps,
        } => {
            put("obs_clip", json!(clip));
            put("obs_eps", json!(eps));
            tensors.push((
                "obs_norm/mean".into(),
                Dtype::F64,
                vec![d],
                le_bytes64(mean),
            ));
            tensors.push(("obs_norm/var".into(), Dtype::F64, vec![d], le_bytes64(var)));
        }
        ObsNorm::Raw => {}
    }
    if version_1(policy) {
        put("format", json!(POLICY_FORMAT));
    } else {
        put("format", json!(POLICY_FORMAT_2));
        put("obs_norm", json!(policy.obs_norm.name()));
    }
    let views = tensors
        .iter()
        .map(|(name, dtype, shape, bytes)| {
            TensorView::new(*dtype, shape.clone(), bytes)
                .map(|v| (name.clone(), v))
                .map_err(|e| format!("tensor {name}: {e}"))
        })
        .collect::<Result<Vec<_>, _>>()?;
    let meta = HashMap::from([(META_KEY.to_string(), Value::Object(header).to_string())]);
    safetensors::serialize(views, Some(meta)).map_err(|e| e.to_string())
}

/// Whether version 1 describes `policy` (DDPG's normaliser and action rule): then it is
/// written as version 1, the bytes every DDPG file has had.
fn version_1(policy: &TrainedPolicy) -> bool {
    matches!(policy.obs_norm, ObsNorm::MeanStd { .. }) && policy.action_rule == ActionRule::ClipTanh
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

/// The policy in `bytes` (a policy file's, of either version).
pub fn decode(bytes: &[u8]) -> Result<(TrainedPolicy, PolicyOrigin), String> {
    let (_, header) = SafeTensors::read_metadata(bytes).map_err(|e| e.to_string())?;
    let meta = header
        .metadata()
        .clone()
        .ok_or("no metadata in the header: not a wsrl policy file")?;
    let text = meta
        .get(META_KEY)
        .ok_or_else(|| format!("no '{META_KEY}' entry in the header's metadata"))?;
    let doc: Map<String, Value> =
        serde_json::from_str(text).map_err(|e| format!("metadata '{META_KEY}': {e}"))?;
    let field = |k: &str| doc.get(k).ok_or_else(|| format!("metadata has no '{k}'"));
    let get = |k: &str| {
        field(k)?
            .as_str()
            .ok_or_else(|| format!("metadata '{k}' is not a string"))
    };
    fn parse<T: serde::de::DeserializeOwned>(
        k: &str,
        v: Result<&Value, String>,
    ) -> Result<T, String> {
        let v = v?;
        serde_json::from_value(v.clone()).map_err(|e| format!("metadata '{k}' = {v}: {e}"))
    }
    let format = get("format")?;
    let obs_kind = match format {
        POLICY_FORMAT => "mean-std",
        POLICY_FORMAT_2 => get("obs_norm")?,
        _ => {
            return Err(format!(
                "format '{format}', this build reads '{POLICY_FORMAT}' and '{POLICY_FORMAT_2}'"
            ));
        }
    };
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
    if format == POLICY_FORMAT && action_rule != ActionRule::ClipTanh {
        return Err(format!(
            "action rule '{rule}' in a '{POLICY_FORMAT}' file (version 1 has only 'clip-tanh')"
        ));
    }
    let layer_norm = parse("layer_norm", field("layer_norm"))?;
    let ln_eps = parse("ln_eps", field("ln_eps"))?;
    layout.validate()?;
    let actor = Actor::new(layout.clone(), layer_norm, ln_eps);
    let st = SafeTensors::deserialize(bytes).map_err(|e| e.to_string())?;
    let tensor = |name: &str, dtype: Dtype, shape: &[usize]| -> Result<Vec<u8>, String> {
        let t = st
            .tensor(name)
            .map_err(|e| format!("tensor '{name}': {e}"))?;
        if t.dtype() != dtype || t.shape() != shape {
            return Err(format!(
                "tensor '{name}' is {:?} {:?}, expected {dtype:?} {shape:?}",
                t.dtype(),
                t.shape()
            ));
        }
        Ok(t.data().to_vec())
    };
    let f32s = |name: &str, shape: &[usize]| -> Result<Vec<f32>, String> {
        Ok(tensor(name, Dtype::F32, shape)?
            .chunks_exact(4)
            .map(|c| f32::from_le_bytes(c.try_into().expect("4 bytes")))
            .collect())
    };
    let f64s = |name: &str, shape: &[usize]| -> Result<Vec<f64>, String> {
        Ok(tensor(name, Dtype::F64, shape)?
            .chunks_exact(8)
            .map(|c| f64::from_le_bytes(c.try_into().expect("8 bytes")))
            .collect())
    };
    let mut params = vec![0.0f32; actor.num_params()];
    for info in actor.params_info() {
        params[info.range()].copy_from_slice(&f32s(&info.name, &info.shape)?);
    }
    let d = [layout.obs_dim];
    let obs_norm = match obs_kind {
        "mean-std" => ObsNorm::MeanStd {
            enabled: parse("normalize", field("normalize"))?,
            mean: f32s("obs_norm/mean", &d)?,
            std: f32s("obs_norm/std", &d)?,
            clip: parse("obs_clip", field("obs_clip"))?,
        },
        "mean-var" => ObsNorm::MeanVar {
            mean: f64s("obs_norm/mean", &d)?,
            var: f64s("obs_norm/var", &d)?,
            clip: parse("obs_clip", field("obs_clip"))?,
            eps: parse("obs_eps", field("obs_eps"))?,
        },
        "none" => ObsNorm::Raw,
        other => {
            return Err(format!(
                "metadata 'obs_norm' = '{other}': not 'mean-std', 'mean-var' or 'none'"
            ));
        }
    };
    let policy = TrainedPolicy {
        algorithm: get("algorithm")?.to_string(),
        robot,
        arch,
        layout,
        layer_norm,
        ln_eps,
        params,
        obs_norm,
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

fn le_bytes64(v: &[f64]) -> Vec<u8> {
    v.iter().flat_map(|x| x.to_le_bytes()).collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::arch::Arch;
    use crate::env::Robot;
    use crate::nn::ActorOutput;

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
            obs_norm: ObsNorm::MeanStd {
                enabled: true,
                mean: (0..d).map(|i| i as f32 / 7.0).collect(),
                std: vec![0.3; d],
                clip: 5.0,
            },
            action_rule: ActionRule::ClipTanh,
            action_high: robot.action_high(),
            seed: 72314,
            epoch: 1000,
            eval_episodes: 5,
        }
    }

    /// As SAC's (raw observations, the mean's tanh) or PPO's (f64 statistics, the clipped
    /// mean) file would have it.
    fn gaussian_policy(arch: Arch, rule: ActionRule) -> TrainedPolicy {
        let mut p = policy(arch);
        p.layout.output = ActorOutput::Linear;
        let d = p.robot.obs_dim();
        p.action_rule = rule;
        (p.algorithm, p.obs_norm) = match rule {
            ActionRule::TanhMean => ("sac".into(), ObsNorm::Raw),
            _ => (
                "ppo".into(),
                ObsNorm::MeanVar {
                    // Values f32 cannot hold: the file must keep every bit of them.
                    mean: (0..d)
                        .map(|i| (i as f64 / 7.0).sin() * 1e-3 + 0.1)
                        .collect(),
                    var: (0..d).map(|i| 1.0 + (i as f64).sqrt() / 3.0).collect(),
                    clip: 10.0,
                    eps: 1e-8,
                },
            ),
        };
        p
    }

    fn round_trip(p: &TrainedPolicy) -> Vec<u8> {
        let origin = PolicyOrigin {
            cell: "ab".repeat(32),
            seed_index: 3,
            eval_return: 1234.5678901234,
        };
        let bytes = encode(p, &origin).unwrap();
        let (back, o) = decode(&bytes).unwrap();
        assert_eq!(&back, p);
        assert_eq!(o, origin);
        assert_eq!(back.ln_eps.to_bits(), p.ln_eps.to_bits());
        // Encoding is deterministic: a re-pack writes the same bytes.
        assert!(encode(&back, &o).unwrap() == bytes, "the bytes differ");
        bytes
    }

    fn format_of(bytes: &[u8]) -> String {
        let (_, header) = SafeTensors::read_metadata(bytes).unwrap();
        let doc: Value =
            serde_json::from_str(&header.metadata().clone().unwrap()[META_KEY]).expect("json");
        doc["format"].as_str().unwrap().to_string()
    }

    #[test]
    fn a_policy_file_reads_back_to_the_same_bits() {
        for arch in [Arch::BASELINE, Arch::COMMANDER2_CONTROLLER2] {
            let bytes = round_trip(&policy(arch));
            assert_eq!(
                format_of(&bytes),
                POLICY_FORMAT,
                "DDPG's files stay version 1"
            );
            for rule in [ActionRule::TanhMean, ActionRule::ClipMean] {
                let p = gaussian_policy(arch, rule);
                let bytes = round_trip(&p);
                assert_eq!(format_of(&bytes), POLICY_FORMAT_2, "{rule:?}");
                if let ObsNorm::MeanVar { mean, .. } = &p.obs_norm {
                    assert!(mean.iter().any(|&m| f64::from(m as f32) != m));
                }
            }
        }
    }

    /// `bytes` with every `from` replaced by `to` (as long).
    fn replaced(bytes: &[u8], from: &[u8], to: &[u8]) -> Vec<u8> {
        assert_eq!(from.len(), to.len());
        let mut out = bytes.to_vec();
        let mut i = 0;
        while i + from.len() <= out.len() {
            if &out[i..i + from.len()] == from {
                out[i..i + from.len()].copy_from_slice(to);
                i += from.len();
            } else {
                i += 1;
            }
        }
        assert!(out != bytes, "nothing replaced");
        out
    }

    #[test]
    fn a_file_that_is_not_a_policy_is_refused_with_why() {
        assert!(decode(b"not a safetensors file").is_err());
        let p = policy(Arch::BASELINE);
        let mut bytes = encode(&p, &PolicyOrigin::default()).unwrap();
        let n = bytes.len();
        bytes.truncate(n - 4);
        assert!(decode(&bytes).is_err(), "truncated data");
        // A version-1 header cannot name a rule version 1 does not have.
        let ddpg = encode(&p, &PolicyOrigin::default()).unwrap();
        let err = decode(&replaced(&ddpg, b"clip-tanh", b"clip-mean")).unwrap_err();
        assert!(err.contains("version 1 has only 'clip-tanh'"), "{err}");
        // A PPO file without its variance tensor says which tensor is missing.
        let ppo = gaussian_policy(Arch::BASELINE, ActionRule::ClipMean);
        let bytes = encode(&ppo, &PolicyOrigin::default()).unwrap();
        let err = decode(&replaced(&bytes, b"obs_norm/var", b"obs_norm/vax")).unwrap_err();
        assert!(err.contains("obs_norm/var"), "{err}");
    }
}
