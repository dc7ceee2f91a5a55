//! [`Policy`]: a `lookout export` ONNX file, checked against a simulation preset and run with
//! tract at batch 1.
//!
//! Loading reads the model's metadata ([`ModelSpec`]) and graph signature, compares both with
//! the env it is to run in ([`ExpectedEnv`]: a preset of the simulation or a worker's spec), and refuses any difference with a
//! [`DeployError::Mismatch`] that lists them. The graph is then typed with fixed input shapes
//! (batch 1), optimised and planned once; [`Policy::act`] copies the observation into an input
//! tensor and runs the plan. tract allocates the intermediate tensors of every run (its plan
//! API has no caller-owned buffers), so a call is a few small allocations, not zero.
//!
//! Two ways to act, as Stable-Baselines3 has: [`Policy::act`] plays the mean, clipped to the
//! action bounds (`model.predict(obs, deterministic=True)`); [`Policy::act_sampled`] draws
//! `clip(action_mean + action_std * N(0, 1))` per dimension from the unclipped mean output and
//! the recorded std (`model.predict(obs, deterministic=False)`), for models that record a std.
//! The std is validated when the metadata is read and kept in the model's [`ModelSpec`]: a
//! sampled step runs the graph and draws `action_dim` normals, nothing more.

use std::path::Path;
use std::sync::Arc;

use rand::Rng;
use rand_distr::StandardNormal;
use tract_onnx::pb::tensor_shape_proto::dimension::Value as Dim;
use tract_onnx::pb::{type_proto, GraphProto, ValueInfoProto};
use tract_onnx::prelude::*;

use crate::error::DeployError;
use crate::metadata::{read_proto, ModelSpec};
use crate::spec::ExpectedEnv;

/// The optimised, planned graph.
type Plan = TypedSimplePlan<TypedModel>;
/// A plan's run state (tract's values are reference-counted, so a state stays on its thread).
type State = TypedSimpleState<TypedModel, Arc<Plan>>;

/// ONNX `TensorProto.DataType` of float32.
const ONNX_FLOAT: i32 = 1;
/// ONNX `TensorProto.DataType` of uint8.
const ONNX_UINT8: i32 = 2;
/// The outputs of a lookout export, in order: the clipped mean, the critic's value, the
/// unclipped mean.
const OUTPUTS: [&str; 3] = ["action", "value", "action_mean"];

/// A loaded model, shareable across threads; [`SharedPolicy::instance`] makes a [`Policy`].
#[derive(Clone, Debug)]
pub struct SharedPolicy {
    plan: Arc<Plan>,
    spec: Arc<ModelSpec>,
    /// Index of the vector input (`obs` or `vec`) among the graph's inputs.
    vec_input: usize,
    /// Index and shape of the map input, for map presets.
    map_input: Option<(usize, [usize; 3])>,
}

/// What one run of the graph gives.
#[derive(Debug)]
struct Outputs {
    /// The action last returned (`action_dim` values inside the action bounds).
    action: Vec<f32>,
    /// The unclipped mean of the last observation (`action_dim` values).
    action_mean: Vec<f32>,
    /// The critic's value of the last observation.
    value: f32,
}

/// A policy ready to act: the shared model plus its run state and output buffers.
#[derive(Debug)]
pub struct Policy {
    shared: SharedPolicy,
    state: State,
    out: Outputs,
}

impl Policy {
    /// Loads `path` for the preset `expected` describes; refuses a model whose metadata, inputs
    /// or outputs differ from it (the error lists every difference).
    pub fn load(path: impl AsRef<Path>, expected: &dyn ExpectedEnv) -> Result<Policy, DeployError> {
        SharedPolicy::load(path.as_ref(), expected)?.instance()
    }

    /// The action for one vector observation (`obs_dim` floats): `action_dim` values, clipped
    /// to the action bounds by the graph, exactly `PPO.predict(obs, deterministic=True)`.
    pub fn act(&mut self, obs: &[f32]) -> Result<&[f32], DeployError> {
        self.act_with_maps(obs, &[])
    }

    /// [`act`](Self::act) for map presets: `maps` is the `C x R x W` map observation (empty for
    /// vector presets).
    pub fn act_with_maps(&mut self, obs: &[f32], maps: &[u8]) -> Result<&[f32], DeployError> {
        self.shared.run(&mut self.state, &mut self.out, obs, maps)?;
        Ok(&self.out.action)
    }

