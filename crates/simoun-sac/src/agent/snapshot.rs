//! Everything needed to resume an agent: weights of every module (online and target),
//! optimizer states, generators, the intrinsic-reward statistics and the update counter.

use super::heads::{CriticHead, PolicyHead};
use super::{Agent, Auxiliary};
use burn::module::Module;
use burn::optim::ModuleOptimizer;
use burn::store::ModuleRecord;
use burn::tensor::Bytes;
use rand::SeedableRng;
use rand_chacha::ChaCha12Rng;
use serde::{Deserialize, Serialize};
use simoun_losses::{DeviceIntrinsicScale, IntrinsicScale};
use simoun_nn::PixelEncoder;

/// A snapshot failed to serialise or to load.
#[derive(Debug, thiserror::Error)]
#[error("agent snapshot: {what}: {reason}")]
pub struct SnapshotError {
    /// Which part.
    pub what: String,
    /// What went wrong.
    pub reason: String,
}

/// An agent's state as named byte blobs (burnpack records), plain data for serde.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct AgentSnapshot {
    /// Module records, by name.
    pub modules: Vec<(String, Vec<u8>)>,
    /// Optimizer records, by name.
    pub optimizers: Vec<(String, Vec<u8>)>,
    /// Generator states, by name (`augmentation`); empty in snapshots made before they
    /// were saved, whose generators then restart from their seeds.
    pub generators: Vec<(String, Vec<u8>)>,
    /// The intrinsic-reward schedule and normaliser.
    pub intrinsic: IntrinsicScale,
    /// Updates done.
    pub updates: u64,
}

fn module_bytes<M: Module>(name: &str, m: &M) -> Result<(String, Vec<u8>), SnapshotError> {
    let bytes = m
        .clone()
        .into_record()
        .into_bytes()
        .map_err(|e| SnapshotError {
            what: name.into(),
            reason: format!("{e:?}"),
        })?;
    Ok((name.into(), bytes.to_vec()))
}

/// The record of the encoder inside the enum, so that a dual-path snapshot is what it was
/// before single-path encoders existed.
fn encoder_bytes(name: &str, e: &PixelEncoder) -> Result<(String, Vec<u8>), SnapshotError> {
    match e {
        PixelEncoder::DualPath(d) => module_bytes(name, d),
        PixelEncoder::SinglePath(s) => module_bytes(name, s),
        PixelEncoder::EarlyFusion(f) => module_bytes(name, f),
    }
}

fn load_encoder(
    list: &[(String, Vec<u8>)],
    name: &str,
    e: PixelEncoder,
) -> Result<PixelEncoder, SnapshotError> {
    Ok(match e {
        PixelEncoder::DualPath(d) => PixelEncoder::DualPath(load_module(list, name, d)?),
        PixelEncoder::SinglePath(s) => PixelEncoder::SinglePath(load_module(list, name, s)?),
        PixelEncoder::EarlyFusion(f) => PixelEncoder::EarlyFusion(load_module(list, name, f)?),
    })
}

/// The record of the actor inside its enum (a continuous agent's snapshot is what it
/// was before discrete agents existed).
fn policy_bytes(name: &str, p: &PolicyHead) -> Result<(String, Vec<u8>), SnapshotError> {
    match p {
        PolicyHead::Gaussian(a) => module_bytes(name, a),
        PolicyHead::Categorical(a) => module_bytes(name, a),
    }
}

fn load_policy(
    list: &[(String, Vec<u8>)],
    name: &str,
    p: PolicyHead,
) -> Result<PolicyHead, SnapshotError> {
    Ok(match p {
        PolicyHead::Gaussian(a) => PolicyHead::Gaussian(load_module(list, name, a)?),
        PolicyHead::Categorical(a) => PolicyHead::Categorical(load_module(list, name, a)?),
    })
}

