//! Light tracing and bidirectional path tracing.

use super::mis::MisMode;
use crate::material::Sampling;

/// Settings of light tracing and BDPT.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BdptConfig {
    /// Longest path, in segments (the same meaning as for the path tracer).
    pub max_depth: u32,
    pub mis: MisMode,
    pub sampling: Sampling,
    /// Russian roulette starts at this many segments (on both subpaths).
    pub rr_start: u32,
    /// Light tracing only: the (s, 1) strategies, unweighted.
    pub light_only: bool,
    /// Keep every contribution with its strategy (for per-strategy images).
    pub record_strategies: bool,
}

impl Default for BdptConfig {
    fn default() -> Self {
        BdptConfig {
            max_depth: 16,
            mis: MisMode::Power,
            sampling: Sampling::Importance,
            rr_start: 3,
            light_only: false,
            record_strategies: false,
        }
    }
}
