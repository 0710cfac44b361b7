//! neumann: a physically based CPU renderer tracing rays in 8-wide SIMD packets.
//!
//! `neumann-kernels` (re-exported as [`kernels`]) answers ray–primitive queries; this crate
//! builds the renderer on top of it through the [`tracer::Tracer`] seam.

pub use neumann_kernels as kernels;

pub mod bench;
pub mod cli;
pub mod rng;
pub mod tracer;
