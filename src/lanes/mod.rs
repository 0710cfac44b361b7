//! The lane layer: the arithmetic shading code is written in, at two widths.
//!
//! Shading (BSDFs, light sampling, MIS, camera rays, ray spawning, roulette) is written
//! once, generic over a width `L: Lanes`, and instantiated twice: [`W1`], one path at a
//! time in plain `f32`/`f64` (the scalar reference integrators), and [`W8`], eight paths
//! at a time in `wide`'s `f32x8` and two `f64x4` halves (the wavefront integrators). Every
//! operation of the trait is an IEEE operation done the same way at both widths: lane `l`
//! of a width-8 result is bit for bit what the width-1 code computes from lane `l`'s
//! inputs. Multiply-adds are fused exactly when the build enables FMA, at both widths (as
//! in the kernels), and the transcendental functions ([`math`]) are polynomials written
//! over the trait, so there is no library call whose rounding could differ.
//!
//! Control flow that depends on data is written with masks: a width-1 mask is a `bool`,
//! so `if m.any() { … }` is a plain branch there, and at width 8 runs the block for all
//! lanes when any lane needs it, with the results selected per lane.

pub mod math;
mod real;
pub mod rng;
mod vec3;
mod wide8;

pub use self::real::{Bits, Int, Mask, Real};
pub use self::vec3::V3;
pub use self::wide8::F64x8;

use wide::{f32x8, i32x8};

/// A lane width: the types shading code computes with.
pub trait Lanes: Copy + Default + Send + Sync + 'static {
    /// Lanes per value.
    const N: usize;
    /// `f32` lanes.
    type F: Bits<Int = Self::I, Mask = Self::M>;
    /// `f64` lanes.
    type D: Real<Elem = f64, Mask = Self::MD>;
    /// `i32` lanes.
    type I: Int<Mask = Self::M>;
    /// A mask over `f32` and `i32` lanes.
    type M: Mask;
    /// A mask over `f64` lanes.
    type MD: Mask;
    /// 64-bit words for the random streams.
    type W: rng::Word<F = Self::F>;

    fn widen(x: Self::F) -> Self::D;
    /// Rounds to nearest f32, lane by lane.
    fn narrow(x: Self::D) -> Self::F;
    fn mask_to_d(m: Self::M) -> Self::MD;
    fn mask_to_f(m: Self::MD) -> Self::M;
    /// Word `k` of each lane's record `row(l)`, for every `k` ([`rows`]).
    fn rows<'a>(row: impl Fn(usize) -> &'a Row) -> [Self::F; 8];
}

/// Eight 32-bit words, aligned for one load: a record that lanes gather whole ([`rows`]).
/// Integer words are kept as their bits (`f32::from_bits`).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
#[repr(C, align(32))]
pub struct Row(pub [f32; 8]);

impl Row {
    /// Word `k` set to the bits of `x`.
    pub fn set_int(&mut self, k: usize, x: i32) {
        self.0[k] = f32::from_bits(x as u32);
    }
}

/// One lane: plain scalars.
#[derive(Clone, Copy, Debug, Default)]
pub struct W1;

/// Eight lanes.
#[derive(Clone, Copy, Debug, Default)]
pub struct W8;

impl Lanes for W1 {
    const N: usize = 1;
    type F = f32;
    type D = f64;
    type I = i32;
    type M = bool;
    type MD = bool;
    type W = u64;

    #[inline(always)]
    fn widen(x: f32) -> f64 {
        x as f64
    }

    #[inline(always)]
    fn narrow(x: f64) -> f32 {
        x as f32
    }

    #[inline(always)]
    fn mask_to_d(m: bool) -> bool {
        m
    }

    #[inline(always)]
    fn mask_to_f(m: bool) -> bool {
        m
    }

    #[inline(always)]
    fn rows<'a>(row: impl Fn(usize) -> &'a Row) -> [f32; 8] {
        row(0).0
    }
}

impl Lanes for W8 {
    const N: usize = 8;
    type F = f32x8;
    type D = F64x8;
    type I = i32x8;
    type M = f32x8;
    type MD = F64x8;
    type W = rng::Word8;

    #[inline(always)]
    fn widen(x: f32x8) -> F64x8 {
        F64x8::widen(x)
    }

    #[inline(always)]
    fn narrow(x: F64x8) -> f32x8 {
        x.narrow()
    }

    #[inline(always)]
    fn mask_to_d(m: f32x8) -> F64x8 {
        F64x8::mask_from_bits(m.to_bitmask())
    }

    #[inline(always)]
    fn mask_to_f(m: F64x8) -> f32x8 {
        <f32x8 as Mask>::from_bitmask(m.to_bitmask())
    }

    /// Eight loads and an 8 × 8 transpose, where gathering the words one lane at a time
    /// would take 64 loads and inserts.
    #[inline(always)]
    fn rows<'a>(row: impl Fn(usize) -> &'a Row) -> [f32x8; 8] {
        f32x8::transpose(std::array::from_fn(|l| f32x8::new(row(l).0)))
    }
}

/// `f32` lanes of width `L`.
pub type F<L> = <L as Lanes>::F;
/// `f64` lanes of width `L`.
pub type D<L> = <L as Lanes>::D;
/// `i32` lanes of width `L`.
pub type I<L> = <L as Lanes>::I;
/// The mask of width `L`.
pub type M<L> = <L as Lanes>::M;
/// Three `f32` lanes.
pub type V<L> = V3<<L as Lanes>::F>;
/// Three `f64` lanes.
pub type VD<L> = V3<<L as Lanes>::D>;

/// `v` with every component widened to f64.
#[inline(always)]
pub fn widen3<L: Lanes>(v: V<L>) -> VD<L> {
    V3::new(L::widen(v.x), L::widen(v.y), L::widen(v.z))
}

/// `v` with every component rounded to f32.
#[inline(always)]
pub fn narrow3<L: Lanes>(v: VD<L>) -> V<L> {
    V3::new(L::narrow(v.x), L::narrow(v.y), L::narrow(v.z))
}

/// `f32` lanes gathered lane by lane: lane `l` is `f(l)`.
#[inline(always)]
pub fn lanes<L: Lanes>(f: impl FnMut(usize) -> f32) -> F<L> {
    F::<L>::from_fn(f)
}

/// Each lane's record `row(l)`, as its eight words in lanes: word `k` of every lane in
/// element `k`.
#[inline(always)]
pub fn rows<'a, L: Lanes>(row: impl Fn(usize) -> &'a Row) -> [F<L>; 8] {
    L::rows(row)
}

/// `f64` lanes gathered lane by lane.
#[inline(always)]
pub fn lanes64<L: Lanes>(f: impl FnMut(usize) -> f64) -> D<L> {
    D::<L>::from_fn(f)
}

/// `i32` lanes gathered lane by lane.
#[inline(always)]
pub fn ints<L: Lanes>(f: impl FnMut(usize) -> i32) -> I<L> {
    I::<L>::from_fn(f)
}
