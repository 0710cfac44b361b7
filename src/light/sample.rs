//! Choosing and sampling sphere lights in lanes, and the density of a sample: in f64
//! throughout, since from a point a hair outside a large light (smallpt's radius-600 light
//! seen from the ceiling 0.015 beside it) the same construction in f32 would put the point
//! far off the sampled direction (`tests/sampling.rs` holds that case; a radius-1e-3 light
//! 100 away is accurate either way). The divisions and square roots of a sample form one
//! dependent chain, so the construction keeps it short: squared distances where they do,
//! and the direction taken from the sampled cone angle rather than by normalising the
//! point's offset.

use std::f64::consts::{PI, TAU};

use glam::DVec3;

use super::{Cut, Lights, SELECT_UNITS, SphereLight};
use crate::lanes::{
    D, F, I, Int, Lanes, M, Mask, Real, V, V3, VD, lanes, lanes64, math, narrow3, widen3,
};
use crate::offset::{PointErrs, bound};
use crate::sampler::{Draws, Slot};
use crate::warp::one_minus_cos_cone;

/// A sampled point on each lane's light.
#[derive(Clone, Copy, Debug)]
pub struct LightPoint<L: Lanes> {
    /// The point on the light and the light's outward normal there.
    pub point: V<L>,
    pub normal: V<L>,
    /// Unit direction from the shading point to `point`.
    pub wi: V<L>,
    /// Density per steradian at the shading point, light selection included.
    pub pdf: F<L>,
    pub emission: V<L>,
    /// Lanes that have a sample: the shading point is not on the light, and the sample
    /// did not degenerate.
    pub ok: M<L>,
}

/// One field of each lane's light: broadcast when all lanes share one light (always, with
/// one light in the scene), else gathered lane by lane.
#[inline(always)]
fn field64<L: Lanes>(lights: &Lights, j: I<L>, f: impl Fn(&SphereLight) -> f64) -> D<L> {
    let j0 = j.lane(0);
    if (1..L::N).all(|l| j.lane(l) == j0) {
        return D::<L>::splat(f(lights.get(j0 as usize)));
    }
    lanes64::<L>(|l| f(lights.get(j.lane(l) as usize)))
}

#[inline(always)]
fn field32<L: Lanes>(lights: &Lights, j: I<L>, f: impl Fn(&SphereLight) -> f32) -> F<L> {
    let j0 = j.lane(0);
    if (1..L::N).all(|l| j.lane(l) == j0) {
        return F::<L>::splat(f(lights.get(j0 as usize)));
    }
    lanes::<L>(|l| f(lights.get(j.lane(l) as usize)))
}

/// One field of each lane's light's `k`-th cut, 0 for lights with fewer cuts.
#[inline(always)]
fn cut_field<L: Lanes>(lights: &Lights, j: I<L>, k: usize, g: impl Fn(&Cut) -> f64) -> D<L> {
    field64::<L>(lights, j, |l| l.cuts.get(k).map_or(0.0, &g))
}

#[inline(always)]
fn cut_vec<L: Lanes>(lights: &Lights, j: I<L>, k: usize, g: impl Fn(&Cut) -> DVec3) -> VD<L> {
    V3::new(
        cut_field::<L>(lights, j, k, |c| g(c).x),
        cut_field::<L>(lights, j, k, |c| g(c).y),
        cut_field::<L>(lights, j, k, |c| g(c).z),
    )
}

/// Each lane's light's centre.
#[inline(always)]
fn centre<L: Lanes>(lights: &Lights, j: I<L>) -> VD<L> {
    V3::new(
        field64::<L>(lights, j, |l| l.centre.x),
        field64::<L>(lights, j, |l| l.centre.y),
        field64::<L>(lights, j, |l| l.centre.z),
    )
}

/// Each lane's light's emitted radiance.
#[inline(always)]
pub(crate) fn emission<L: Lanes>(lights: &Lights, j: I<L>) -> V<L> {
    V3::new(
        field32::<L>(lights, j, |l| l.emission.x),
        field32::<L>(lights, j, |l| l.emission.y),
        field32::<L>(lights, j, |l| l.emission.z),
    )
}

impl Lights {
    /// The offset bounds of points `y` on each lane's light `j` (for ending shadow rays
    /// before them).
    #[inline(always)]
    pub fn point_errs<L: Lanes>(&self, j: I<L>, y: V<L>) -> F<L> {
        bound::<L>(&PointErrs::gather(|l| &self.get(j.lane(l) as usize).err), y)
    }

