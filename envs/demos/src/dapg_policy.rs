//! The DAPG expert policies as a demonstration source: the four networks the DAPG authors
//! trained (hand_dapg's `dapg/policies/<task>-v0.pickle`, Apache-2.0, shipped in
//! `envs/demos/policies/` with their licence), read by the restricted pickle reader and run
//! as mjrl runs them for evaluation: the Gaussian policy's mean action.
//!
//! mjrl's `MLP.get_action` casts the observation to float32 and runs its `FCNetwork` in
//! float32: `x = (o - in_shift) / (in_scale + 1e-8)`, `tanh` after every layer but the last,
//! then `x * out_scale + out_shift`. The same is done here in f32; the environment clips the
//! action to [-1, 1]. Rollouts of these policies are what the R3M harness (and MAPLE after it)
//! trains the DAPG tasks on.

use std::path::Path;
use std::sync::Arc;

use dexforge_envs::{Env, EnvError};
use dexforge_math::nalgebra::{DMatrix, DVector};

use crate::{Error, Expert};
use dexforge_datasets::pickle::{self, Allow, NdArray, Value};

/// The tasks with a shipped DAPG policy, and the pickle of each.
pub const SHIPPED: &[(&str, &[u8])] = &[
    ("door", include_bytes!("../policies/door-v0.pickle")),
    ("hammer", include_bytes!("../policies/hammer-v0.pickle")),
    ("pen", include_bytes!("../policies/pen-v0.pickle")),
    ("relocate", include_bytes!("../policies/relocate-v0.pickle")),
];

/// One fully connected layer: `y = W x + b`.
#[derive(Clone, Debug)]
struct Layer {
    weight: DMatrix<f32>,
    bias: DVector<f32>,
}

/// A DAPG expert policy: mjrl's `FCNetwork` with its input and output normalisation.
#[derive(Clone, Debug)]
pub struct DapgPolicy {
    /// Where it was read from (a path, or `shipped:<task>`), for errors.
    pub source: String,
    in_shift: DVector<f32>,
    in_scale: DVector<f32>,
    out_shift: DVector<f32>,
    out_scale: DVector<f32>,
    layers: Vec<Layer>,
}

fn bad(source: &str, what: impl std::fmt::Display) -> Error {
    Error::Invalid(format!("{source}: {what}"))
}

/// The value under `key` of a record's state or a dict.
fn field<'a>(v: &'a Value, key: &str, source: &str, at: &str) -> Result<&'a Value, Error> {
    let dict = match v {
        Value::Object { state, .. } => state.as_ref(),
        other => other,
    };
    dict.get(key)
        .ok_or_else(|| bad(source, format!("{at} has no '{key}'")))
}

fn floats(v: &Value, source: &str, at: &str) -> Result<(Vec<usize>, Vec<f32>), Error> {
    let Value::Array(a) = v else {
        return Err(bad(source, format!("{at} is {}, not a tensor", v.kind())));
    };
    let NdArray { shape, .. } = a;
    let data = a.to_f64().map_err(|e| bad(source, format!("{at}: {e}")))?;
    if data.iter().any(|x| !x.is_finite()) {
        return Err(bad(source, format!("{at} holds a non-finite value")));
    }
    Ok((shape.clone(), data.into_iter().map(|x| x as f32).collect()))
}

fn vector(v: &Value, source: &str, at: &str) -> Result<DVector<f32>, Error> {
    let (_, d) = floats(v, source, at)?;
    Ok(DVector::from_vec(d))
}