    /// A sampled action for one observation (`maps` as in [`act_with_maps`](Self::act_with_maps)),
    /// as `PPO.predict(obs, deterministic=False)` plays: for each dimension i in order, one
    /// standard normal draw z from `rng` and `clip(action_mean[i] + action_std[i] * z,
    /// action_low, action_high)`. The same `rng` state gives the same action. A model whose
    /// export records no std (gSDE, SAC, TD3, TQC) returns [`DeployError::NoActionStd`],
    /// runs nothing and draws nothing. The std is the one validated at load (a step neither
    /// validates nor copies it).
    pub fn act_sampled(
        &mut self,
        obs: &[f32],
        maps: &[u8],
        rng: &mut impl Rng,
    ) -> Result<&[f32], DeployError> {
        let shared = &self.shared;
        let std = shared.sampling_std()?;
        let out = &mut self.out;
        shared.run(&mut self.state, out, obs, maps)?;
        // The bounds are the simulation's (checked at load), so low < high and clamp is safe.
        let (low, high) = (shared.spec.spaces.action_low, shared.spec.spaces.action_high);
        for ((action, &mean), &std) in out.action.iter_mut().zip(&out.action_mean).zip(std) {
            let z: f32 = rng.sample(StandardNormal);
            *action = (mean + std * z).clamp(low, high);
        }
        Ok(&out.action)
    }

    /// The critic's value of the last observation acted on.
    pub fn value(&self) -> f32 {
        self.out.value
    }

    /// The unclipped mean of the last observation acted on (`action_dim` values; may lie
    /// outside the action bounds).
    pub fn action_mean(&self) -> &[f32] {
        &self.out.action_mean
    }

    /// What the model records about itself.
    pub fn spec(&self) -> &ModelSpec {
        &self.shared.spec
    }

    /// The std [`act_sampled`](Self::act_sampled) samples with, as
    /// [`SharedPolicy::sampling_std`].
    pub fn sampling_std(&self) -> Result<&[f32], DeployError> {
        self.shared.sampling_std()
    }

    /// The shared model, to make more instances (one per thread).
    pub fn shared(&self) -> &SharedPolicy {
        &self.shared
    }
}

impl SharedPolicy {
    /// Loads and checks `path` (see [`Policy::load`]).
    pub fn load(path: &Path, expected: &dyn ExpectedEnv) -> Result<SharedPolicy, DeployError> {
        let proto = read_proto(path)?;
        let spec = ModelSpec::of_proto(&proto)?;
        let graph = proto.graph.as_ref().ok_or_else(|| DeployError::Read {
            path: path.to_owned(),
            problem: "the file holds no graph".into(),
        })?;
        let mut differences = spec.differences(expected)?;
        differences.extend(signature_differences(graph, &spec, expected));
        let mismatch = |differences| DeployError::Mismatch {
            path: path.to_owned(),
            preset: expected.preset().to_owned(),
            profile: expected.profile_name().to_owned(),
            differences,
        };
        if !differences.is_empty() {
            return Err(mismatch(differences));
        }
        let prepare = |e: TractError| DeployError::Model {
            path: path.to_owned(),
            problem: format!("{e:#}"),
        };
        let mut model = tract_onnx::onnx()
            .model_for_proto_model(&proto)
            .map_err(prepare)?;
        let spaces = expected.spaces();
        let map_shape = spaces.map_shape.map(|shape| shape.map(|d| d as usize));
        let (mut vec_input, mut map_input) = (0, None);
        for (index, name) in input_names(graph).iter().enumerate() {
            let fact: InferenceFact = match (name.as_str(), map_shape) {
                ("map", Some(shape @ [c, r, w])) => {
                    map_input = Some((index, shape));
                    u8::fact([1, c, r, w]).into()
                }
                _ => {
                    vec_input = index;
                    f32::fact([1, spaces.obs_dim as usize]).into()
                }
            };
            model.set_input_fact(index, fact).map_err(prepare)?;
        }
        let typed = model.into_optimized().map_err(prepare)?;
        let shapes = output_shapes(&typed).map_err(prepare)?;
        let action = vec![1, spaces.action_dim as usize];
        let want = [action.clone(), vec![1, 1], action];
        if shapes != want {
            return Err(mismatch(vec![format!(
                "the graph's outputs (action, value, action_mean) have shapes {shapes:?} for one \
                 observation, the preset needs {want:?}"
            )]));
        }
        Ok(SharedPolicy {
            plan: Arc::new(typed.into_runnable().map_err(prepare)?),
            spec: Arc::new(spec),
            vec_input,
            map_input,
        })
    }

