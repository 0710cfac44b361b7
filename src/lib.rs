//! neumann: a physically based CPU renderer tracing rays in 8-wide SIMD packets.
//!
//! `neumann-kernels` (re-exported as [`kernels`]) answers ray–primitive queries; this crate
//! builds the renderer on top of it through the [`tracer::Tracer`] seam.

// `!(x > 0.0)` is how this crate says "not positive, or NaN"; the lint's suggested
// `partial_cmp` form hides exactly the NaN case the test is there for.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

pub use neumann_kernels as kernels;

pub mod camera;
pub mod cli;
pub mod film;
pub mod image_io;
pub mod integrator;
pub mod light;
pub mod material;
pub mod metrics;
pub mod offset;
pub mod render;
pub mod rng;
pub mod sampling;
pub mod scene;
pub mod tools;
pub mod tracer;
