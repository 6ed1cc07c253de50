//! Named parameters and the layers both policies are built from.
//!
//! A model is described by a list of named tensor shapes ([`ParamSpec`]); its weights are a map
//! from those names to tensors, made either by seeded initialisation or by loading a checkpoint,
//! and checked against the description in both cases ([`Params::from_tensors`]).

use crate::{PolicyError, Result, Rng};
use candle_core::{D, DType, Device, Tensor, Var};
use std::collections::BTreeMap;

/// How a parameter is initialised.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Init {
    /// Uniform in `[-b, b]` (torch's default for `nn.Linear` weights and biases is `b = 1/sqrt(fan_in)`).
    Uniform(f32),
    /// Uniform in `[-b, b]`, then multiplied by `s` (the R3M harness's small last layer).
    ScaledUniform(f32, f32),
    /// Normal with this standard deviation.
    Normal(f32),
    /// Every element this value.
    Const(f32),
}

/// One named parameter (or buffer): its shape, its initialisation and whether the optimizer trains it.
#[derive(Debug, Clone)]
pub struct ParamSpec {
    /// Key in the weights file.
    pub name: String,
    /// Shape.
    pub shape: Vec<usize>,
    /// Initialisation.
    pub init: Init,
    /// False for buffers such as BatchNorm running statistics.
    pub trainable: bool,
}

/// Appends the weight and bias of a `fan_in -> fan_out` linear layer with torch's default init.
pub fn linear_spec(specs: &mut Vec<ParamSpec>, name: &str, fan_in: usize, fan_out: usize) {
    let b = 1.0 / (fan_in as f32).sqrt();
    push(
        specs,
        &format!("{name}.weight"),
        &[fan_out, fan_in],
        Init::Uniform(b),
    );
    push(specs, &format!("{name}.bias"), &[fan_out], Init::Uniform(b));
}

/// Appends one trainable parameter.
pub fn push(specs: &mut Vec<ParamSpec>, name: &str, shape: &[usize], init: Init) {
    specs.push(ParamSpec {
        name: name.to_string(),
        shape: shape.to_vec(),
        init,
        trainable: true,
    });
}

/// A model's weights: one candle `Var` per [`ParamSpec`], in the spec's order.
#[derive(Debug, Clone)]
pub struct Params {
    specs: Vec<ParamSpec>,
    vars: BTreeMap<String, Var>,
}

impl Params {
    /// Draws every parameter from `rng`, in the order of `specs` (so one seed gives one model).
    pub fn init(specs: Vec<ParamSpec>, rng: &mut Rng, device: &Device) -> Result<Self> {
        let mut tensors = BTreeMap::new();
        for s in &specs {
            let n = s.shape.iter().product();
            let v = match s.init {
                Init::Uniform(b) => rng.uniform(n, -b, b),
                Init::ScaledUniform(b, k) => {
                    rng.uniform(n, -b, b).into_iter().map(|x| x * k).collect()
                }
                Init::Normal(std) => rng.normal(n).into_iter().map(|x| x * std).collect(),
                Init::Const(c) => vec![c; n],
            };
            tensors.insert(
                s.name.clone(),
                Tensor::from_vec(v, s.shape.as_slice(), device)?,
            );
        }
        Self::from_tensors(specs, tensors, "initialisation")
    }

    /// Takes weights from `tensors`, refusing missing, extra or misshapen tensors by key; `origin`
    /// (a file name) is named in the error.
    pub fn from_tensors(
        specs: Vec<ParamSpec>,
        mut tensors: BTreeMap<String, Tensor>,
        origin: &str,
    ) -> Result<Self> {
        let mut problems = Vec::new();
        let mut vars = BTreeMap::new();
        for s in &specs {
            match tensors.remove(&s.name) {
                None => problems.push(format!("missing tensor '{}' (shape {:?})", s.name, s.shape)),
                Some(t) if t.dims() != s.shape.as_slice() => problems.push(format!(
                    "tensor '{}' has shape {:?}, expected {:?}",
                    s.name,
                    t.dims(),
                    s.shape
                )),
                Some(t) => {
                    let t = t.to_dtype(DType::F32)?;
                    vars.insert(s.name.clone(), Var::from_tensor(&t)?);
                }
            }
        }
        for extra in tensors.keys() {
            problems.push(format!("unexpected tensor '{extra}'"));
        }
        if !problems.is_empty() {
            return Err(PolicyError::Weights {
                path: origin.into(),
                msg: problems.join("; "),
            });
        }
        Ok(Params { specs, vars })
    }

