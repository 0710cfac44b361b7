//! Limits on what a scene or a command may ask for; each breach is an error naming the
//! limit.

/// Largest scene file read, in bytes. The TOML parser builds a document tree of up to
/// ~50 bytes per byte of dense input before validation, so this also bounds the loader's
/// memory (measured: tests/loader_memory.rs).
pub const MAX_FILE_BYTES: u64 = 16 << 20;
/// Largest image side, in pixels.
pub const MAX_SIDE: u32 = 16_384;
/// Largest image, in pixels.
pub const MAX_PIXELS: u64 = 1 << 26;
/// Most samples per pixel.
pub const MAX_SPP: u32 = 1 << 24;
/// Longest path, in segments.
pub const MAX_DEPTH: u32 = 1024;
/// Most spheres plus planes.
pub const MAX_PRIMITIVES: usize = 1 << 20;
/// Most materials.
pub const MAX_MATERIALS: usize = 1 << 16;
/// Largest magnitude of any coordinate or radius.
pub const MAX_COORD: f64 = 1e7;
/// Largest magnitude of a PNG exposure, in stops.
pub const MAX_EXPOSURE: f64 = 64.0;
/// Most worker threads.
pub const MAX_THREADS: usize = 1024;
/// Largest pixel-filter radius, in pixels.
pub const MAX_FILTER_RADIUS: f64 = 16.0;