impl DapgPolicy {
    /// Reads a policy pickle (mjrl's `MLP`, as hand_dapg ships them). `source` names it in
    /// errors. Every part the mean action needs is checked: shapes that chain, the `tanh`
    /// nonlinearity, finite values.
    pub fn from_bytes(bytes: &[u8], source: &str) -> Result<DapgPolicy, Error> {
        let top = pickle::read_with(bytes, Allow::TorchModules, pickle::DEFAULT_BUDGET)
            .map_err(|e| bad(source, e))?;
        match &top {
            Value::Object { class, .. } if class == "mjrl.policies.gaussian_mlp.MLP" => {}
            other => {
                return Err(bad(
                    source,
                    format!("holds {}, not an mjrl gaussian_mlp.MLP", other.kind()),
                ));
            }
        }
        let model = field(&top, "model", source, "the policy")?;
        match model {
            Value::Object { class, .. } if class == "mjrl.utils.fc_network.FCNetwork" => {}
            _ => return Err(bad(source, "the policy's model is not an mjrl FCNetwork")),
        }
        match field(model, "nonlinearity", source, "the network")? {
            Value::Function(f) if f == "torch.tanh" => {}
            other => {
                return Err(bad(
                    source,
                    format!("the network's nonlinearity is {other:?}, only torch.tanh is read"),
                ));
            }
        }
        let norm = |k: &str| vector(field(model, k, source, "the network")?, source, k);
        let (in_shift, in_scale, out_shift, out_scale) = (
            norm("in_shift")?,
            norm("in_scale")?,
            norm("out_shift")?,
            norm("out_scale")?,
        );
        let modules = field(model, "_modules", source, "the network")?;
        let fc = field(modules, "fc_layers", source, "the network's modules")?;
        let Value::Dict(items) = field(fc, "_modules", source, "fc_layers")? else {
            return Err(bad(source, "fc_layers' modules are not a dict"));
        };
        let mut layers = Vec::new();
        for (i, (k, linear)) in items.iter().enumerate() {
            if *k != Value::Str(i.to_string()) {
                return Err(bad(source, format!("fc_layers' entry {i} is keyed {k:?}")));
            }
            let at = format!("fc_layers[{i}]");
            let params = field(linear, "_parameters", source, &at)?;
            let (ws, w) = floats(field(params, "weight", source, &at)?, source, &at)?;
            let b = vector(field(params, "bias", source, &at)?, source, &at)?;
            let [rows, cols] = ws[..] else {
                return Err(bad(source, format!("{at}'s weight has shape {ws:?}")));
            };
            if b.len() != rows {
                return Err(bad(
                    source,
                    format!("{at}: bias of {} for {rows} outputs", b.len()),
                ));
            }
            // The tensor is row-major [out, in].
            layers.push(Layer {
                weight: DMatrix::from_row_slice(rows, cols, &w),
                bias: b,
            });
        }
        let Some(first) = layers.first() else {
            return Err(bad(source, "the network has no layers"));
        };
        let mut width = first.weight.ncols();
        for (i, l) in layers.iter().enumerate() {
            if l.weight.ncols() != width {
                return Err(bad(
                    source,
                    format!(
                        "fc_layers[{i}] takes {} inputs, gets {width}",
                        l.weight.ncols()
                    ),
                ));
            }
            width = l.weight.nrows();
        }
        let obs = layers[0].weight.ncols();
        if in_shift.len() != obs || in_scale.len() != obs {
            return Err(bad(
                source,
                format!("input normalisation is not of length {obs}"),
            ));
        }
        if out_shift.len() != width || out_scale.len() != width {
            return Err(bad(
                source,
                format!("output normalisation is not of length {width}"),
            ));
        }
        Ok(DapgPolicy {
            source: source.to_string(),
            in_shift,
            in_scale,
            out_shift,
            out_scale,
            layers,
        })
    }

    /// Reads the policy pickle at `path`.
    pub fn load(path: &Path) -> Result<DapgPolicy, Error> {
        let bytes = dexforge_io::read(path, dexforge_io::CHECKPOINT)
            .map_err(|e| Error::Invalid(format!("{}: {e}", path.display())))?;
        DapgPolicy::from_bytes(&bytes, &path.display().to_string())
    }

    /// The shipped policy of `task` (door, hammer, pen or relocate).
    pub fn shipped(task: &str) -> Result<DapgPolicy, Error> {
        let (_, bytes) = SHIPPED.iter().find(|(t, _)| *t == task).ok_or_else(|| {
            let known: Vec<&str> = SHIPPED.iter().map(|(t, _)| *t).collect();
            Error::Invalid(format!(
                "task '{task}' has no DAPG policy; tasks with one: {}",
                known.join(", ")
            ))
        })?;
        DapgPolicy::from_bytes(bytes, &format!("shipped:{task}"))
    }

