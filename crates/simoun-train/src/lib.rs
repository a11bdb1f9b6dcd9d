//! The simoun training program: config, training loop, evaluation, logs and atomic
//! checkpoints, and the benchmarks.

pub mod allocator;
pub mod bench;
pub mod checkpoint;
pub mod code_version;
pub mod config;
pub mod embedding_analysis;
pub mod episode_means;
pub mod eval_setting;
pub mod eval_video;
pub mod evaluation;
pub mod information_bias;
pub mod logs;
pub mod presets;
pub mod progress;
pub mod rng;
pub mod spr_checkpoint;
pub mod spr_training;
pub mod structure_masks;
pub mod structure_weights;
pub mod tensorboard;
pub mod thread_pool;
pub mod trainer;

pub use config::{
    Algorithm, ConfigError, DistractionConfig, NonFinitePolicy, ObservationMode, TrainConfig,
};
pub use spr_training::SprTrainer;
pub use trainer::Trainer;
