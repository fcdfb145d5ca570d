//! A task's behaviour-policy weights (store schema 2, docs/dataset.md §2.4 "Policy files"): the
//! SAC actor of every checkpoint, one safetensors file per task beside its data, read by the
//! OOD-behaviour protocol (docs/protocols.md §4.8).

use std::collections::{BTreeMap, HashMap};
use std::path::Path;

use omrl_agents::nn::LayerWeights;
use safetensors::tensor::{Dtype, TensorView};

use super::error::StoreError;
use super::task_data::{TaskFileMeta, parse_store_file};

/// The actor of one behaviour checkpoint.
#[derive(Debug, Clone, PartialEq)]
pub struct CheckpointPolicy {
    /// The checkpoint label (the task file's `checkpoint` column).
    pub label: u32,
    /// The actor's linear layers, input side first.
    pub layers: Vec<LayerWeights>,
}

/// Policy file name for task `task`.
pub fn policy_file_name(task: usize) -> String {
    format!("task_{task:02}.policy.safetensors")
}

fn tensor_name(label: u32, layer: usize, part: &str) -> String {
    format!("checkpoint.{label}.layer.{layer}.{part}")
}

fn le_bytes(values: &[f32]) -> Vec<u8> {
    values.iter().flat_map(|v| v.to_le_bytes()).collect()
}

