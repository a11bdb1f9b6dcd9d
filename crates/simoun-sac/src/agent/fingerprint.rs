//! A hash of every parameter's value: two agents with equal fingerprints hold the same
//! weights bit for bit (parameter ids, which differ between processes, do not count).

use super::Agent;
use super::device_reads::read_floats;
use super::heads::{CriticHead, PolicyHead};
use burn::module::{Module, ModuleVisitor, Param};
use burn::tensor::Tensor;
use simoun_nn::PixelEncoder;

/// FNV-1a over the parameters' f32 bits, in visiting order.
struct Fingerprint(u64);

impl Fingerprint {
    fn add(&mut self, word: u32) {
        for byte in word.to_le_bytes() {
            self.0 ^= u64::from(byte);
            self.0 = self.0.wrapping_mul(0x0000_0100_0000_01b3);
        }
    }
}

impl ModuleVisitor for Fingerprint {
    fn visit_float<const D: usize>(&mut self, param: &Param<Tensor<D>>) {
        let values = read_floats(param.val());
        self.add(values.len() as u32);
        for v in values {
            self.add(v.to_bits());
        }
    }
}

fn visit<M: Module>(module: &M, hash: &mut Fingerprint) {
    module.visit(hash);
}

impl Agent {
    /// A hash of every module's parameter values (online and target networks, actor,
    /// temperature, auxiliary models), for comparing two runs bit for bit.
    pub fn weights_fingerprint(&self) -> u64 {
        let mut hash = Fingerprint(0xcbf2_9ce4_8422_2325);
        for critic in [&self.critic, &self.target_critic] {
            match critic {
                CriticHead::Continuous(c) => visit(c, &mut hash),
                CriticHead::Discrete(c) => visit(c, &mut hash),
            }
        }
        match &self.actor {
            PolicyHead::Gaussian(a) => visit(a, &mut hash),
            PolicyHead::Categorical(a) => visit(a, &mut hash),
        }
        if let Some(head) = &self.actor_features {
            visit(head, &mut hash);
        }
        visit(&self.temperature, &mut hash);
        visit(&self.auxiliary, &mut hash);
        if let Some(e) = &self.encoders {
            for encoder in [&e.online, &e.target] {
                match encoder {
                    PixelEncoder::DualPath(d) => visit(d, &mut hash),
                    PixelEncoder::SinglePath(s) => visit(s, &mut hash),
                    PixelEncoder::EarlyFusion(f) => visit(f, &mut hash),
                }
            }
        }
        hash.0
    }
}
