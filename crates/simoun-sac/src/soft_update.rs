//! Momentum (Polyak) updates of target networks.

use burn::module::{Module, ModuleMapper, ModuleVisitor, Param};
use burn::tensor::Tensor;

struct Collect(Vec<Tensor<1>>);

impl ModuleVisitor for Collect {
    fn visit_float<const D: usize>(&mut self, param: &Param<Tensor<D>>) {
        let t = param.val().detach();
        let n = t.shape().num_elements();
        self.0.push(t.reshape([n]));
    }
}

struct Blend {
    online: std::vec::IntoIter<Tensor<1>>,
    tau: f64,
}

impl ModuleMapper for Blend {
    fn map_float<const D: usize>(&mut self, param: Param<Tensor<D>>) -> Param<Tensor<D>> {
        let online = self
            .online
            .next()
            .expect("target and online share one structure");
        let tau = self.tau;
        param.map(|target| {
            let shape = target.shape();
            (online.reshape(shape).mul_scalar(tau) + target.detach().mul_scalar(1.0 - tau)).detach()
        })
    }
}

/// `target <- tau * online + (1 - tau) * target`, parameter by parameter; the two modules
/// must have the same structure (a target made by cloning the online module).
pub fn soft_update<M: Module>(online: &M, target: M, tau: f64) -> M {
    let mut collect = Collect(Vec::new());
    online.visit(&mut collect);
    let mut blend = Blend {
        online: collect.0.into_iter(),
        tau,
    };
    target.map(&mut blend).no_grad()
}
