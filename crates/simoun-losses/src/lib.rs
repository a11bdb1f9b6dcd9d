//! Simoun's auxiliary losses (transition, contrastive, reward), augmentations and
//! intrinsic rewards.
//!
//! Not implemented yet: reserved in the workspace; the losses land with issue 3.