    /// Density with which a light subpath starts at a point of each lane's light `j` in a
    /// direction at `cos` to the normal on the emitting face, per unit area and steradian,
    /// selection included: `cos` over π for a light that emits subpaths from its outer face
    /// only, over 2π for both faces.
    #[inline(always)]
    pub fn emission_pdf<L: Lanes>(&self, j: I<L>, cos: F<L>) -> F<L> {
        let area_pdf = field32::<L>(self, j, |l| l.area_pdf);
        let solid = field32::<L>(self, j, |l| {
            if l.outward_only {
                std::f32::consts::PI
            } else {
                std::f32::consts::TAU
            }
        });
        area_pdf * cos / solid
    }

    /// A light for each lane of `m`, chosen with the number of the vertex's light-choice
    /// slot ([`Lights::choose`]). With one light the number is not read, so it is not
    /// made either ([`Draws::skip1`]).
    #[inline(always)]
    pub fn pick<L: Lanes>(&self, draws: &mut Draws<L>, m: M<L>) -> I<L> {
        if self.list.len() == 1 {
            draws.skip1(m);
            return I::<L>::splat(0);
        }
        self.choose::<L>(draws.get1(Slot::LightChoice, m))
    }

    /// A light for each lane, with probability `pmf`, exactly for `u` a multiple of 2⁻²⁴ in
    /// [0, 1) (as the random streams draw).
    #[inline(always)]
    pub fn choose<L: Lanes>(&self, u: F<L>) -> I<L> {
        if self.list.len() == 1 {
            return I::<L>::splat(0);
        }
        I::<L>::from_fn(|l| {
            let k = (u.lane(l) * SELECT_UNITS as f32) as u32;
            let j = self.cdf.partition_point(|&c| c <= k);
            j.min(self.list.len() - 1) as i32
        })
    }

    /// The cap through which each lane's `x` sees its light `j`, if it is in front of a
    /// [`Cut`] and far enough from it (the cut of smallest cap): its axis and its height
    /// over the radius, height 0 where `x` sees the light through no cut. Points within
    /// rounding of a plane (on it, as its own surface points are) see through no cut.
    #[inline(always)]
    pub fn cap_seen_from<L: Lanes>(&self, j: I<L>, x: VD<L>) -> (VD<L>, D<L>) {
        let zero = D::<L>::zero();
        let (mut axis, mut height) = (V3::new(zero, zero, zero), zero);
        let scale = x.abs().max_element();
        for k in 0..self.max_cuts {
            let f = |g: fn(&Cut) -> f64| cut_field::<L>(self, j, k, g);
            let a = cut_vec::<L>(self, j, k, |c| c.axis);
            let (offset, h) = (f(|c| c.offset), f(|c| c.height));
            let front = (a.dot(x) - offset).gt(D::<L>::splat(1e-5) * (scale + offset.abs()));
            let rim = cut_vec::<L>(self, j, k, |c| c.rim_centre);
            let far = (x - rim).length_squared().ge(f(|c| c.reach2));
            let take = front & far & h.gt(zero) & height.eq(zero);
            axis = V3::select(take, a, axis);
            height = D::<L>::select(take, h, height);
        }
        (axis, height)
    }

    /// Samples light `j` of each lane as seen from `x`: uniformly in the cone the sphere
    /// subtends from outside it (pbrt's construction, the point built from the sampled cone
    /// angle), uniformly over the cap's area from in front of a cut, uniformly over its
    /// area from inside. A point never samples the light it lies on.
    #[inline(always)]
    pub fn sample<L: Lanes>(&self, j: I<L>, x: V<L>, u: [F<L>; 2]) -> LightPoint<L> {
        let c = centre::<L>(self, j);
        let r = field64::<L>(self, j, |l| l.radius);
        let inv_r = field64::<L>(self, j, |l| l.inv_radius);
        let x64 = widen3::<L>(x);
        let to_c = c - x64;
        let dc2 = to_c.length_squared();
        let dc = dc2.sqrt();
        let on_surface = ((dc - r) * inv_r).abs().lt(D::<L>::splat(1e-5));
        let u0 = L::widen(u[0]);
        let (sp, cp) = math::sin_cos(F::<L>::splat(std::f32::consts::TAU) * u[1]);
        let (sp, cp) = (L::widen(sp), L::widen(cp));
        let outside = dc.gt(r);
        let (axis, h) = self.cap_seen_from::<L>(j, x64);
        let capped = outside & h.gt(D::<L>::zero());
        let coned = outside & !capped;
        let mut s = Cone::<L>::default();
        if coned.any() {
            s = cone::<L>(ConeIn {
                x: x64,
                c,
                r,
                inv_r,
                to_c,
                dc,
                dc2,
                u0,
                sp,
                cp,
            });
        }
        if capped.any() {
            let a = cap::<L>(CapIn {
                c,
                r,
                x: x64,
                axis,
                h,
                u0,
                sp,
                cp,
            });
            s = Cone::select(capped, a, s);
        }
        let inside = !outside;
        if inside.any() {
            s = Cone::select(inside, area::<L>(c, r, x64, u0, sp, cp), s);
        }
        let ok = s.ok
            & !on_surface
            & s.wi.is_finite()
            & s.pdf_w.is_finite()
            & s.pdf_w.gt(D::<L>::zero());
        let pmf = L::widen(field32::<L>(self, j, |l| l.pmf));
        LightPoint {
            point: narrow3::<L>(s.point),
            normal: narrow3::<L>(s.normal),
            wi: narrow3::<L>(s.wi),
            pdf: L::narrow(s.pdf_w * pmf),
            emission: emission::<L>(self, j),
            ok: L::mask_to_f(ok),
        }
    }