/// The record of a critic inside its enum, as [`policy_bytes`].
fn critic_bytes(name: &str, c: &CriticHead) -> Result<(String, Vec<u8>), SnapshotError> {
    match c {
        CriticHead::Continuous(q) => module_bytes(name, q),
        CriticHead::Discrete(q) => module_bytes(name, q),
    }
}

fn load_critic(
    list: &[(String, Vec<u8>)],
    name: &str,
    c: CriticHead,
) -> Result<CriticHead, SnapshotError> {
    Ok(match c {
        CriticHead::Continuous(q) => CriticHead::Continuous(load_module(list, name, q)?),
        CriticHead::Discrete(q) => CriticHead::Discrete(load_module(list, name, q)?),
    })
}

fn optimizer_bytes(name: &str, o: &ModuleOptimizer) -> Result<(String, Vec<u8>), SnapshotError> {
    let bytes = o.into_bytes().map_err(|e| SnapshotError {
        what: name.into(),
        reason: format!("{e:?}"),
    })?;
    Ok((name.into(), bytes.to_vec()))
}

/// A ChaCha generator's position: seed (32 bytes), stream and word position, little endian.
fn generator_bytes(rng: &ChaCha12Rng) -> Vec<u8> {
    let mut bytes = rng.get_seed().to_vec();
    bytes.extend_from_slice(&rng.get_stream().to_le_bytes());
    bytes.extend_from_slice(&rng.get_word_pos().to_le_bytes());
    bytes
}

fn generator_from_bytes(bytes: &[u8]) -> Result<ChaCha12Rng, SnapshotError> {
    let bad = || SnapshotError {
        what: "augmentation generator".into(),
        reason: format!("expected 56 bytes, found {}", bytes.len()),
    };
    if bytes.len() != 56 {
        return Err(bad());
    }
    let seed: [u8; 32] = bytes[..32].try_into().map_err(|_| bad())?;
    let stream = u64::from_le_bytes(bytes[32..40].try_into().map_err(|_| bad())?);
    let word_pos = u128::from_le_bytes(bytes[40..56].try_into().map_err(|_| bad())?);
    let mut rng = ChaCha12Rng::from_seed(seed);
    rng.set_stream(stream);
    rng.set_word_pos(word_pos);
    Ok(rng)
}

fn find<'a>(list: &'a [(String, Vec<u8>)], name: &str) -> Result<&'a [u8], SnapshotError> {
    list.iter()
        .find(|(n, _)| n == name)
        .map(|(_, b)| b.as_slice())
        .ok_or_else(|| SnapshotError {
            what: name.into(),
            reason: "missing from the snapshot (was it made with another agent config?)".into(),
        })
}

fn load_module<M: Module>(
    list: &[(String, Vec<u8>)],
    name: &str,
    m: M,
) -> Result<M, SnapshotError> {
    let record = ModuleRecord::from_bytes(Bytes::from_bytes_vec(find(list, name)?.to_vec()))
        .map_err(|e| SnapshotError {
            what: name.into(),
            reason: format!("{e:?}"),
        })?;
    Ok(m.load_record(record))
}

fn load_optimizer(
    list: &[(String, Vec<u8>)],
    name: &str,
    o: ModuleOptimizer,
) -> Result<ModuleOptimizer, SnapshotError> {
    o.from_bytes(Bytes::from_bytes_vec(find(list, name)?.to_vec()))
        .map_err(|e| SnapshotError {
            what: name.into(),
            reason: format!("{e:?}"),
        })
}

/// The auxiliary models: one entry, or (snapshots made before they shared one module) one
/// entry per model.
fn load_auxiliary(list: &[(String, Vec<u8>)], aux: Auxiliary) -> Result<Auxiliary, SnapshotError> {
    if find(list, "auxiliary").is_ok() {
        return load_module(list, "auxiliary", aux);
    }
    let Auxiliary {
        transition,
        reward,
        contrastive,
        curiosity,
    } = aux;
    Ok(Auxiliary {
        transition: transition
            .map(|t| load_module(list, "transition", t))
            .transpose()?,
        reward: reward
            .map(|r| load_module(list, "reward_model", r))
            .transpose()?,
        contrastive: contrastive
            .map(|c| load_module(list, "contrastive", c))
            .transpose()?,
        curiosity: load_module(list, "curiosity", curiosity)?,
    })
}

