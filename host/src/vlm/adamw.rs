//! AdamW over [`Params`] buffers (Loshchilov and Hutter, 2019): the update candle_nn's
//! `AdamW` makes, for the hand-written training pass.

use super::params::{Layout, Params};

/// First- and second-moment decay and the denominator's guard: candle_nn's
/// `ParamsAdamW::default()` (the paper's values).
const BETA1: f64 = 0.9;
const BETA2: f64 = 0.999;
const EPS: f64 = 1e-8;

/// The optimizer's state: the moments of every weight and the steps taken.
pub struct AdamW {
    m: Params,
    v: Params,
    steps: i32,
    /// Decoupled weight decay (per unit of learning rate).
    pub weight_decay: f64,
}

impl AdamW {
    /// Zero moments in `layout`'s shapes.
    pub fn new(layout: &Layout, weight_decay: f64) -> AdamW {
        AdamW {
            m: Params::zeros(layout),
            v: Params::zeros(layout),
            steps: 0,
            weight_decay,
        }
    }

    /// One update of `params` by `grads` at learning rate `lr`: decay, then the
    /// bias-corrected moment step.
    pub fn step(&mut self, params: &mut Params, grads: &Params, lr: f64) {
        self.steps += 1;
        let c1 = (1.0 - BETA1.powi(self.steps)) as f32;
        let c2 = (1.0 - BETA2.powi(self.steps)) as f32;
        let decay = (1.0 - lr * self.weight_decay) as f32;
        let (b1, b2, eps, lr) = (BETA1 as f32, BETA2 as f32, EPS as f32, lr as f32);
        let bufs = params.bufs.iter_mut().zip(&grads.bufs);
        for ((p, g), (m, v)) in bufs.zip(self.m.bufs.iter_mut().zip(&mut self.v.bufs)) {
            for (((p, &g), m), v) in p.iter_mut().zip(g).zip(m).zip(v) {
                *m = b1 * *m + (1.0 - b1) * g;
                *v = b2 * *v + (1.0 - b2) * g * g;
                let step = (*m / c1) / ((*v / c2).sqrt() + eps);
                *p = *p * decay - lr * step;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::vlm::fixtures;
    use crate::vlm::net::VlmNet;
    use candle_nn::Optimizer;

    #[test]
    fn updates_as_candles_adamw() {
        let cfg = fixtures::config(20, 16, 1, 8);
        let net = VlmNet::new(cfg, 1).unwrap();
        let layout = Layout::new(&cfg).unwrap();
        let mut params = Params::of_net(&net, &layout).unwrap();
        let mut ours = AdamW::new(&layout, 0.01);
        let mut theirs = candle_nn::AdamW::new(
            net.vars(),
            candle_nn::ParamsAdamW {
                lr: 3e-3,
                weight_decay: 0.01,
                ..Default::default()
            },
        )
        .unwrap();
        let dev = candle_core::Device::Cpu;
        for step in 0..3 {
            // A gradient that differs per weight and per step.
            let mut grads = Params::zeros(&layout);
            for (t, b) in grads.bufs.iter_mut().enumerate() {
                for (i, g) in b.iter_mut().enumerate() {
                    *g = (((i * 31 + t * 7 + step) % 17) as f32 - 8.0) * 0.01;
                }
            }
            // sum(w * g) has gradient g: the store candle's optimizer reads.
            let mut objective =
                candle_core::Tensor::zeros((), candle_core::DType::F32, &dev).unwrap();
            for ((name, shape), g) in layout.shapes.iter().zip(&grads.bufs) {
                let var = net.named_vars().find(|(n, _)| *n == name).unwrap().1;
                let t = candle_core::Tensor::from_slice(g, shape.as_slice(), &dev).unwrap();
                let term = (var.as_tensor() * t).unwrap().sum_all().unwrap();
                objective = (objective + term).unwrap();
            }
            let store = objective.backward().unwrap();
            theirs.step(&store).unwrap();
            ours.step(&mut params, &grads, 3e-3);
        }
        let after = Params::of_net(&net, &layout).unwrap();
        let mut diff = after.clone();
        for (a, b) in diff.bufs.iter_mut().zip(&params.bufs) {
            a.iter_mut().zip(b).for_each(|(x, y)| *x -= y);
        }
        assert!(diff.max_abs() < 1e-6, "{}", diff.max_abs());
        assert!(after.max_abs() > 0.0);
    }
}
