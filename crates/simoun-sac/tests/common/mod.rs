//! What the agent-level tests share.

#![allow(dead_code)]

use burn::module::{Module, ModuleVisitor, Param};
use burn::tensor::Tensor;

/// Every float parameter of `m`, in visiting order.
pub fn params<M: Module>(m: &M) -> Vec<f32> {
    struct Grab(Vec<f32>);
    impl ModuleVisitor for Grab {
        fn visit_float<const D: usize>(&mut self, p: &Param<Tensor<D>>) {
            self.0
                .extend(p.val().into_data().try_to_vec::<f32>().unwrap());
        }
    }
    let mut g = Grab(Vec::new());
    m.visit(&mut g);
    g.0
}

static DEVICE_RNG: std::sync::Mutex<()> = std::sync::Mutex::new(());

/// Holds burn's process-wide device RNG for one test: the tests of a binary run on
/// parallel threads, and a test that compares two runs of one seed must not have another
/// test's draws interleaved with its own.
pub fn rng_turn() -> std::sync::MutexGuard<'static, ()> {
    DEVICE_RNG.lock().unwrap_or_else(|e| e.into_inner())
}
