//! The measuring tools behind `neumann bench`, `speedup` and `curve`, and the charts they
//! draw. Only [`bench`]'s scenes and rays are public: the criterion benchmarks use them.

pub mod bench;
pub(crate) mod curve;
pub(crate) mod plot;
pub(crate) mod speedup;
