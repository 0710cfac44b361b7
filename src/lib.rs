//! neumann: a physically based CPU renderer tracing rays in 8-wide SIMD packets.
//!
//! `neumann-kernels` (re-exported as [`kernels`]) answers ray–primitive queries; this crate
//! builds the renderer on top of it through the [`tracer::Tracer`] seam.

#![forbid(unsafe_code)]

pub use neumann_kernels as kernels;

pub mod bsdf;
pub mod camera;
pub mod cli;
pub mod film;
pub mod image_io;
pub mod integrator;
pub mod lanes;
pub mod light;
pub mod material;
pub mod metrics;
pub mod num;
pub mod offset;
pub mod partial;
pub mod render;
pub mod rng;
pub mod sampler;
pub mod scene;
pub mod spawn;
pub mod tools;
pub mod tracer;
pub mod warp;

#[cfg(test)]
mod eight_lane_tests;