    /// A [`Policy`] with its own run state.
    pub fn instance(&self) -> Result<Policy, DeployError> {
        let state =
            State::new(Arc::clone(&self.plan)).map_err(|e| DeployError::Inference(format!("{e:#}")))?;
        Ok(Policy {
            out: Outputs {
                action: vec![0.0; self.spec.spaces.action_dim as usize],
                action_mean: vec![0.0; self.spec.spaces.action_dim as usize],
                value: 0.0,
            },
            state,
            shared: self.clone(),
        })
    }

    /// What the model records about itself.
    pub fn spec(&self) -> &ModelSpec {
        &self.spec
    }

    /// The std sampled actions are drawn with (`action_dim` finite values > 0), kept from
    /// load, or [`DeployError::NoActionStd`] naming the algorithm when the export records none:
    /// the check to make before anything is to play the model sampled.
    pub fn sampling_std(&self) -> Result<&[f32], DeployError> {
        self.spec.sampling_std()
    }

    /// Runs the graph with `state` on one observation: the clipped mean into `out.action`, the
    /// unclipped mean into `out.action_mean`, the critic into `out.value`.
    fn run(&self, state: &mut State, out: &mut Outputs, obs: &[f32], maps: &[u8]) -> Result<(), DeployError> {
        let obs_dim = self.spec.spaces.obs_dim as usize;
        if obs.len() != obs_dim {
            return Err(DeployError::InputLength {
                what: "observation values",
                expected: obs_dim,
                got: obs.len(),
            });
        }
        let map_shape = self.map_input.map(|(_, shape)| shape);
        let map_len = map_shape.map_or(0, |[c, r, w]| c * r * w);
        if maps.len() != map_len {
            return Err(DeployError::InputLength {
                what: "map bytes",
                expected: map_len,
                got: maps.len(),
            });
        }
        let infer = |e: TractError| DeployError::Inference(format!("{e:#}"));
        let vec_tensor = Tensor::from_shape(&[1, obs_dim], obs).map_err(infer)?;
        let inputs: TVec<TValue> = match (self.map_input, map_shape) {
            (Some((map_index, _)), Some([c, r, w])) => {
                let map_tensor = Tensor::from_shape(&[1, c, r, w], maps).map_err(infer)?;
                let mut pair = [vec_tensor.into_tvalue(), map_tensor.into_tvalue()];
                if map_index < self.vec_input {
                    pair.swap(0, 1);
                }
                pair.into_iter().collect()
            }
            _ => tvec![vec_tensor.into_tvalue()],
        };
        let outputs = state.run(inputs).map_err(infer)?;
        out.action
            .copy_from_slice(outputs[0].as_slice::<f32>().map_err(infer)?);
        out.value = outputs[1].as_slice::<f32>().map_err(infer)?[0];
        out.action_mean
            .copy_from_slice(outputs[2].as_slice::<f32>().map_err(infer)?);
        Ok(())
    }
}

/// The graph's real inputs (initialisers excluded), in order.
fn input_names(graph: &GraphProto) -> Vec<String> {
    graph
        .input
        .iter()
        .filter(|i| !graph.initializer.iter().any(|t| t.name == i.name))
        .map(|i| i.name.clone())
        .collect()
}

/// Element type and dims (None for symbolic) of a graph input.
fn signature(info: &ValueInfoProto) -> (i32, Vec<Option<i64>>) {
    match info.r#type.as_ref().and_then(|t| t.value.as_ref()) {
        Some(type_proto::Value::TensorType(t)) => {
            let dims = t.shape.as_ref().map_or_else(Vec::new, |s| {
                s.dim
                    .iter()
                    .map(|d| match d.value {
                        Some(Dim::DimValue(v)) => Some(v),
                        _ => None,
                    })
                    .collect()
            });
            (t.elem_type, dims)
        }
        _ => (0, Vec::new()),
    }
}

