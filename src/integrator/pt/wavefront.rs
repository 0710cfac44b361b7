//! The wavefront path tracer: all paths of a tile advance together, eight at a time. A
//! wave's paths live in packets ([`Packets`]) aligned with its rays. The wave's rays are
//! intersected; packets whose rays all hit something are shaded ([`vertex`]) where they
//! are, and the hits of the others are gathered into full packets and shaded after (in
//! open scenes a third of the packets lose lanes to the background). Surviving paths are
//! appended, with their continuation rays, to the next wave's packets, so that packets
//! stay full. A wave's next-event shadow rays are one batch for the tracer.

use std::cell::RefCell;

use neumann_kernels::wide::{f32x8, i32x8};
use neumann_kernels::{Hit8, LANES, Ray8, RayBatch};

use super::{Ctx, Path, PtConfig, escaped, start, vertex};
use crate::integrator::wave::{Packets, packed_struct};
use crate::integrator::{RayCounts, TileJob, TileSamples};
use crate::lanes::{Int, Mask, V, W8};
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

/// The hits of a packet's rays (`prim` -1 for none), as packets are gathered.
#[derive(Clone, Copy, Debug, Default)]
struct Found {
    prim: i32x8,
    t: f32x8,
}

packed_struct!(Found { prim, t });

impl From<Hit8> for Found {
    fn from(h: Hit8) -> Found {
        Found {
            prim: h.prim,
            t: h.t,
        }
    }
}

/// Where a wave's shading goes: the next wave's paths and rays, and the shadow rays with
/// the contributions waiting for them.
#[derive(Default)]
struct Next {
    paths: Packets<Path<W8>>,
    rays: RayBatch,
    shadow: RayBatch,
    pending: Packets<Pending>,
}

/// A wave's hits from packets that did not all hit, gathered into full packets.
#[derive(Default)]
struct Gathered {
    paths: Packets<Path<W8>>,
    rays: RayBatch,
    hits: Packets<Found>,
}

/// The buffers of one tile's waves, kept by each worker thread from tile to tile.
#[derive(Default)]
struct Scratch {
    paths: Packets<Path<W8>>,
    rays: RayBatch,
    hits: Vec<Hit8>,
    next: Next,
    gathered: Gathered,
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
        if !sc.next.shadow.is_empty() {
            resolve(job, sc, &mut counts, &mut out.values);
        }
        std::mem::swap(&mut sc.paths, &mut sc.next.paths);
        std::mem::swap(&mut sc.rays, &mut sc.next.rays);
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
/// estimates to the shadow batch, surviving paths to the next wave. A packet whose eight
/// rays all hit something is shaded where it is; the others take the background where
/// they missed and hand their hits on to packets gathered full, shaded after.
fn wave(ctx: Ctx, job: &TileJob, sc: &mut Scratch, out: &mut TileSamples) {
    let packets = sc.rays.num_packets();
    sc.hits.resize(packets, Hit8::none(&Ray8::EMPTY));
    job.tracer.intersect(&sc.rays, &mut sc.hits);
    sc.next.clear();
    sc.gathered.clear();
    let (next, gather) = (&mut sc.next, &mut sc.gathered);
    for k in 0..packets {
        let packet = &sc.rays.packets()[k];
        let (p, hit) = (&mut sc.paths.packets_mut()[k], sc.hits[k]);
        let found = packet.active & !hit.prim.lt(i32x8::splat(0));
        let found_bits = found.bitmask();
        if found_bits == 0xff {
            next.shade(ctx, p, (packet, &hit.into()), &mut out.values);
            continue;
        }
        let missed = packet.active_bits() & !found_bits;
        if missed != 0 {
            let add = escaped::<W8>(ctx.scene, p);
            add_to_samples(&mut out.values, (&p.slot, &add), missed);
        }
        gather.paths.push_lanes(p, found_bits);
        gather.rays.push_lanes(packet, found_bits);
        gather.hits.push_lanes(&hit.into(), found_bits);
    }
    for k in 0..gather.rays.num_packets() {
        let packet = &gather.rays.packets()[k];
        let p = &mut gather.paths.packets_mut()[k];
        next.shade(ctx, p, (packet, &gather.hits.packets()[k]), &mut out.values);
    }
}

impl Gathered {
    fn clear(&mut self) {
        self.paths.clear();
        self.rays.clear();
        self.hits.clear();
    }
}

impl Next {
    fn clear(&mut self) {
        self.paths.clear();
        self.rays.clear();
        self.shadow.clear();
        self.pending.clear();
    }

    /// Shades path packet `p`, whose rays `packet` found `hit`, in the packet's active
    /// lanes; radiance found now goes to the samples' `values`. Out of line: the two call
    /// sites then share one copy of the shading code, which measured faster than two.
    #[inline(never)]
    fn shade(
        &mut self,
        ctx: Ctx,
        p: &mut Path<W8>,
        (packet, hit): (&Ray8, &Found),
        values: &mut [glam::Vec3],
    ) {
        let rays = Rays::of(packet);
        let v = vertex::<W8>(ctx, p, &rays, (hit.prim, hit.t), packet.active);
        add_to_samples(values, (&p.slot, &v.add), v.adds.bitmask());
        let nee = v.nee.bitmask();
        self.shadow.push_lanes(&v.shadow.packet(), nee);
        self.pending.push_lanes(
            &Pending {
                slot: p.slot,
                value: v.nee_value,
            },
            nee,
        );
        let alive = v.alive.bitmask();
        self.rays.push_lanes(&v.next.packet(), alive);
        self.paths.push_lanes(p, alive);
    }
}

/// Traces the wave's shadow rays and adds the unblocked contributions, in order.
fn resolve(job: &TileJob, sc: &mut Scratch, counts: &mut RayCounts, values: &mut [glam::Vec3]) {
    counts.add_shadow_batch(sc.next.shadow.len());
    sc.blocked.clear();
    sc.blocked.resize(sc.next.shadow.num_packets(), 0);
    job.tracer.occluded(&sc.next.shadow, &mut sc.blocked);
    let n = sc.next.pending.len();
    for (k, (p, &blocked)) in sc
        .next
        .pending
        .packets()
        .iter()
        .zip(&sc.blocked)
        .enumerate()
    {
        let lanes = (n - k * LANES).min(LANES);
        let open = !(blocked as u32) & ((1 << lanes) - 1);
        add_to_samples(values, (&p.slot, &p.value), open);
    }
}

/// Adds lane `l` of `value` to sample `slot[l]`, for the lanes set in `bits`.
#[inline(always)]
fn add_to_samples(values: &mut [glam::Vec3], (slot, value): (&i32x8, &V<W8>), mut bits: u32) {
    while bits != 0 {
        let l = bits.trailing_zeros() as usize;
        bits &= bits - 1;
        values[slot.as_array()[l] as usize] += glam::Vec3::from_array(value.lane(l));
    }
}
