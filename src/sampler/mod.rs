//! Where an integrator's random numbers come from: a sampler, drawn from by dimension.
//!
//! Every pixel sample draws its numbers from a fixed budget of dimensions, in this order:
//!
//! | dimensions | what |
//! |---|---|
//! | 0, 1 | the camera: the offset in the pixel (through the [`Filter`]) |
//! | then 7 per vertex, for the first [`VERTICES`] vertices: | |
//! | +0 | next event: which light |
//! | +1, +2 | next event: the point on it |
//! | +3 | the BSDF: which lobe (glass: reflect or refract; the Gaussian lobe: accept) |
//! | +4, +5 | the BSDF: the direction |
//! | +6 | Russian roulette |
//!
//! A light subpath (light tracing, BDPT) has its own dimensions of the same layout, with a
//! scrambling of its own: its start takes vertex 0's (the light, the point on it, the face,
//! the direction). Numbers beyond the budget (later vertices, the Gaussian lobe's second
//! and later tries) come from the sample's independent stream.
//!
//! Three samplers fill the budget ([`SamplerKind`]): `independent` draws every number from
//! the sample's xoshiro stream (as all numbers past the budget are drawn); `stratified`
//! jitters each dimension (and each 2-D pair, on a grid) over the pixel's samples, its
//! strata shuffled per pixel and dimension; `sobol` takes each 2-D pair, the two 1-D
//! numbers of light choice and lobe together, and the roulette number from the first two
//! dimensions of an Owen-scrambled Sobol sequence (Burley's, built in lanes from the
//! `sobol_burley` crate's blocks), scrambled and shuffled per pixel and sequence (padding,
//! as pbrt-v4's `PaddedSobolSampler`). Each is a function of (seed, pixel, sample index,
//! dimension) and, for `stratified`, of the sample count, so the image depends on nothing
//! else: not on threads, tiles or backend.

mod filter;
mod sobol;
mod stratified;

pub use self::filter::{Filter, FilterKind};
pub use self::stratified::Strata;

use self::sobol::Dims;
use crate::lanes::rng::{LaneRng, mix, stream_state};
use crate::lanes::{F, I, Int, Lanes, M, Mask, Real};

/// Vertices per subpath that draw from the sampler's dimensions; later ones draw
/// independent numbers.
pub const VERTICES: i32 = 16;

/// Dimensions of one vertex.
pub const PER_VERTEX: u32 = 7;

/// Dimensions before the first vertex's (the camera's pair).
pub const CAMERA_DIMS: u32 = 2;

/// How the numbers of the budget are made.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash, clap::ValueEnum, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum SamplerKind {
    /// Independent uniform numbers, one stream per pixel sample.
    #[default]
    Independent,
    /// Jittered strata over the pixel's samples, per dimension.
    Stratified,
    /// Owen-scrambled Sobol points, padded per dimension.
    Sobol,
}

impl SamplerKind {
    pub const ALL: [SamplerKind; 3] = [
        SamplerKind::Independent,
        SamplerKind::Stratified,
        SamplerKind::Sobol,
    ];

    pub fn name(self) -> &'static str {
        match self {
            SamplerKind::Independent => "independent",
            SamplerKind::Stratified => "stratified",
            SamplerKind::Sobol => "sobol",
        }
    }

    pub fn parse(s: &str) -> Option<SamplerKind> {
        SamplerKind::ALL.into_iter().find(|k| k.name() == s)
    }
}

/// A render's sampler: its kind, the seed, and the samples per pixel it stratifies over.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Sampler {
    pub kind: SamplerKind,
    pub seed: u64,
    /// The stratified sampler's strata: the samples per pixel (a sample index past them
    /// starts a new, independently shuffled set).
    pub strata: Strata,
}

impl Sampler {
    pub fn new(kind: SamplerKind, seed: u64, spp: u32) -> Sampler {
        Sampler {
            kind,
            seed,
            strata: Strata::new(spp),
        }
    }

    pub fn independent(seed: u64) -> Sampler {
        Sampler::new(SamplerKind::Independent, seed, 1)
    }

    /// The same sampler for another stream of the sample (e.g. light subpaths), whose
    /// numbers are independent of this one's.
    pub fn stream(self, tag: u64) -> Sampler {
        Sampler {
            seed: self.seed ^ tag,
            ..self
        }
    }
}

/// A draw of the budget: a vertex's slot (or the camera's pair).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Slot {
    Camera,
    LightChoice,
    LightPoint,
    BsdfLobe,
    BsdfDir,
    Roulette,
}

