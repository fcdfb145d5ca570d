//! Target networks: Polyak averaging of a module's parameters into a copy of it
//! (docs/dataset.md §2.2, `utils.soft_update_params`; docs/backbone.md §3.3 for CSRO's target V).

use burn::module::{Module, ModuleMapper, ModuleVisitor, Param};
use burn::tensor::Tensor;

/// A copy of `online` to serve as its target network: the same parameters, without autodiff, so
/// target computations record no graph and no gradient is ever taken for them.
pub fn target_copy<M: Module>(online: &M) -> M {
    online.valid()
}

/// The soft target update `θ' ← τ·θ + (1 − τ)·θ'` over every float parameter, pairing the two
/// modules' parameters in visiting order (they must have the same structure: `target` made by
/// [`target_copy`] of a module of `online`'s type and shape). The result stays off autodiff.
///
/// # Panics
/// If the two modules do not have the same parameter shapes.
pub fn soft_update<M: Module>(target: M, online: &M, tau: f64) -> M {
    let mut collect = Collect(Vec::new());
    online.visit(&mut collect);
    let mut blend = Blend { online: collect.0.into_iter(), tau };
    let out = target.map(&mut blend);
    assert!(blend.online.next().is_none(), "soft_update: the online module has more parameters");
    out
}

/// Gathers a module's parameter values (off autodiff) flattened to rank 1.
struct Collect(Vec<Tensor<1>>);

impl ModuleVisitor for Collect {
    fn visit_float<const D: usize>(&mut self, param: &Param<Tensor<D>>) {
        let value = param.val().inner();
        let n = value.shape().num_elements();
        self.0.push(value.reshape([n]));
    }
}

/// Maps each target parameter to its blend with the next collected online value.
struct Blend {
    online: std::vec::IntoIter<Tensor<1>>,
    tau: f64,
}

impl ModuleMapper for Blend {
    fn map_float<const D: usize>(&mut self, param: Param<Tensor<D>>) -> Param<Tensor<D>> {
        let online = self.online.next().expect("soft_update: the target module has more parameters");
        let tau = self.tau;
        param.map(|t| {
            let dims = t.dims();
            assert_eq!(online.dims()[0], t.shape().num_elements(), "soft_update: parameter shapes differ");
            t.mul_scalar(1.0 - tau).add(online.reshape(dims).mul_scalar(tau))
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::nn::{MlpConfig, MlpInit};
    use burn::tensor::Device;
    use omrl_sim::seeding::stream;

    fn params(m: &crate::nn::Mlp) -> Vec<f32> {
        m.layers()
            .iter()
            .flat_map(|l| {
                let mut v = l.weight.val().into_data().try_into_vec::<f32>().unwrap();
                v.extend(l.bias.as_ref().unwrap().val().into_data().try_into_vec::<f32>().unwrap());
                v
            })
            .collect()
    }

    #[test]
    fn soft_update_blends_every_parameter() {
        let dev = Device::flex().autodiff();
        let cfg = MlpConfig::new(3, &[5], 2);
        let online = cfg.init(MlpInit::Orthogonal, &mut stream(0, &["a"]), &dev);
        let target = target_copy(&cfg.init(MlpInit::RLKIT, &mut stream(0, &["b"]), &dev));
        assert!(!target.layers()[0].weight.val().is_autodiff());
        let (p_on, p_tg) = (params(&online), params(&target));
        let updated = soft_update(target, &online, 0.25);
        assert!(!updated.layers()[0].weight.val().is_autodiff());
        for ((u, o), t) in params(&updated).iter().zip(&p_on).zip(&p_tg) {
            assert!((u - (0.25 * o + 0.75 * t)).abs() < 1e-6);
        }
        // τ = 1 copies the online network exactly.
        assert_eq!(params(&soft_update(updated, &online, 1.0)), p_on);
    }
}
