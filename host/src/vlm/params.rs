//! The local model's weights as plain buffers, one per tensor of
//! [`tensor_shapes`](super::net::tensor_shapes), in its order: what the hand-written training
//! pass reads, its gradients and the optimizer's moments (the same layout for all three).

use super::config::VlmConfig;
use super::net::{tensor_shapes, VlmNet};
use anyhow::{bail, Context, Result};
use candle_core::{Device, Tensor};
use drivelm_core::motion::config::{layer_tensor_name, LayerTensor};

/// Where each tensor sits in [`Params::bufs`].
#[derive(Debug, Clone)]
pub struct Layout {
    /// Names and shapes, in storage order.
    pub shapes: Vec<(String, Vec<usize>)>,
    pub(super) patch_w: usize,
    pub(super) patch_b: usize,
    pub(super) visual_pos: usize,
    pub(super) projector: usize,
    pub(super) tok_embeddings: usize,
    pub(super) text_pos: usize,
    /// Per layer, the index of each [`LayerTensor::ALL`] tensor.
    pub(super) layers: Vec<[usize; 6]>,
    pub(super) norm: usize,
}

impl Layout {
    /// The layout of `cfg`'s tensors, found by name (so it follows the net's order).
    pub fn new(cfg: &VlmConfig) -> Result<Layout> {
        let shapes = tensor_shapes(cfg);
        let at = |name: &str| -> Result<usize> {
            shapes
                .iter()
                .position(|(n, _)| n == name)
                .with_context(|| format!("the model has no tensor {name}"))
        };
        let mut layers = Vec::with_capacity(cfg.n_layers);
        for l in 0..cfg.n_layers {
            let mut idx = [0; 6];
            for (slot, t) in idx.iter_mut().zip(LayerTensor::ALL) {
                *slot = at(&layer_tensor_name(l, t))?;
            }
            layers.push(idx);
        }
        Ok(Layout {
            patch_w: at("vision.patch.weight")?,
            patch_b: at("vision.patch.bias")?,
            visual_pos: at("vision.positions")?,
            projector: at("projector.weight")?,
            tok_embeddings: at("tok_embeddings")?,
            text_pos: at("text.positions")?,
            norm: at("norm")?,
            layers,
            shapes,
        })
    }
}

/// One value per weight, a buffer per tensor in [`Layout::shapes`] order.
#[derive(Debug, Clone, PartialEq)]
pub struct Params {
    /// The tensors' values, row-major.
    pub bufs: Vec<Vec<f32>>,
}

impl Params {
    /// All zeros in `layout`'s shapes.
    pub fn zeros(layout: &Layout) -> Params {
        Params {
            bufs: layout
                .shapes
                .iter()
                .map(|(_, s)| vec![0.0; s.iter().product()])
                .collect(),
        }
    }

    /// The weights of a candle net, copied.
    pub fn of_net(net: &VlmNet, layout: &Layout) -> Result<Params> {
        let tensors = net.tensors();
        let bufs = layout
            .shapes
            .iter()
            .map(|(name, shape)| {
                let t = tensors
                    .get(name)
                    .with_context(|| format!("the model has no tensor {name}"))?;
                if t.dims() != shape.as_slice() {
                    bail!("tensor {name}: shape {:?}, expected {shape:?}", t.dims());
                }
                Ok(t.flatten_all()?.to_vec1::<f32>()?)
            })
            .collect::<Result<_>>()?;
        Ok(Params { bufs })
    }

    /// Sets a candle net's weights to these values.
    pub fn write_to(&self, net: &VlmNet, layout: &Layout) -> Result<()> {
        let vars: std::collections::BTreeMap<String, candle_core::Var> = net
            .named_vars()
            .map(|(n, v)| (n.clone(), v.clone()))
            .collect();
        for ((name, shape), values) in layout.shapes.iter().zip(&self.bufs) {
            let var = vars
                .get(name)
                .with_context(|| format!("the model has no tensor {name}"))?;
            var.set(&Tensor::from_slice(values, shape.as_slice(), &Device::Cpu)?)?;
        }
        Ok(())
    }

    /// Adds `other` (same layout) to these values.
    pub fn add(&mut self, other: &Params) {
        for (a, b) in self.bufs.iter_mut().zip(&other.bufs) {
            a.iter_mut().zip(b).for_each(|(x, y)| *x += y);
        }
    }

    /// The largest absolute value.
    pub fn max_abs(&self) -> f32 {
        self.bufs.iter().flatten().fold(0f32, |m, v| m.max(v.abs()))
    }
}