/// The file's bytes: tensors `checkpoint.<label>.layer.<i>.weight` (`[in, out]`) and `.bias`
/// (`[out]`), F32, with `meta` as the one header key `omrl` (deterministic bytes).
pub(super) fn to_safetensors(policies: &[CheckpointPolicy], meta: &TaskFileMeta) -> Vec<u8> {
    let mut tensors: Vec<(String, Vec<usize>, Vec<u8>)> = Vec::new();
    for p in policies {
        for (i, layer) in p.layers.iter().enumerate() {
            tensors.push((
                tensor_name(p.label, i, "weight"),
                vec![layer.input, layer.output],
                le_bytes(&layer.weight),
            ));
            tensors.push((tensor_name(p.label, i, "bias"), vec![layer.output], le_bytes(&layer.bias)));
        }
    }
    let views: Vec<(&str, TensorView<'_>)> = tensors
        .iter()
        .map(|(name, shape, bytes)| {
            (name.as_str(), TensorView::new(Dtype::F32, shape.clone(), bytes).expect("shape matches bytes"))
        })
        .collect();
    let header = HashMap::from([("omrl".to_owned(), serde_json::to_string(meta).expect("serialisable"))]);
    safetensors::serialize(views, Some(header)).expect("in-memory serialisation cannot fail")
}

/// A layer's tensors as read: (shape, values) of the weight and of the bias, each if present.
type LayerParts = (Option<(Vec<usize>, Vec<f32>)>, Option<(Vec<usize>, Vec<f32>)>);

/// `checkpoint.<label>.layer.<i>.<part>` → (label, i, part).
fn parse_name(name: &str) -> Option<(u32, usize, &str)> {
    let rest = name.strip_prefix("checkpoint.")?;
    let (label, rest) = rest.split_once(".layer.")?;
    let (layer, part) = rest.split_once('.')?;
    matches!(part, "weight" | "bias").then_some(())?;
    Some((label.parse().ok()?, layer.parse().ok()?, part))
}

/// Parses and validates a policy file: its header, every tensor named as [`to_safetensors`]
/// writes them, F32, finite, each checkpoint's layers numbered from 0 and chained (each layer's
/// input is the previous one's output) with an observation-wide input and a `2·action_dim`-wide
/// output (the tanh-Gaussian head). Checkpoints come back by increasing label. Errors name `path`.
pub(super) fn from_safetensors(
    bytes: &[u8],
    path: &Path,
    obs_dim: usize,
    action_dim: usize,
) -> Result<(Vec<CheckpointPolicy>, TaskFileMeta), StoreError> {
    let (st, meta) = parse_store_file(bytes, path)?;
    let mut parts: BTreeMap<u32, BTreeMap<usize, LayerParts>> = BTreeMap::new();
    for (name, view) in st.tensors() {
        let (label, layer, part) = parse_name(&name)
            .ok_or_else(|| StoreError::mismatch(path, format!("unexpected tensor `{name}`")))?;
        if view.dtype() != Dtype::F32 {
            return Err(StoreError::mismatch(
                path,
                format!("tensor `{name}` is {:?}, expected F32", view.dtype()),
            ));
        }
        let values: Vec<f32> =
            view.data().chunks_exact(4).map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]])).collect();
        if let Some(i) = values.iter().position(|x| !x.is_finite()) {
            return Err(StoreError::mismatch(path, format!("tensor `{name}` has a non-finite value at {i}")));
        }
        let slot = parts.entry(label).or_default().entry(layer).or_default();
        let value = Some((view.shape().to_vec(), values));
        if part == "weight" { slot.0 = value } else { slot.1 = value }
    }
    if parts.is_empty() {
        return Err(StoreError::mismatch(path, "the file holds no checkpoint"));
    }
    let mut policies = Vec::with_capacity(parts.len());
    for (label, layers) in parts {
        let mut out: Vec<LayerWeights> = Vec::with_capacity(layers.len());
        for (expect, (i, (weight, bias))) in layers.into_iter().enumerate() {
            let at = |what: &str| format!("checkpoint {label} layer {i}: {what}");
            if i != expect {
                return Err(StoreError::mismatch(path, at(&format!("layer {expect} is missing"))));
            }
            let (Some((w_shape, weight)), Some((b_shape, bias))) = (weight, bias) else {
                return Err(StoreError::mismatch(path, at("needs both a weight and a bias")));
            };
            let input = out.last().map_or(obs_dim, |l| l.output);
            if w_shape.len() != 2 || w_shape[0] != input || b_shape != [w_shape[1]] {
                return Err(StoreError::mismatch(
                    path,
                    at(&format!("weight {w_shape:?} and bias {b_shape:?} do not take a {input}-wide input")),
                ));
            }
            out.push(LayerWeights { input, output: w_shape[1], weight, bias });
        }
        if out.last().map(|l| l.output) != Some(2 * action_dim) {
            return Err(StoreError::mismatch(
                path,
                format!("checkpoint {label}: the actor's output is not 2 × the action width {action_dim}"),
            ));
        }
        policies.push(CheckpointPolicy { label, layers: out });
    }
    Ok((policies, meta))
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;

    /// Two checkpoints of a 2 → 3 → 4 actor (action width 2).
    pub(crate) fn sample() -> Vec<CheckpointPolicy> {
        let layer = |input: usize, output: usize, at: f32| LayerWeights {
            input,
            output,
            weight: (0..input * output).map(|k| at + k as f32 * 0.5).collect(),
            bias: (0..output).map(|k| -(k as f32)).collect(),
        };
        [2000, 2200]
            .into_iter()
            .map(|label| CheckpointPolicy {
                label,
                layers: vec![layer(2, 3, label as f32), layer(3, 4, 1.0)],
            })
            .collect()
    }

    fn meta() -> TaskFileMeta {
        TaskFileMeta {
            schema_version: 2,
            family: "point-robot".into(),
            task: 3,
            generator_sha256: "ab".into(),
        }
    }

    #[test]
    fn round_trip_and_deterministic_bytes() {
        let bytes = to_safetensors(&sample(), &meta());
        assert_eq!(bytes, to_safetensors(&sample(), &meta()));
        let (back, m) = from_safetensors(&bytes, Path::new("p"), 2, 2).unwrap();
        assert_eq!((back, m), (sample(), meta()));
    }

    #[test]
    fn wrong_shapes_or_values_are_refused_naming_the_checkpoint() {
        let bytes = to_safetensors(&sample(), &meta());
        let e =
            from_safetensors(&bytes, Path::new("task_03.policy.safetensors"), 3, 2).unwrap_err().to_string();
        assert!(e.contains("task_03.policy") && e.contains("checkpoint 2000 layer 0"), "{e}");
        let e = from_safetensors(&bytes, Path::new("p"), 2, 3).unwrap_err().to_string();
        assert!(e.contains("2 × the action width 3"), "{e}");
        let mut bad = sample();
        bad[1].layers[1].bias[2] = f32::INFINITY;
        let e =
            from_safetensors(&to_safetensors(&bad, &meta()), Path::new("p"), 2, 2).unwrap_err().to_string();
        assert!(e.contains("checkpoint.2200.layer.1.bias") && e.contains("non-finite"), "{e}");
        let mut unchained = sample();
        unchained[0].layers[1] =
            LayerWeights { input: 4, output: 4, weight: vec![0.0; 16], bias: vec![0.0; 4] };
        let e = from_safetensors(&to_safetensors(&unchained, &meta()), Path::new("p"), 2, 2)
            .unwrap_err()
            .to_string();
        assert!(e.contains("checkpoint 2000 layer 1") && e.contains("3-wide input"), "{e}");
        let e =
            from_safetensors(&to_safetensors(&[], &meta()), Path::new("p"), 2, 2).unwrap_err().to_string();
        assert!(e.contains("no checkpoint"), "{e}");
    }
}
