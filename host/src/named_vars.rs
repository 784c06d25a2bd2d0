//! A model's trainable weights: candle [`Var`]s by tensor name, as the motion model and the
//! local vision-language model both keep them (names are what checkpoints and the
//! quantization tool read).

use candle_core::{DType, Tensor, Var};
use std::collections::BTreeMap;

/// Trainable weights by name.
#[derive(Default)]
pub struct NamedVars(BTreeMap<String, Var>);

impl NamedVars {
    /// Adds a weight initialised to `t`.
    pub fn insert(&mut self, name: String, t: &Tensor) -> candle_core::Result<()> {
        self.0.insert(name, Var::from_tensor(t)?);
        Ok(())
    }

    /// The weights of a checkpoint, exactly the `shapes` (name, dims) a configuration
    /// needs: a missing or misshapen tensor is named.
    pub fn from_checkpoint(
        shapes: Vec<(String, Vec<usize>)>,
        tensors: &BTreeMap<String, Tensor>,
    ) -> anyhow::Result<NamedVars> {
        let mut vars = NamedVars::default();
        for (name, shape) in shapes {
            let t = tensors
                .get(&name)
                .ok_or_else(|| anyhow::anyhow!("tensor `{name}` is missing"))?;
            if t.dims() != shape.as_slice() {
                anyhow::bail!(
                    "tensor `{name}`: shape {:?}, the configuration needs {shape:?}",
                    t.dims()
                );
            }
            vars.insert(name, &t.to_dtype(DType::F32)?)?;
        }
        Ok(vars)
    }

    /// All of them, in name order (for the optimizer).
    pub fn vars(&self) -> Vec<Var> {
        self.0.values().cloned().collect()
    }

    /// The weights by name.
    pub fn tensors(&self) -> BTreeMap<String, Tensor> {
        self.0
            .iter()
            .map(|(k, v)| (k.clone(), v.as_tensor().clone()))
            .collect()
    }

    /// Number of parameters.
    pub fn parameter_count(&self) -> usize {
        self.0.values().map(|v| v.elem_count()).sum()
    }

    /// The weight `name` (the model's own names only: a typo is a bug, so it panics).
    pub fn get(&self, name: &str) -> &Tensor {
        self.0[name].as_tensor()
    }

    /// Names and weights, in name order.
    pub fn iter(&self) -> impl Iterator<Item = (&String, &Var)> {
        self.0.iter()
    }
}
