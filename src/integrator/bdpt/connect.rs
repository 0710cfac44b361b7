//! Every strategy (s, t), in lanes: what each adds to its sample (or to the pixel it
//! splats onto), its MIS weight, and the shadow ray it needs.

use super::Ctx;
use super::camera_subpath::CameraVertex;
use super::light_subpath::LightStart;
use super::vertex::SubpathVertex;
use crate::bsdf::Bsdf;
use crate::camera::Raster;
use crate::integrator::mis::{self, EmitterHit, End, NextEvent};
use crate::lanes::{F, I, Int, Lanes, M, Real, V, lanes};
use crate::spawn::{Rays, join_rays, shadow_rays};

/// A contribution waiting for its shadow ray: in the lanes of `ok`, `value` (MIS weight
/// `weight` included) is added if `ray` is unblocked; splats land around `raster`.
#[derive(Clone, Copy, Debug, Default)]
pub struct Contribution<L: Lanes> {
    pub ray: Rays<L>,
    pub value: V<L>,
    pub weight: F<L>,
    pub raster: Raster<L>,
    pub ok: M<L>,
}

/// Index of strategy (s, t) among all strategies of paths of at most `L` segments, ordered
/// by path length `s + t - 1` and then by `s`: (0,2), (1,1), (0,3), (1,2), (2,1), …
#[inline(always)]
pub fn strategy<L: Lanes>(s: I<L>, t: I<L>) -> I<L> {
    let one = I::<L>::splat(1);
    let len = s + t - one;
    (((len - one) * (len + I::<L>::splat(2))) >> 1) + s
}

/// Strategy (0, t): the camera subpath's vertex lies on an emitter. The weighted and the
/// unweighted contribution, in the lanes of `m`.
#[inline(always)]
pub fn emitter<L: Lanes>(ctx: Ctx, v: &CameraVertex<L>, m: M<L>) -> (V<L>, V<L>) {
    let lights = ctx.scene.lights();
    let j = I::<L>::select(m, v.light, I::<L>::splat(0));
    let le = crate::light::emission::<L>(lights, j);
    let direct = v.end.depth.eq(I::<L>::splat(1));
    let nee = lights.pdf::<L>(j, v.prev_x, v.end.x);
    let nee = F::<L>::select(direct | v.prev_light.eq(j), F::<L>::zero(), nee);
    let hit = EmitterHit {
        direct,
        area_pdf: lanes::<L>(|l| lights.get(j.lane(l) as usize).area_pdf),
        nee_pdf_w: nee,
        cos_light: v.cos_in,
        dist2: v.dist2,
        emission_pdf_w: lights.emission_pdf::<L>(j, v.cos_in),
    };
    let w = mis::weight_emitter_hit(ctx.cfg.mis, &v.end.mis, &hit);
    let raw = v.end.beta.mul_v(le);
    (raw * w, raw)
}

/// Strategy (1, t): next-event estimation from the camera vertex, with the light and
/// numbers it drew, in the lanes of `m`.
#[inline(always)]
pub fn next_event<L: Lanes>(ctx: Ctx, z: &CameraVertex<L>, m: M<L>) -> Contribution<L> {
    let (lights, v) = (ctx.scene.lights(), &z.end);
    let j = z.nee_light;
    let m = m & !z.light.eq(j);
    let ls = lights.sample::<L>(j, v.x, z.nee_u);
    let e = z.bsdf.eval(v.to_prev, ls.wi, v.n, ctx.cfg.sampling);
    let cos_light = ls.normal.dot(ls.wi).abs();
    let cos_cam = ls.wi.dot(v.n).abs();
    let terms = NextEvent {
        nee_pdf_w: ls.pdf,
        bsdf: End {
            fwd: e.pdf,
            rev: e.rev_pdf,
            cos: cos_cam,
        },
        emission_pdf_w: lights.emission_pdf::<L>(j, cos_light),
        cos_light,
    };
    let w = mis::weight_nee(ctx.cfg.mis, &v.mis, &terms);
    let value = v.beta.mul_v(e.f).mul_v(ls.emission) * (cos_cam * w / ls.pdf);
    let err_y = lights.point_errs::<L>(j, ls.point);
    let (ray, reaches) = shadow_rays::<L>(v.x, v.n, v.err, ls.point, err_y);
    Contribution {
        ray,
        value,
        weight: w,
        raster: Raster::default(),
        ok: m & ls.ok & e.ok & value.max_element().gt(F::<L>::zero()) & reaches,
    }
}

