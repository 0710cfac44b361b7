//! The wavefront path tracer: all paths of a tile advance together, eight at a time. A
//! wave's paths live in packets ([`Packets`]) aligned with its rays; each packet is
//! intersected, shaded ([`vertex`]) and its surviving paths appended, with their
//! continuation rays, to the next wave's packets, so that packets stay full. A wave's
//! next-event shadow rays are one batch for the tracer.

use std::cell::RefCell;

use neumann_kernels::wide::i32x8;
use neumann_kernels::{Hit8, LANES, RayBatch};

use super::{Ctx, Path, PtConfig, start, vertex};
use crate::integrator::wave::{Packets, packed_struct};
use crate::integrator::{RayCounts, TileJob, TileSamples};
use crate::lanes::{Mask, V, W8};
use crate::spawn::Rays;

packed_struct!(Path<W8> {
    slot,
    draws,
    beta,
    depth,
    prev_pdf,
    prev_delta,
    prev_x,
    prev_light
});

/// Next-event contributions waiting for their shadow rays.
#[derive(Clone, Copy, Debug, Default)]
struct Pending {
    slot: i32x8,
    value: V<W8>,
}

packed_struct!(Pending { slot, value });

/// The buffers of one tile's waves, kept by each worker thread from tile to tile.
#[derive(Default)]
struct Scratch {
    paths: Packets<Path<W8>>,
    next_paths: Packets<Path<W8>>,
    rays: RayBatch,
    next_rays: RayBatch,
    hits: Vec<Hit8>,
    shadow: RayBatch,
    pending: Packets<Pending>,
    blocked: Vec<u8>,
}

thread_local! {
    static SCRATCH: RefCell<Scratch> = RefCell::new(Scratch::default());
}

/// Renders `job`'s samples into `out` (reset first). `None` if the render was stopped
/// (checked between waves).
pub fn render_tile(job: &TileJob, cfg: &PtConfig, out: &mut TileSamples) -> Option<()> {
    SCRATCH.with(|sc| trace(job, cfg, &mut sc.borrow_mut(), out))
}

fn trace(job: &TileJob, cfg: &PtConfig, sc: &mut Scratch, out: &mut TileSamples) -> Option<()> {
    out.reset(job.tile, job.first, job.n);
    let ctx = Ctx {
        scene: job.scene,
        cfg,
    };
    start_paths(job, sc);
    let mut counts = RayCounts {
        camera: sc.rays.len() as u64,
        ..RayCounts::default()
    };
    while !sc.rays.is_empty() {
        if job.stopped() {
            return None;
        }
        wave(ctx, job, sc, out);
        if !sc.shadow.is_empty() {
            resolve(job, sc, &mut counts, &mut out.values);
        }
        std::mem::swap(&mut sc.paths, &mut sc.next_paths);
        std::mem::swap(&mut sc.rays, &mut sc.next_rays);
        counts.bounce += sc.rays.len() as u64;
    }
    out.rays = counts;
    Some(())
}

/// The first wave: every sample's path and camera ray.
fn start_paths(job: &TileJob, sc: &mut Scratch) {
    sc.paths.clear();
    sc.rays.clear();
    for (keep, at) in job.sample_packets() {
        let (path, ray) = start::<W8>(job.scene, &job.sampling, at);
        sc.paths.push_lanes(&path, keep);
        sc.rays.push_lanes(&ray.packet(), keep);
    }
}

/// Intersects and shades one wave: radiance found now goes to the samples, next-event
/// estimates to the shadow batch, surviving paths to the next wave.
fn wave(ctx: Ctx, job: &TileJob, sc: &mut Scratch, out: &mut TileSamples) {
    let packets = sc.rays.num_packets();
    sc.hits
        .resize(packets, Hit8::none(&neumann_kernels::Ray8::EMPTY));
    job.tracer.intersect(&sc.rays, &mut sc.hits);
    sc.next_paths.clear();
    sc.next_rays.clear();
    sc.shadow.clear();
    sc.pending.clear();
    for k in 0..packets {
        let packet = &sc.rays.packets()[k];
        let live = packet.active;
        let p = &mut sc.paths.packets_mut()[k];
        let hit = sc.hits[k];
        let v = vertex::<W8>(ctx, p, &Rays::of(packet), (hit.prim, hit.t), live);
        let mut adds = v.adds.bitmask();
        while adds != 0 {
            let l = adds.trailing_zeros() as usize;
            adds &= adds - 1;
            let slot = p.slot.as_array()[l] as usize;
            out.values[slot] += glam::Vec3::from_array(v.add.lane(l));
        }
        let nee = v.nee.bitmask();
        sc.shadow.push_lanes(&v.shadow.packet(), nee);
        sc.pending.push_lanes(
            &Pending {
                slot: p.slot,
                value: v.nee_value,
            },
            nee,
        );
        let alive = v.alive.bitmask();
        sc.next_rays.push_lanes(&v.next.packet(), alive);
        sc.next_paths.push_lanes(p, alive);
    }
}

/// Traces the wave's shadow rays and adds the unblocked contributions, in order.
fn resolve(job: &TileJob, sc: &mut Scratch, counts: &mut RayCounts, values: &mut [glam::Vec3]) {
    counts.add_shadow_batch(sc.shadow.len());
    sc.blocked.clear();
    sc.blocked.resize(sc.shadow.num_packets(), 0);
    job.tracer.occluded(&sc.shadow, &mut sc.blocked);
    let n = sc.pending.len();
    for (k, (p, &blocked)) in sc.pending.packets().iter().zip(&sc.blocked).enumerate() {
        let lanes = (n - k * LANES).min(LANES);
        let mut open = !(blocked as u32) & ((1 << lanes) - 1);
        while open != 0 {
            let l = open.trailing_zeros() as usize;
            open &= open - 1;
            values[p.slot.as_array()[l] as usize] += glam::Vec3::from_array(p.value.lane(l));
        }
    }
}
