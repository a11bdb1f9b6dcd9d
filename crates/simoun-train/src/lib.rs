//! The simoun training program: benchmarks today; config, training loop, evaluation and
//! checkpoints as the agent lands (see the README's status table).

pub mod bench;
