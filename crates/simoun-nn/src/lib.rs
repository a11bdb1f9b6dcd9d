//! Simoun's networks (dual-path encoder, structural interactive module, fusion, actor,
//! critic), backend-agnostic on burn 0.22.
//!
//! Not implemented yet: this crate is reserved in the workspace so that its dependency
//! graph (burn with the `flex` and `ndarray` backends) is fixed; the networks land with
//! issue 3.