/// The Sobol sampler's sequences in a vertex, by the first dimension of each: one per 2-D
/// pair, one whose two dimensions are the light choice's and the lobe's numbers, one whose
/// first is the roulette number.
const SEQUENCES: [u32; 4] = [0, 1, 4, 6];

impl Slot {
    /// The slot's Sobol sequence in its vertex (an index into [`SEQUENCES`]; the camera's
    /// pair is a sequence of its own) and which of the sequence's two dimensions the
    /// slot's first number is.
    fn sequence(self) -> (usize, usize) {
        match self {
            Slot::Camera | Slot::LightChoice => (0, 0),
            Slot::BsdfLobe => (0, 1),
            Slot::LightPoint => (1, 0),
            Slot::BsdfDir => (2, 0),
            Slot::Roulette => (3, 0),
        }
    }

    /// The slot's first dimension within its vertex, and whether it is a 2-D pair.
    fn offset(self) -> (u32, bool) {
        match self {
            Slot::Camera => (0, true),
            Slot::LightChoice => (0, false),
            Slot::LightPoint => (1, true),
            Slot::BsdfLobe => (3, false),
            Slot::BsdfDir => (4, true),
            Slot::Roulette => (6, false),
        }
    }
}

/// One pixel sample's numbers in each lane: the sampler's dimensions, and the sample's
/// independent stream for the rest.
#[derive(Clone, Copy, Debug, Default)]
pub struct Draws<L: Lanes> {
    pub(crate) kind: SamplerKind,
    pub(crate) strata: Strata,
    /// The independent stream (every number, for the independent sampler).
    pub(crate) rng: LaneRng<L>,
    /// Per lane: the pixel's scrambling key, the sample's index (bit-reversed for the Sobol
    /// sampler, whose scrambles read it so), the vertex drawing.
    pub(crate) key: I<L>,
    pub(crate) index: I<L>,
    pub(crate) vertex: I<L>,
    /// Sobol numbers made ahead of their draws. At width one: the numbers of batch
    /// `cached` (see [`Draws::batch_numbers`]), first components then second ones. At
    /// width eight: the pair of slot `kept`, one lane each (see [`Draws::get2_then`]).
    cache: [f32; 16],
    cached: i32,
    kept: Option<Slot>,
    /// At width eight (Sobol): the seeds of the vertex's next-event and BSDF sequences
    /// ([`SEEDED`]), made when the vertex is set, so that their hashes run while the hit is
    /// shaded instead of in the chain of the draws that read them. `None` until then, and
    /// in packets lanes moved into.
    seeds: Option<[I<L>; 2]>,
}

/// A one-lane sample makes its Sobol numbers eight sequences at a time, one lane each
/// ([`Draws::batch_numbers`]): in order the camera's, then each vertex's four
/// ([`SEQUENCES`]), so that one pass serves two vertices. Where `slot`'s sequence at vertex
/// `v` is in that order, and which of its dimensions the slot's first number is.
fn batch_position(v: i32, slot: Slot) -> (i32, usize) {
    match slot {
        Slot::Camera => (0, 0),
        _ => {
            let (sequence, component) = slot.sequence();
            (1 + SEQUENCES.len() as i32 * v + sequence as i32, component)
        }
    }
}

/// The slots whose seeds a vertex at width eight makes when it is set ([`Draws::seeds`]).
const SEEDED: [Slot; 2] = [Slot::LightPoint, Slot::BsdfDir];

/// Sequences in a one-lane sample's batch.
const BATCH: i32 = 8;

impl<L: Lanes> Draws<L> {
    /// The draws of sample `index` of pixel `pixel`, `at(l)` in lane `l`, starting at the
    /// camera.
    #[inline(always)]
    pub fn new(s: &Sampler, at: impl Fn(usize) -> (u64, u64)) -> Draws<L> {
        let rng = LaneRng::<L>::from_fn(|l| {
            let (pixel, index) = at(l);
            stream_state(s.seed, pixel, index)
        });
        let index = |l: usize| at(l).1 as u32;
        let (key, index) = match s.kind {
            SamplerKind::Independent => (I::<L>::splat(0), I::<L>::splat(0)),
            SamplerKind::Stratified => (
                I::<L>::from_fn(|l| pixel_key(s.seed, at(l).0) as i32),
                I::<L>::from_fn(|l| index(l) as i32),
            ),
            SamplerKind::Sobol => (
                I::<L>::from_fn(|l| pixel_key(s.seed, at(l).0) as i32),
                I::<L>::from_fn(|l| index(l).reverse_bits() as i32),
            ),
        };
        Draws {
            kind: s.kind,
            strata: s.strata,
            rng,
            key,
            index,
            vertex: I::<L>::splat(-1),
            cache: [0.0; 16],
            cached: i32::MIN,
            kept: None,
            seeds: None,
        }
    }