    /// Density per steradian (selection included) with which sampling light `j` from `x`
    /// produces the point `y` on it: the value [`Lights::sample`] reports for it.
    #[inline(always)]
    pub fn pdf<L: Lanes>(&self, j: I<L>, x: V<L>, y: V<L>) -> F<L> {
        let c = centre::<L>(self, j);
        let r = field64::<L>(self, j, |l| l.radius);
        let x64 = widen3::<L>(x);
        let dc2 = (c - x64).length_squared();
        let dc = dc2.sqrt();
        let zero = D::<L>::zero();
        let on_surface = ((dc - r).abs() / r).lt(D::<L>::splat(1e-5));
        let outside = dc.gt(r);
        let (_, h) = self.cap_seen_from::<L>(j, x64);
        let capped = outside & h.gt(zero);
        let coned = outside & !capped;
        let mut pdf_w = zero;
        if coned.any() {
            let cone = D::<L>::one() / (D::<L>::splat(TAU) * one_minus_cos_cone(r * r, dc2));
            pdf_w = D::<L>::select(coned, cone, pdf_w);
        }
        // Per unit area of the sphere, `area` of it sampled uniformly: per steradian.
        let per_area = |area: D<L>| {
            let y64 = widen3::<L>(y);
            let n = (y64 - c) / r;
            let d = y64 - x64;
            let dist2 = d.length_squared();
            let cos_l = n.dot(d).abs() / dist2.sqrt();
            let pdf = dist2 / (cos_l * area);
            D::<L>::select(cos_l.gt(zero), pdf, zero)
        };
        if capped.any() {
            let cap = per_area(D::<L>::splat(TAU) * r * r * h);
            pdf_w = D::<L>::select(capped, cap, pdf_w);
        }
        let inside = !outside;
        if inside.any() {
            let area = per_area(D::<L>::splat(4.0 * PI) * r * r);
            pdf_w = D::<L>::select(inside, area, pdf_w);
        }
        let pdf_w = D::<L>::select(on_surface, zero, pdf_w);
        L::narrow(pdf_w * L::widen(field32::<L>(self, j, |l| l.pmf)))
    }
}

/// A sample before it is narrowed to f32.
#[derive(Clone, Copy, Debug, Default)]
struct Cone<L: Lanes> {
    point: VD<L>,
    normal: VD<L>,
    wi: VD<L>,
    pdf_w: D<L>,
    ok: L::MD,
}

impl<L: Lanes> Cone<L> {
    /// `a` where `m`, else `b`.
    #[inline(always)]
    fn select(m: L::MD, a: Self, b: Self) -> Self {
        Cone {
            point: V3::select(m, a.point, b.point),
            normal: V3::select(m, a.normal, b.normal),
            wi: V3::select(m, a.wi, b.wi),
            pdf_w: D::<L>::select(m, a.pdf_w, b.pdf_w),
            ok: (m & a.ok) | (!m & b.ok),
        }
    }
}

/// What the cone construction reads.
struct ConeIn<L: Lanes> {
    x: VD<L>,
    c: VD<L>,
    r: D<L>,
    inv_r: D<L>,
    to_c: VD<L>,
    dc: D<L>,
    dc2: D<L>,
    u0: D<L>,
    sp: D<L>,
    cp: D<L>,
}