impl Agent {
    /// The agent's full state.
    pub fn snapshot(&self) -> Result<AgentSnapshot, SnapshotError> {
        let mut modules = vec![
            critic_bytes("critic", &self.critic)?,
            critic_bytes("target_critic", &self.target_critic)?,
            policy_bytes("actor", &self.actor)?,
            module_bytes("temperature", &self.temperature)?,
            module_bytes("auxiliary", &self.auxiliary)?,
        ];
        if let Some(e) = &self.encoders {
            modules.push(encoder_bytes("encoder", &e.online)?);
            modules.push(encoder_bytes("target_encoder", &e.target)?);
        }
        if let Some(head) = &self.actor_features {
            modules.push(module_bytes("actor_features", head)?);
        }
        let mut optimizers = vec![
            optimizer_bytes("critic", &self.critic_optim)?,
            optimizer_bytes("encoder", &self.encoder_optim)?,
            optimizer_bytes("actor", &self.actor_optim)?,
            optimizer_bytes("alpha", &self.alpha_optim)?,
            optimizer_bytes("aux", &self.aux_optim)?,
        ];
        if self.actor_features.is_some() {
            optimizers.push(optimizer_bytes(
                "actor_features",
                &self.actor_features_optim,
            )?);
        }
        Ok(AgentSnapshot {
            modules,
            optimizers,
            generators: vec![("augmentation".into(), generator_bytes(&self.rng))],
            intrinsic: self.intrinsic.to_host(),
            updates: self.updates,
        })
    }

    /// Restores a state made by [`Agent::snapshot`] on an agent of the same config.
    pub fn restore(&mut self, s: &AgentSnapshot) -> Result<(), SnapshotError> {
        let m = &s.modules;
        let o = &s.optimizers;
        self.critic = load_critic(m, "critic", self.critic.clone())?;
        self.target_critic = load_critic(m, "target_critic", self.target_critic.clone())?.no_grad();
        self.actor = load_policy(m, "actor", self.actor.clone())?;
        self.temperature = load_module(m, "temperature", self.temperature.clone())?;
        self.auxiliary = load_auxiliary(m, self.auxiliary.clone())?;
        if let Some(e) = self.encoders.as_mut() {
            e.online = load_encoder(m, "encoder", e.online.clone())?;
            e.target = load_encoder(m, "target_encoder", e.target.clone())?.no_grad();
        }
        self.critic_optim = load_optimizer(o, "critic", self.critic_optim.clone())?;
        // Snapshots made before the encoder had its own optimizer kept the encoder's
        // moments in the critic's record (by parameter id): that record serves both.
        let encoder_record = if find(o, "encoder").is_ok() {
            "encoder"
        } else {
            "critic"
        };
        self.encoder_optim = load_optimizer(o, encoder_record, self.encoder_optim.clone())?;
        self.actor_optim = load_optimizer(o, "actor", self.actor_optim.clone())?;
        self.alpha_optim = load_optimizer(o, "alpha", self.alpha_optim.clone())?;
        self.aux_optim = load_optimizer(o, "aux", self.aux_optim.clone())?;
        if let Some(head) = self.actor_features.take() {
            self.actor_features = Some(load_module(m, "actor_features", head)?);
            let optim = self.actor_features_optim.clone();
            self.actor_features_optim = load_optimizer(o, "actor_features", optim)?;
        }
        if let Ok(bytes) = find(&s.generators, "augmentation") {
            self.rng = generator_from_bytes(bytes)?;
        }
        self.intrinsic = DeviceIntrinsicScale::new(&s.intrinsic, &self.device);
        self.updates = s.updates;
        Ok(())
    }
}