/// Strategy (s, t), s, t >= 2: camera vertex `z` (with its BSDF) joined to light vertex
/// `y`, in the lanes of `m`.
#[inline(always)]
pub fn join<L: Lanes>(
    ctx: Ctx,
    (z, z_bsdf): (&SubpathVertex<L>, &Bsdf<L>),
    y: &SubpathVertex<L>,
    m: M<L>,
) -> Contribution<L> {
    let d = y.x - z.x;
    let dist2 = d.length_squared();
    let dir = d / dist2.sqrt();
    let y_bsdf = ctx.scene.bsdfs::<L>(y.material);
    let sampling = ctx.cfg.sampling;
    let ez = z_bsdf.eval(z.to_prev, dir, z.n, sampling);
    let ey = y_bsdf.eval(y.to_prev, -dir, y.n, sampling);
    let (cos_cam, cos_light) = (dir.dot(z.n).abs(), dir.dot(y.n).abs());
    let zend = End {
        fwd: ez.pdf,
        rev: ez.rev_pdf,
        cos: cos_cam,
    };
    let yend = End {
        fwd: ey.pdf,
        rev: ey.rev_pdf,
        cos: cos_light,
    };
    let w = mis::weight_connect(ctx.cfg.mis, (&z.mis, &zend), (&y.mis, &yend), dist2);
    let value = z.beta.mul_v(ez.f).mul_v(ey.f).mul_v(y.beta) * (cos_cam * cos_light / dist2 * w);
    let (ray, reaches) = join_rays::<L>((z.x, z.n, z.err), (y.x, y.n, y.err));
    Contribution {
        ray,
        value,
        weight: w,
        raster: Raster::default(),
        ok: m
            & dist2.gt(F::<L>::zero())
            & ez.ok
            & ey.ok
            & value.max_element().gt(F::<L>::zero())
            & reaches,
    }
}

/// Strategy (s, 1), s >= 2: light vertex `y` seen by the camera and splatted onto the
/// pixels around where it projects to, in the lanes of `m` (light tracing weighs every
/// splat 1).
#[inline(always)]
pub fn to_camera<L: Lanes>(ctx: Ctx, y: &SubpathVertex<L>, m: M<L>) -> Contribution<L> {
    let cam = ctx.scene.camera();
    let m = m & y.depth.lt(I::<L>::splat(ctx.cfg.max_depth as i32));
    let c = cam.see::<L>(y.x, y.n, y.err, ctx.filter.margin());
    let e = ctx
        .scene
        .bsdfs::<L>(y.material)
        .eval(y.to_prev, c.to_eye, y.n, ctx.cfg.sampling);
    let cos_y = c.to_eye.dot(y.n).abs();
    let w = if ctx.cfg.light_only {
        F::<L>::one()
    } else {
        let end = End {
            fwd: F::<L>::zero(),
            rev: e.rev_pdf,
            cos: cos_y,
        };
        mis::weight_to_camera(
            ctx.cfg.mis,
            &y.mis,
            cam.pdf_w::<L>(c.cos_cam),
            &end,
            c.dist2,
        )
    };
    let area = F::<L>::splat(cam.image_plane_area() as f32);
    let cos3 = c.cos_cam * c.cos_cam * c.cos_cam;
    let value = y.beta.mul_v(e.f) * (cos_y / (c.dist2 * area * cos3) * w);
    Contribution {
        ray: c.ray,
        value,
        weight: w,
        raster: c.raster,
        ok: m & c.ok & e.ok & value.max_element().gt(F::<L>::zero()),
    }
}

/// Strategy (1, 1): the light subpaths' start points seen by the camera.
#[inline(always)]
pub fn light_point<L: Lanes>(ctx: Ctx, s: &LightStart<L>) -> Contribution<L> {
    let cam = ctx.scene.camera();
    let c = cam.see::<L>(s.y0, s.n, s.err, ctx.filter.margin());
    let cos_y = c.to_eye.dot(s.n).abs();
    let w = if ctx.cfg.light_only {
        F::<L>::one()
    } else {
        let cam_pdf = cam.pdf_w::<L>(c.cos_cam);
        mis::weight_light_point_to_camera::<L>(ctx.cfg.mis, cam_pdf, cos_y, c.dist2, s.area_pdf)
    };
    let area = F::<L>::splat(cam.image_plane_area() as f32);
    let cos3 = c.cos_cam * c.cos_cam * c.cos_cam;
    let value = s.emission * (cos_y / (c.dist2 * area * cos3 * s.area_pdf) * w);
    Contribution {
        ray: c.ray,
        value,
        weight: w,
        raster: c.raster,
        ok: s.ok & c.ok & value.max_element().gt(F::<L>::zero()),
    }
}