    /// The tensor named `name` (it shares storage with the trained variable).
    pub fn get(&self, name: &str) -> Tensor {
        // Every name asked for comes from the same spec list the store was checked against.
        self.vars[name].as_tensor().clone()
    }

    /// The variable named `name`.
    pub fn var(&self, name: &str) -> &Var {
        &self.vars[name]
    }

    /// The variables the optimizer trains, in spec order.
    pub fn trainable(&self) -> Vec<Var> {
        self.specs
            .iter()
            .filter(|s| s.trainable)
            .map(|s| self.vars[&s.name].clone())
            .collect()
    }

    /// All tensors by name (for saving).
    pub fn tensors(&self) -> BTreeMap<String, Tensor> {
        self.vars
            .iter()
            .map(|(k, v)| (k.clone(), v.as_tensor().clone()))
            .collect()
    }

    /// The parameter descriptions.
    pub fn specs(&self) -> &[ParamSpec] {
        &self.specs
    }
}

/// Row counts up to which [`linear`] multiplies from the weight's side.
const SMALL_ROWS: usize = 32;

/// `x @ w.T + b` over the last dimension of an input of any rank (flattened to one matrix
/// product, which is faster in candle than its broadcast batched product).
pub fn linear(x: &Tensor, w: &Tensor, b: &Tensor) -> Result<Tensor> {
    let dims = x.dims().to_vec();
    let last = dims[dims.len() - 1];
    let rows = x.elem_count() / last;
    let x2 = x.reshape((rows, last))?;
    // For a few rows (inference: one observation, one chunk) `W @ x^T` reads the weight matrix
    // in its stored order and measured about 30 % faster in candle than `x @ W^T`.
    let y = if rows <= SMALL_ROWS {
        w.matmul(&x2.t()?.contiguous()?)?.t()?
    } else {
        x2.matmul(&w.t()?)?
    };
    let y = y.broadcast_add(b)?;
    let mut out = dims;
    *out.last_mut().expect("rank >= 1") = w.dim(0)?;
    Ok(y.reshape(out)?)
}

/// Layer normalisation over the last dimension (eps as torch's default 1e-5), with an optional
/// affine weight and bias. `differentiable` selects a composition of primitive ops that candle
/// can backpropagate through; otherwise candle's fused kernel is used.
pub fn layer_norm(
    x: &Tensor,
    affine: Option<(&Tensor, &Tensor)>,
    differentiable: bool,
) -> Result<Tensor> {
    const EPS: f64 = 1e-5;
    let d = x.dim(D::Minus1)?;
    if !differentiable {
        let x = x.contiguous()?;
        let (ones, zeros);
        let (w, b) = match affine {
            Some(wb) => wb,
            None => {
                ones = Tensor::ones(d, x.dtype(), x.device())?;
                zeros = Tensor::zeros(d, x.dtype(), x.device())?;
                (&ones, &zeros)
            }
        };
        return Ok(candle_nn::ops::layer_norm(&x, w, b, EPS as f32)?);
    }
    let mean = x.mean_keepdim(D::Minus1)?;
    let xc = x.broadcast_sub(&mean)?;
    let var = xc.sqr()?.mean_keepdim(D::Minus1)?;
    let y = xc.broadcast_div(&(var + EPS)?.sqrt()?)?;
    Ok(match affine {
        Some((w, b)) => y.broadcast_mul(w)?.broadcast_add(b)?,
        None => y,
    })
}

/// Softmax over the last dimension: candle's fused kernel, or (when `differentiable`) its
/// backpropagatable composition.
pub fn softmax(x: &Tensor, differentiable: bool) -> Result<Tensor> {
    Ok(if differentiable {
        candle_nn::ops::softmax(x, D::Minus1)?
    } else {
        candle_nn::ops::softmax_last_dim(&x.contiguous()?)?
    })
}
