//! The key from which an episode's drawn look (weather, DMControl-GB's scene colours) is
//! made: the stream's seed and the episode's reset seed, so that training and evaluation
//! episodes with the same reset seeds look the same whatever ran before them.

/// The key of the episode reset with `reset_seed` (its reset count `resets` when reset
/// without one, kept apart from seeds by the top bit) in the stream `stream_seed`.
pub(crate) fn episode_key(stream_seed: u64, reset_seed: Option<u64>, resets: u64) -> u64 {
    let episode = reset_seed.unwrap_or(resets | (1 << 63));
    stream_seed.wrapping_mul(0x2545_F491_4F6C_DD1D) ^ episode.wrapping_mul(0x9E37_79B9_7F4A_7C15)
}