/// Uniform in the cone: `1 - cos θ` uniform in [0, 1 - cos θmax]; the point is where the
/// sampled direction first meets the sphere, at distance `dc cos θ - √(r² - dc² sin² θ)`.
/// In f64 that difference stays below the f32 point's rounding even a hair outside a large
/// light, and it is one square root after the angle where building the point from its
/// angle at the centre (pbrt-v4's form, for f32) takes two.
#[inline(always)]
fn cone<L: Lanes>(k: ConeIn<L>) -> Cone<L> {
    let (one, zero) = (D::<L>::one(), D::<L>::zero());
    let w = k.to_c * (one / k.dc);
    let (t, b) = w.any_orthonormal_pair();
    let r2 = k.r * k.r;
    let omc = one_minus_cos_cone(r2, k.dc2);
    let one_minus_cos = k.u0 * omc;
    let cos_t = one - one_minus_cos;
    let sin2_t = (one_minus_cos * (D::<L>::splat(2.0) - one_minus_cos)).max(zero);
    let wi = w * cos_t + (t * k.cp + b * k.sp) * sin2_t.sqrt();
    let dist = k.dc * cos_t - (r2 - k.dc2 * sin2_t).max(zero).sqrt();
    let point = k.x + wi * dist;
    Cone {
        point,
        normal: (point - k.c) * k.inv_r,
        wi,
        pdf_w: one / (D::<L>::splat(TAU) * omc),
        ok: L::MD::from_bool(true),
    }
}

/// What the cap construction reads: the sphere, the shading point, the cap's axis and
/// height over the radius, and the numbers.
struct CapIn<L: Lanes> {
    c: VD<L>,
    r: D<L>,
    x: VD<L>,
    axis: VD<L>,
    h: D<L>,
    u0: D<L>,
    sp: D<L>,
    cp: D<L>,
}

/// Uniform over the cap's area ([`cap_normal`]), from a point in front of its cut. Points
/// of the cap facing away from `x` are hidden by the sphere itself: no sample.
#[inline(always)]
fn cap<L: Lanes>(k: CapIn<L>) -> Cone<L> {
    let (one, zero) = (D::<L>::one(), D::<L>::zero());
    let n = cap_normal::<L>(k.axis, k.h, k.u0, [k.sp, k.cp]);
    let p = k.c + n * k.r;
    let d = p - k.x;
    let dist2 = d.length_squared();
    let wi = d * (one / dist2.sqrt());
    let cos_l = -n.dot(wi);
    Cone {
        point: p,
        normal: n,
        wi,
        pdf_w: dist2 / (cos_l * D::<L>::splat(TAU) * k.r * k.r * k.h),
        ok: cos_l.gt(zero),
    }
}

/// The normal at a point uniform over the area of the cap of height `h` (over the radius)
/// around `axis`, from a number `u0` and the sine and cosine of an angle: the cosine to the
/// axis is uniform in [1 - h, 1] (Archimedes: a sphere's area is uniform in height).
#[inline(always)]
pub(crate) fn cap_normal<L: Lanes>(axis: VD<L>, h: D<L>, u0: D<L>, [sp, cp]: [D<L>; 2]) -> VD<L> {
    let one_minus_z = u0 * h;
    let s = (one_minus_z * (D::<L>::splat(2.0) - one_minus_z))
        .max(D::<L>::zero())
        .sqrt();
    let (t, b) = axis.any_orthonormal_pair();
    axis * (D::<L>::one() - one_minus_z) + (t * cp + b * sp) * s
}

/// Uniform over the sphere's area, from a point inside it.
#[inline(always)]
fn area<L: Lanes>(c: VD<L>, r: D<L>, x: VD<L>, u0: D<L>, sp: D<L>, cp: D<L>) -> Cone<L> {
    let (one, zero) = (D::<L>::one(), D::<L>::zero());
    let z = one - D::<L>::splat(2.0) * u0;
    let s = (one - z * z).max(zero).sqrt();
    let n = V3::new(s * cp, s * sp, z);
    let p = c + n * r;
    let d = p - x;
    let dist2 = d.length_squared();
    let inv_dist = one / dist2.sqrt();
    let cos_l = n.dot(d).abs() * inv_dist;
    Cone {
        point: p,
        normal: n,
        wi: d * inv_dist,
        pdf_w: dist2 / (cos_l * D::<L>::splat(4.0 * PI) * r * r),
        ok: cos_l.gt(zero),
    }
}
