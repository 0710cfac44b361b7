//! # neumann-kernels
//!
//! Ray–sphere and ray–plane intersection for the neumann renderer, in three layouts that
//! compute the same IEEE operations in the same order and therefore agree bit for bit:
//!
//! * **scalar** — [`Geometry::intersect`] / [`Geometry::occluded`]: one ray, one primitive
//!   at a time. The reference.
//! * **packet** — [`Geometry::intersect8`] / [`Geometry::occluded8`]: eight rays in
//!   structure-of-arrays form ([`Ray8`]), each primitive broadcast to all lanes; a primitive
//!   is skipped when no lane can hit it.
//! * **wide** — [`Geometry::intersect_wide`] / [`Geometry::occluded_wide`]: one ray against
//!   eight primitives at a time (Embree's "SoA primitives" single-ray layout).
//!
//! Lanes are `wide::f32x8`: one AVX register when the build enables AVX, two SSE registers
//! otherwise. Multiply-adds are fused exactly when the build enables FMA, in the scalar
//! kernels too (see [`math`]), so the layouts agree on either build.
//!
//! The crate knows rays, hits, spheres and planes and nothing else. See [`ray`] for the
//! `(tmin, tmax)` boundary semantics and [`sphere`] for the precision measures.
//!
//! # What it exports
//! * [`Geometry`], the scene's primitives in one id space (spheres, then planes), with the
//!   queries of all three layouts, and [`Prim`], a decoded hit id;
//! * [`Spheres`] (with [`Anchor`], the form a sphere is stored in) and [`Planes`], the
//!   structure-of-arrays lists `Geometry` holds;
//! * [`Ray`] and [`Hit`] (one ray), [`Ray8`] and [`Hit8`] (a packet, [`LANES`] wide, with
//!   [`first_lanes`] for partial ones), [`NO_HIT`], and [`RayBatch`], a growable list of
//!   rays stored as packets, with [`Appender`] for appending a packet's chosen lanes;
//! * [`math`]: the fused-or-not multiply-add every layout shares;
//! * [`simd_isa`] and [`registers_per_packet`], what this build compiled to;
//! * `glam`'s [`Vec3`] and the [`wide`] crate, re-exported so callers use the same versions.

// The one exception, allowed where it stands: the BVH's cache prefetch hint.
#![deny(unsafe_code)]

pub mod bvh;
pub mod geometry;
pub mod math;
pub mod plane;
pub mod ray;
pub mod sphere;

pub use bvh::{Bvh, BvhStats};
pub use geometry::{Accel, Geometry, Prim};
pub use glam::Vec3;
pub use plane::Planes;
pub use ray::{Appender, Hit, Hit8, LANES, NO_HIT, Ray, Ray8, RayBatch, first_lanes};
pub use sphere::{Anchor, Spheres};
pub use wide;

/// The SIMD instruction set the kernels were compiled for.
pub fn simd_isa() -> &'static str {
    if cfg!(target_feature = "avx512f") {
        "AVX2+FMA (AVX-512 CPU; f32x8 uses ymm)"
    } else if cfg!(all(target_feature = "avx2", target_feature = "fma")) {
        "AVX2+FMA"
    } else if cfg!(target_feature = "avx") {
        "AVX"
    } else if cfg!(target_feature = "sse4.1") {
        "SSE4.1"
    } else if cfg!(target_feature = "sse2") {
        "SSE2"
    } else if cfg!(all(target_arch = "aarch64", target_feature = "neon")) {
        "NEON (fused multiply-add)"
    } else {
        "scalar (no SIMD)"
    }
}

/// Number of hardware registers one `f32x8` occupies on this build (1 with AVX, else 2).
pub fn registers_per_packet() -> usize {
    if cfg!(target_feature = "avx") { 1 } else { 2 }
}