    /// Independent draws from `rng`.
    pub fn independent(rng: LaneRng<L>) -> Draws<L> {
        Draws {
            rng,
            cached: i32::MIN,
            ..Draws::default()
        }
    }

    /// Later draws are vertex `v`'s (0: the first vertex after the camera, or a light
    /// subpath's start).
    #[inline(always)]
    pub fn set_vertex(&mut self, v: I<L>) {
        self.vertex = v;
        self.kept = None;
        self.seeds = (L::N > 1 && self.kind == SamplerKind::Sobol)
            .then(|| SEEDED.map(|slot| self.sequence_seed(slot)));
    }

    /// Drops what was made ahead for the vertex (the pair kept for a later draw, the
    /// seeds), which lanes moved from other packets do not share.
    #[inline(always)]
    pub(crate) fn forget_ahead(&mut self) {
        self.kept = None;
        self.seeds = None;
    }

    /// Makes vertex `v`'s first numbers ahead of its first draw (one lane, Sobol): called
    /// once a path goes on, so that their chain of hashes overlaps the tracing of the next
    /// ray instead of holding up the vertex's first draw. Changes no number.
    #[inline(always)]
    pub fn prepare(&mut self, v: I<L>) {
        if L::N == 1 && self.kind == SamplerKind::Sobol && v.lane(0) < VERTICES {
            self.cache_batch(batch_position(v.lane(0), Slot::LightChoice).0 / BATCH);
        }
    }

    /// Fills the one-lane cache with batch `b`'s numbers, unless it holds them.
    #[inline(always)]
    fn cache_batch(&mut self, b: i32) {
        if self.cached != b {
            let numbers = self.batch_numbers(b);
            self.cache = numbers;
            self.cached = b;
        }
    }

    /// The 1-D number of `slot` in the lanes of `m` (the other lanes' are meaningless).
    #[inline(always)]
    pub fn get1(&mut self, slot: Slot, m: M<L>) -> F<L> {
        self.draw(slot, Dims::First, m)[0]
    }

    /// The 2-D pair of `slot` in the lanes of `m`.
    #[inline(always)]
    pub fn get2(&mut self, slot: Slot, m: M<L>) -> [F<L>; 2] {
        self.draw(slot, Dims::Both, m)
    }

    /// The pair of `pair` and the number of `middle`, drawn in the order pair's first,
    /// middle, pair's second (as the Gaussian lobe's first try reads them).
    #[inline(always)]
    pub fn get2_around(&mut self, pair: Slot, middle: Slot, m: M<L>) -> ([F<L>; 2], F<L>) {
        if self.kind == SamplerKind::Independent {
            let a = self.rng.f32_in(m);
            let b = self.rng.f32_in(m);
            return ([a, self.rng.f32_in(m)], b);
        }
        let b = self.get1(middle, m);
        (self.get2(pair, m), b)
    }

    /// Passes over a vertex's 1-D number that would not be read, in the lanes of `m`: the
    /// numbers of the budget are addressed by slot, so within it the samplers make none
    /// (no other number moves). Numbers from the stream are drawn all the same (every one
    /// for the independent sampler, those past the budget for the others), so that the
    /// stream's later numbers stay where they were.
    #[inline(always)]
    pub fn skip1(&mut self, m: M<L>) {
        let from_stream = match self.kind {
            SamplerKind::Independent => m,
            _ => m & !self.vertex.lt(I::<L>::splat(VERTICES)),
        };
        if from_stream.any() {
            self.rng.f32_in(from_stream);
        }
    }

    /// An independent number, outside the budget.
    #[inline(always)]
    pub fn extra(&mut self, m: M<L>) -> F<L> {
        self.rng.f32_in(m)
    }

    /// `slot`'s first number (and second, for [`Dims::Both`]) in the lanes of `m`: from
    /// the sampler within the budget, from the stream past it.
    #[inline(always)]
    fn draw(&mut self, slot: Slot, dims: Dims, m: M<L>) -> [F<L>; 2] {
        if self.kind == SamplerKind::Independent {
            let a = self.rng.f32_in(m);
            let b = match dims {
                Dims::Both => self.rng.f32_in(m),
                Dims::First => F::<L>::zero(),
            };
            return [a, b];
        }
        if L::N == 1 && self.kind == SamplerKind::Sobol {
            // The camera's pair is made with vertex 0's numbers.
            let v = if slot == Slot::Camera {
                0
            } else {
                self.vertex.lane(0)
            };
            if v < VERTICES {
                return self.batch_draw(v, slot, dims);
            }
        }
        if L::N > 1 && self.kind == SamplerKind::Sobol {
            return self.sobol_lanes(slot, dims, m);
        }
        self.draw_sampled(slot, dims, m)
    }

