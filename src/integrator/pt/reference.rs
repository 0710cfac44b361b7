//! The reference path tracer: one path at a time, each ray traced as it is made.

use glam::Vec3;

use super::{Ctx, PtConfig, SampleAt, start, vertex};
use crate::integrator::{RayCounts, TileJob, TileSamples};
use crate::lanes::{V3, W1};

/// Renders `job`'s samples into `out` (reset first). `None` if the render was stopped.
pub fn render_tile(job: &TileJob, cfg: &PtConfig, out: &mut TileSamples) -> Option<()> {
    out.reset(job.tile, job.first, job.n);
    let ctx = Ctx {
        scene: job.scene,
        cfg,
    };
    let mut counts = RayCounts::default();
    for at in job.samples() {
        if at.slot % job.n == 0 && job.stopped() {
            return None;
        }
        out.values[at.slot as usize] = radiance(ctx, job, at, &mut counts);
    }
    out.rays = counts;
    Some(())
}

/// The radiance sample `at` carries to the camera.
fn radiance(ctx: Ctx, job: &TileJob, at: SampleAt, counts: &mut RayCounts) -> Vec3 {
    let (mut path, mut ray) = start::<W1>(ctx.scene, &job.sampling, |_| at);
    counts.camera += 1;
    let mut l = V3::zero();
    loop {
        let hit = job.tracer.intersect_one(&ray.ray());
        let prim = if hit.is_hit() { hit.prim as i32 } else { -1 };
        let v = vertex::<W1>(ctx, &mut path, &ray, (prim, hit.t), true);
        if v.adds {
            l += v.add;
        }
        if v.nee {
            counts.shadow += 1;
            if !job.tracer.occluded_one(&v.shadow.ray()) {
                l += v.nee_value;
            }
        }
        if !v.alive {
            return l.into();
        }
        ray = v.next;
        counts.bounce += 1;
    }
}