/// How the graph's inputs and outputs differ from a lookout export for `expected`.
fn signature_differences(graph: &GraphProto, spec: &ModelSpec, expected: &dyn ExpectedEnv) -> Vec<String> {
    let mut out = Vec::new();
    let names = input_names(graph);
    let mut sorted = names.clone();
    sorted.sort();
    let want: &[&str] = if expected.spaces().map_shape.is_some() {
        &["map", "vec"]
    } else {
        &["obs"]
    };
    if sorted != want {
        out.push(format!(
            "the graph's inputs are {names:?}, preset {} needs {want:?}",
            expected.preset()
        ));
    }
    for info in graph.input.iter().filter(|i| names.contains(&i.name)) {
        let (elem, dims) = signature(info);
        let (want_elem, want_dims) = match (info.name.as_str(), spec.spaces.map_shape) {
            ("map", Some(shape)) => (ONNX_UINT8, shape.iter().map(|&d| d as i64).collect()),
            ("map", None) => continue,
            _ => (ONNX_FLOAT, vec![i64::from(spec.spaces.obs_dim)]),
        };
        let declared: Vec<Option<i64>> = dims.iter().skip(1).copied().collect();
        if elem != want_elem || declared != want_dims.iter().map(|&d| Some(d)).collect::<Vec<_>>() {
            let shape = |dims: Vec<String>| format!("[batch, {}]", dims.join(", "));
            let declared = shape(
                declared
                    .iter()
                    .map(|d| d.map_or("?".into(), |d| d.to_string()))
                    .collect(),
            );
            let wanted = shape(want_dims.iter().map(i64::to_string).collect());
            out.push(format!(
                "the graph's input `{}` is ONNX type {elem} of shape {declared}, but its metadata says type \
                 {want_elem} of shape {wanted} (a damaged or hand-edited export)",
                info.name
            ));
        }
    }
    let outputs: Vec<&str> = graph.output.iter().map(|o| o.name.as_str()).collect();
    if outputs != OUTPUTS {
        out.push(format!(
            "the graph's outputs are {outputs:?}, a lookout export has {OUTPUTS:?}"
        ));
    }
    out
}