    /// A one-lane sample's Sobol numbers of `slot` at vertex `v` (within the budget), from
    /// its batch's, made at once ([`Draws::batch_numbers`]).
    #[inline(always)]
    fn batch_draw(&mut self, v: i32, slot: Slot, dims: Dims) -> [F<L>; 2] {
        let (position, component) = batch_position(v, slot);
        self.cache_batch(position / BATCH);
        let l = (position % BATCH) as usize;
        let second = if dims == Dims::Both {
            self.cache[8 + l]
        } else {
            0.0
        };
        [
            F::<L>::splat(self.cache[8 * component + l]),
            F::<L>::splat(second),
        ]
    }

    /// [`Draws::draw`] for the stratified sampler, and for the Sobol sampler at width one
    /// past the budget: out of line, so that the independent sampler's draws stay a few
    /// instructions wherever shading code inlines them.
    #[inline(never)]
    fn draw_sampled(&mut self, slot: Slot, dims: Dims, m: M<L>) -> [F<L>; 2] {
        let (within, u) = self.past_budget(slot, dims, m);
        if !within.any() {
            return u;
        }
        let v = match self.kind {
            SamplerKind::Sobol => self.sobol(slot, dims),
            _ => self.stratified(slot, dims, within),
        };
        select2::<L>(within, v, u)
    }

    /// [`Draws::draw`] for the Sobol sampler at width eight, inline: a call makes the
    /// shading around it spill the vector registers it holds (all are caller-saved), and
    /// out of line the packet backend's Sobol renders measured 3 % slower.
    #[inline(always)]
    fn sobol_lanes(&mut self, slot: Slot, dims: Dims, m: M<L>) -> [F<L>; 2] {
        let (within, u) = self.past_budget(slot, dims, m);
        if !within.any() {
            return u;
        }
        let v = if self.kept == Some(slot) {
            self.kept = None;
            [0, 1].map(|c| F::<L>::from_fn(|l| self.cache[8 * c + l]))
        } else {
            self.sobol(slot, dims)
        };
        select2::<L>(within, v, u)
    }

    /// The lanes of `m` whose vertex is within the budget, and the stream's numbers of
    /// the others (drawn only in those lanes).
    #[inline(always)]
    fn past_budget(&mut self, slot: Slot, dims: Dims, m: M<L>) -> (M<L>, [F<L>; 2]) {
        let within = if slot == Slot::Camera {
            m
        } else {
            m & self.vertex.lt(I::<L>::splat(VERTICES))
        };
        let past = m & !within;
        let mut u = [F::<L>::zero(); 2];
        if past.any() {
            u[0] = self.rng.f32_in(past);
            if dims == Dims::Both {
                u[1] = self.rng.f32_in(past);
            }
        }
        (within, u)
    }

    /// The 2-D pair of `slot` in the lanes of `m`, with `later`'s pair (another slot of
    /// the same vertex, drawn later) made alongside it and kept for its draw: at width
    /// eight, the Sobol sampler's two chains of multiplies then overlap instead of each
    /// holding up the shading that reads it. Changes no number.
    #[inline(always)]
    pub fn get2_then(&mut self, slot: Slot, later: Slot, m: M<L>) -> [F<L>; 2] {
        if L::N > 1 && self.kind == SamplerKind::Sobol {
            return self.draw_keeping(slot, later, m);
        }
        self.get2(slot, m)
    }

    /// [`Draws::get2_then`] for the Sobol sampler at width eight.
    #[inline(always)]
    fn draw_keeping(&mut self, slot: Slot, later: Slot, m: M<L>) -> [F<L>; 2] {
        debug_assert!(slot != later);
        self.kept = None;
        let ahead = self.sobol(later, Dims::Both);
        for (c, v) in ahead.iter().enumerate() {
            for l in 0..L::N {
                self.cache[8 * c + l] = v.lane(l);
            }
        }
        let now = self.sobol_lanes(slot, Dims::Both, m);
        self.kept = Some(later);
        now
    }

