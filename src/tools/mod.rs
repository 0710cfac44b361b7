//! The tools behind `neumann bench`, `speedup`, `curve` and `merge`, and the charts they
//! draw. [`bench`]'s scenes and rays are public (the criterion benchmarks use them), and
//! [`merge`] (the shard tests use it).

pub mod bench;
pub(crate) mod curve;
pub mod merge;
pub(crate) mod plot;
pub(crate) mod speedup;