/// Concrete shapes of the typed model's outputs.
fn output_shapes(model: &TypedModel) -> TractResult<Vec<Vec<usize>>> {
    (0..model.output_outlets()?.len())
        .map(|i| {
            let fact = model.output_fact(i)?;
            fact.shape
                .as_concrete()
                .map(<[usize]>::to_vec)
                .ok_or_else(|| anyhow::anyhow!("output {i} has a symbolic shape {:?}", fact.shape))
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use lookout_sim::Profile;

    use crate::spec::EnvSpecLike;
    use rand::SeedableRng;
    use rand_xoshiro::Xoshiro256PlusPlus;

    use super::*;

    #[test]
    fn a_shared_policy_crosses_threads() {
        fn send_sync<T: Send + Sync>() {}
        send_sync::<SharedPolicy>();
    }

    /// The committed fixture (`position_history`, std 0.1 and 0.3, means beyond the bounds).
    fn fixture() -> Policy {
        let model = concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/tests/fixtures/position_history.onnx"
        );
        let spec = EnvSpecLike::for_preset("position_history", Profile::Thesis).unwrap();
        Policy::load(model, &spec).unwrap()
    }

    /// `count` observations uniform in [0, 1) (the stand-in env's box), from seed `seed`.
    fn observations(count: usize, seed: u64) -> Vec<Vec<f32>> {
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(seed);
        (0..count)
            .map(|_| (0..22).map(|_| rng.random::<f32>()).collect())
            .collect()
    }

    /// Mean, variance and fourth central moment of `clip(mean + sd * Z, -1, 1)` for
    /// Z ~ N(0, 1), by Simpson's rule over z in [-12, 12].
    fn clipped_normal_moments(mean: f64, sd: f64) -> [f64; 3] {
        const STEPS: usize = 24_000;
        let h = 24.0 / STEPS as f64;
        let expect = |f: &dyn Fn(f64) -> f64| {
            let total: f64 = (0..=STEPS)
                .map(|i| {
                    let z = -12.0 + i as f64 * h;
                    let weight = match i {
                        0 | STEPS => 1.0,
                        _ if i % 2 == 1 => 4.0,
                        _ => 2.0,
                    };
                    let density = (-0.5 * z * z).exp() / (2.0 * std::f64::consts::PI).sqrt();
                    weight * density * f((mean + sd * z).clamp(-1.0, 1.0))
                })
                .sum();
            total * h / 3.0
        };
        let first = expect(&|x| x);
        [
            first,
            expect(&|x| (x - first).powi(2)),
            expect(&|x| (x - first).powi(4)),
        ]
    }

    #[test]
    fn sampled_actions_repeat_with_the_seed_and_change_with_another() {
        let mut policy = fixture();
        let obs = observations(50, 1);
        let mut play = |seed: u64| {
            let mut rng = Xoshiro256PlusPlus::seed_from_u64(seed);
            obs.iter()
                .flat_map(|o| policy.act_sampled(o, &[], &mut rng).unwrap().to_vec())
                .collect::<Vec<f32>>()
        };
        let first = play(3);
        assert_eq!(first, play(3), "the same seed, the same actions");
        let other = play(4);
        assert_ne!(first, other, "another seed, other actions");
        assert!(first.iter().zip(&other).filter(|(a, b)| a != b).count() > first.len() / 2);
    }

    #[test]
    fn sampled_actions_follow_the_clipped_gaussian_of_the_mean_and_std() {
        const SAMPLES: usize = 10_000;
        let mut policy = fixture();
        let std = policy.sampling_std().unwrap().to_vec();
        assert_eq!(
            std,
            policy.spec().sampling_std().unwrap(),
            "the recorded std, kept at load"
        );
        let fixture_std = [0.1, 0.3]; // make_models.py's ACTION_STD
        assert!(
            std.iter().zip(fixture_std).all(|(a, b)| (a - b).abs() < 1e-6),
            "{std:?}"
        );
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(11);
        let (mut inside, mut clipped) = (0, 0);
        for obs in observations(24, 2) {
            let mean = policy.act(&obs).unwrap().to_vec();
            let unclipped = policy.action_mean().to_vec();
            assert_eq!(
                mean,
                unclipped.iter().map(|m| m.clamp(-1.0, 1.0)).collect::<Vec<_>>()
            );
            let (mut sum, mut squares) = ([0.0f64; 2], [0.0f64; 2]);
            for _ in 0..SAMPLES {
                let action = policy.act_sampled(&obs, &[], &mut rng).unwrap();
                assert!(
                    action.iter().all(|a| (-1.0..=1.0).contains(a)),
                    "{action:?} leaves the box"
                );
                for d in 0..2 {
                    sum[d] += f64::from(action[d]);
                    squares[d] += f64::from(action[d]).powi(2);
                }
            }
            assert_eq!(
                policy.action_mean(),
                unclipped,
                "sampling leaves the mean as it is"
            );
            for d in 0..2 {
                let (m, s) = (f64::from(unclipped[d]), f64::from(std[d]));
                if m.abs() + 3.0 * s < 1.0 {
                    inside += 1;
                } else if m.abs() > 1.0 {
                    clipped += 1;
                }
                let [want_mean, want_var, want_fourth] = clipped_normal_moments(m, s);
                let n = SAMPLES as f64;
                let got_mean = sum[d] / n;
                let got_var = squares[d] / n - got_mean * got_mean;
                // 5 standard errors of the sample mean and of the sample variance (+ rounding).
                let mean_tolerance = 5.0 * (want_var / n).sqrt() + 1e-6;
                let var_tolerance = 5.0 * ((want_fourth - want_var * want_var).max(0.0) / n).sqrt() + 1e-8;
                assert!(
                    (got_mean - want_mean).abs() <= mean_tolerance,
                    "dimension {d}, mean {m}, std {s}: sample mean {got_mean}, expected {want_mean}"
                );
                assert!(
                    (got_var - want_var).abs() <= var_tolerance,
                    "dimension {d}, mean {m}, std {s}: sample variance {got_var}, expected {want_var} \
                     (tolerance {var_tolerance})"
                );
            }
        }
        eprintln!("means 3 std inside the box: {inside}, beyond it: {clipped} (of 48)");
        assert!(
            inside >= 2 && clipped >= 2,
            "means inside ({inside}) and beyond ({clipped}) the box"
        );
    }
}
