//! Helpers for tests that hold the two widths against each other.

use super::{F, V, W1, W8};
use crate::lanes::Real;

/// Lane `l` of width-8 lanes as the width-1 value.
pub fn lane(x: F<W8>, l: usize) -> F<W1> {
    x.lane(l)
}

/// Lane `l` of a width-8 vector.
pub fn lane3(v: V<W8>, l: usize) -> V<W1> {
    crate::lanes::V3::new(v.x.lane(l), v.y.lane(l), v.z.lane(l))
}

/// The bits of a width-1 vector, for exact comparisons.
pub fn bits3(v: V<W1>) -> [u32; 3] {
    [v.x.to_bits(), v.y.to_bits(), v.z.to_bits()]
}
