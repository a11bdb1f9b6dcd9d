//! What an estimator refuses.

/// Input an estimator cannot use.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum AnalysisError {
    /// The two sets do not pair up.
    #[error("{what}: {left} samples against {right}; the sets must pair up")]
    Unpaired {
        /// Which input.
        what: &'static str,
        /// Samples of the first set.
        left: usize,
        /// Samples of the second.
        right: usize,
    },
    /// Too few samples for the estimator.
    #[error("{what}: {samples} samples; at least {needed} are needed")]
    TooFew {
        /// Which input.
        what: &'static str,
        /// Samples given.
        samples: usize,
        /// Samples needed.
        needed: usize,
    },
    /// A sample whose size differs from the first's, or a value that is not finite.
    #[error("{what}: sample {index}: {reason}")]
    BadSample {
        /// Which input.
        what: &'static str,
        /// The sample.
        index: usize,
        /// What is wrong.
        reason: String,
    },
}
