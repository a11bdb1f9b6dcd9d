//! Soft actor-critic and the Simoun agent.
//!
//! Not implemented yet: reserved in the workspace; SAC and the agent land with issue 3.