    /// The dimension of `slot` at each lane's vertex (the camera's: 0).
    #[inline(always)]
    fn dim(&self, slot: Slot) -> I<L> {
        match slot {
            Slot::Camera => I::<L>::splat(0),
            _ => self.vertex_dim(slot.offset().0),
        }
    }

    /// Dimension `offset` of each lane's vertex.
    #[inline(always)]
    fn vertex_dim(&self, offset: u32) -> I<L> {
        self.vertex
            .wrapping_mul(I::<L>::splat(PER_VERTEX as i32))
            .wrapping_add(I::<L>::splat((CAMERA_DIMS + offset) as i32))
    }

    /// The seed of `slot`'s Sobol sequence at each lane's vertex.
    #[inline(always)]
    fn sequence_seed(&self, slot: Slot) -> I<L> {
        let dim = match slot {
            Slot::Camera => I::<L>::splat(0),
            _ => self.vertex_dim(SEQUENCES[slot.sequence().0]),
        };
        sobol::seed::<L>(self.key, dim)
    }

    /// The Sobol numbers of `slot` in every lane (meaningless in lanes past the budget).
    #[inline(always)]
    fn sobol(&self, slot: Slot, dims: Dims) -> [F<L>; 2] {
        let component = slot.sequence().1;
        let seed = match (self.seeds, SEEDED.iter().position(|&s| s == slot)) {
            (Some(seeds), Some(k)) => seeds[k],
            _ => self.sequence_seed(slot),
        };
        if component == 1 {
            let [_, second] = sobol::sample::<L>(self.index, seed, Dims::Both);
            return [sobol::unit::<L>(second), F::<L>::zero()];
        }
        sobol::sample::<L>(self.index, seed, dims).map(sobol::unit::<L>)
    }

    /// The stratified numbers of `slot` in the lanes of `within` (meaningless in the
    /// others).
    #[inline(always)]
    fn stratified(&self, slot: Slot, dims: Dims, within: M<L>) -> [F<L>; 2] {
        let at = stratified::LanePoint {
            key: self.key,
            index: self.index,
            dim: self.dim(slot),
            pair: slot.offset().1,
        };
        stratified::values::<L>(at, self.strata, dims == Dims::Both, within)
    }
}

impl<L: Lanes> Draws<L> {
    /// The Sobol numbers of batch `b` of a one-lane sample ([`batch_position`]), made
    /// eight sequences at a time: the first components, then the second ones. At width one
    /// each number is a chain of dependent multiplies, which eight lanes of one sample's
    /// sequences run side by side. Each is bit for bit the number the lanes of eight
    /// samples make one at a time. Inline, for the reason [`Draws::sobol_lanes`] is.
    #[inline(always)]
    fn batch_numbers(&self, b: i32) -> [f32; 16] {
        use crate::lanes::W8;
        let per_vertex = SEQUENCES.len() as i32;
        let dim = I::<W8>::from_fn(|l| match BATCH * b + l as i32 {
            0 => 0,
            position => {
                let (v, sequence) = ((position - 1) / per_vertex, (position - 1) % per_vertex);
                (CAMERA_DIMS + SEQUENCES[sequence as usize]) as i32 + v * PER_VERTEX as i32
            }
        });
        let seed = sobol::seed::<W8>(I::<W8>::splat(self.key.lane(0)), dim);
        let [a, b] = sobol::sample::<W8>(I::<W8>::splat(self.index.lane(0)), seed, Dims::Both)
            .map(sobol::unit::<W8>);
        std::array::from_fn(|k| if k < 8 { a.lane(k) } else { b.lane(k - 8) })
    }
}

/// Lanes of `m` from `a`, the others from `b`, in each of two components.
#[inline(always)]
fn select2<L: Lanes>(m: M<L>, a: [F<L>; 2], b: [F<L>; 2]) -> [F<L>; 2] {
    [F::<L>::select(m, a[0], b[0]), F::<L>::select(m, a[1], b[1])]
}

/// The scrambling key of a pixel.
pub(crate) fn pixel_key(seed: u64, pixel: u64) -> u32 {
    (mix(mix(seed ^ 0x5341_4d50_4c45_5200) ^ pixel) >> 32) as u32
}

/// A 64-bit hash of `(key, dim, more)`.
#[inline]
pub(crate) fn hash(key: u32, dim: u32, more: u64) -> u64 {
    mix((((key as u64) << 32) | dim as u64) ^ more.wrapping_mul(0x9e37_79b9_7f4a_7c15))
}

/// The largest number below 1 in f32.
pub(crate) const ONE_MINUS_EPSILON: f32 = 1.0 - f32::EPSILON / 2.0;

#[cfg(test)]
mod tests;
