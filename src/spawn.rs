//! Rays leaving surfaces, in lanes: a secondary ray starts off its surface by the point's
//! error bound (to the side it leaves toward), and a shadow ray ends exactly the target's
//! bound before the target, never at a fraction of its length.

use neumann_kernels::{Ray, Ray8};

use crate::lanes::{F, Lanes, M, Real, V, V3, W1, W8};

/// A ray in each lane: origin, unit direction, and the end of its interval `(0, tmax)`.
#[derive(Clone, Copy, Debug, Default)]
pub struct Rays<L: Lanes> {
    pub o: V<L>,
    pub d: V<L>,
    pub tmax: F<L>,
}

impl Rays<W1> {
    #[inline(always)]
    pub fn ray(&self) -> Ray {
        Ray::new(self.o.into(), self.d.into(), 0.0, self.tmax)
    }
}

impl Rays<W8> {
    /// The rays as a packet (no lane active: [`neumann_kernels::RayBatch::push_lanes`]
    /// sets the lanes it keeps).
    #[inline(always)]
    pub fn packet(&self) -> Ray8 {
        let v = |v: V<W8>| [v.x, v.y, v.z];
        Ray8::unmasked(v(self.o), v(self.d), wide::f32x8::ZERO, self.tmax)
    }

    /// The rays of a packet.
    #[inline(always)]
    pub fn of(p: &Ray8) -> Rays<W8> {
        Rays {
            o: V3::new(p.ox, p.oy, p.oz),
            d: V3::new(p.dx, p.dy, p.dz),
            tmax: p.tmax,
        }
    }
}

/// `x` pushed off its surface (normal `n`, bound `err`) to the side of direction `w`.
#[inline(always)]
pub fn offset<L: Lanes>(x: V<L>, n: V<L>, err: F<L>, w: V<L>) -> V<L> {
    let side = F::<L>::select(w.dot(n).ge(F::<L>::zero()), err, -err);
    x + n * side
}

/// Rays leaving surface points `x` (normal `n`, bound `err`) in unit directions `dir`.
#[inline(always)]
pub fn spawn<L: Lanes>(x: V<L>, n: V<L>, err: F<L>, dir: V<L>) -> Rays<L> {
    Rays {
        o: offset::<L>(x, n, err, dir),
        d: dir,
        tmax: F::<L>::splat(f32::INFINITY),
    }
}

/// Shadow rays from surface points `x` to points `y` whose own bound is `err_y`: they end
/// `err_y` before `y`. Lanes where the two points are closer than their bounds are clear
/// in the mask.
#[inline(always)]
pub fn shadow_rays<L: Lanes>(x: V<L>, n: V<L>, err: F<L>, y: V<L>, err_y: F<L>) -> (Rays<L>, M<L>) {
    let o = offset::<L>(x, n, err, y - x);
    let d = y - o;
    let dist = d.length();
    let tmax = dist - err_y;
    (
        Rays {
            o,
            d: d / dist,
            tmax,
        },
        tmax.gt(F::<L>::zero()),
    )
}

/// Shadow rays between surface points `x` and `y`, each pushed off its own surface toward
/// the other by its bound.
#[inline(always)]
pub fn join_rays<L: Lanes>(
    (x, nx, ex): (V<L>, V<L>, F<L>),
    (y, ny, ey): (V<L>, V<L>, F<L>),
) -> (Rays<L>, M<L>) {
    let d = y - x;
    let toward_x = F::<L>::select(d.dot(ny).le(F::<L>::zero()), ey, -ey);
    let y_off = y + ny * toward_x;
    shadow_rays::<L>(x, nx, ex, y_off, F::<L>::zero())
}
