//! neumann: a physically based CPU renderer tracing rays in 8-wide SIMD packets.
pub use neumann_kernels as kernels;