    /// Observation values it takes.
    pub fn obs_dim(&self) -> usize {
        self.in_shift.len()
    }

    /// Action values it gives.
    pub fn action_dim(&self) -> usize {
        self.out_shift.len()
    }

    /// The mean action for `obs`, unclipped (mjrl's `get_action(o)[1]['evaluation']`).
    pub fn mean_action(&self, obs: &[f64]) -> Result<Vec<f64>, Error> {
        if obs.len() != self.obs_dim() {
            return Err(bad(
                &self.source,
                format!(
                    "takes {} observation values, was given {}",
                    self.obs_dim(),
                    obs.len()
                ),
            ));
        }
        let o = DVector::from_iterator(obs.len(), obs.iter().map(|&x| x as f32));
        let mut x = (o - &self.in_shift).component_div(&self.in_scale.add_scalar(1e-8));
        let last = self.layers.len() - 1;
        for (i, l) in self.layers.iter().enumerate() {
            x = &l.weight * x + &l.bias;
            if i < last {
                x.apply(|v| *v = v.tanh());
            }
        }
        let y = x.component_mul(&self.out_scale) + &self.out_shift;
        Ok(y.iter().map(|&v| v as f64).collect())
    }
}

/// A DAPG policy acting through the task's normalised actions: its mean action, clipped to
/// [-1, 1] as the reference environments clip it.
pub struct PolicyExpert {
    policy: Arc<DapgPolicy>,
}

impl PolicyExpert {
    /// An expert running `policy`.
    pub fn new(policy: Arc<DapgPolicy>) -> PolicyExpert {
        PolicyExpert { policy }
    }
}

impl Expert for PolicyExpert {
    fn reset(&mut self, env: &Env) -> Result<(), EnvError> {
        let spec = env.spec();
        if spec.obs_dim != self.policy.obs_dim() || spec.action_dim != self.policy.action_dim() {
            return Err(EnvError::PolicyShape {
                policy: self.policy.source.clone(),
                obs: self.policy.obs_dim(),
                actions: self.policy.action_dim(),
                task: spec.name.to_string(),
                task_obs: spec.obs_dim,
                task_actions: spec.action_dim,
            });
        }
        Ok(())
    }

    fn act(&mut self, env: &Env) -> Result<Vec<f64>, EnvError> {
        let a = self
            .policy
            .mean_action(env.observation())
            .map_err(|e| EnvError::Expert {
                expert: SOURCE.to_string(),
                source: Box::new(e),
            })?;
        Ok(a.into_iter().map(|x| x.clamp(-1.0, 1.0)).collect())
    }
}

/// The source name stored with rollouts of a DAPG policy.
pub const SOURCE: &str = "dapg-policy";

/// Generation options for rollouts of a DAPG policy as the R3M harness collects them: whole
/// episodes to the horizon, the action noise off (the mean action, no exploration), episodes
/// marked [`SOURCE`].
pub fn rollout_options(n: usize) -> crate::generate::Options {
    let mut o = crate::generate::Options::new(n);
    o.whole_episodes = true;
    o.action_noise = Some(0.0);
    o.source = SOURCE.into();
    o
}

/// Generates `opts.n` successful rollouts of `policy` in `task` into the dataset at `out`
/// (see [`crate::generate::generate`]; [`rollout_options`] gives the harness's options).
pub fn generate(
    task: &str,
    policy: Arc<DapgPolicy>,
    out: &Path,
    opts: &crate::generate::Options,
    progress: &mut dyn FnMut(&crate::generate::Tally),
) -> Result<crate::generate::Tally, Error> {
    let make = move |_: &Env| -> Result<Box<dyn Expert>, EnvError> {
        Ok(Box::new(PolicyExpert::new(policy.clone())))
    };
    crate::generate::generate(task, &make, out, opts, progress)
}
