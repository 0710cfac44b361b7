//! Rays and hits: one at a time (`Ray`, `Hit`) and eight at a time in structure-of-arrays
//! form (`Ray8`, `Hit8`, one lane per ray), plus `RayBatch`, a growable SoA ray list that
//! hands out full packets.
//!
//! # Boundary semantics
//! A ray `origin + t * dir` reports a hit at `t` only if `tmin < t < tmax`, both bounds
//! strict. Occlusion queries use the same open interval, so a shadow ray toward a light point
//! at distance `d` uses `tmax = d - e` with `e` the error bound of that point. `t` is measured
//! in units of `dir`, which need not be unit length. A ray whose origin, direction or bounds
//! hold NaN or infinity, or whose direction is zero, never hits anything and never panics.
//! `tmax = +inf` is allowed and means "unbounded"; a hit at infinity never counts.

use glam::Vec3;
use wide::{f32x8, i32x8, u32x8};

/// Number of rays in a packet.
pub const LANES: usize = 8;

/// Primitive id of "no hit" in [`Hit::prim`].
pub const NO_HIT: u32 = u32::MAX;

/// One ray with its valid parameter interval `(tmin, tmax)`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Ray {
    pub origin: Vec3,
    pub dir: Vec3,
    pub tmin: f32,
    pub tmax: f32,
}

impl Ray {
    #[inline]
    pub fn new(origin: Vec3, dir: Vec3, tmin: f32, tmax: f32) -> Self {
        Ray {
            origin,
            dir,
            tmin,
            tmax,
        }
    }

    /// The point at parameter `t`.
    #[inline]
    pub fn at(&self, t: f32) -> Vec3 {
        self.origin + self.dir * t
    }
}

/// The closest hit of a ray: its parameter and primitive id, or `prim == NO_HIT` (and
/// `t == tmax`) on a miss.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Hit {
    pub t: f32,
    pub prim: u32,
}

impl Hit {
    /// "Nothing hit yet" for a ray with upper bound `tmax`.
    #[inline]
    pub fn none(tmax: f32) -> Self {
        Hit {
            t: tmax,
            prim: NO_HIT,
        }
    }

    #[inline]
    pub fn is_hit(&self) -> bool {
        self.prim != NO_HIT
    }
}

/// Eight rays, one per lane. Lanes whose `active` mask is clear are ignored: they never
/// hit and are never reported as blocked.
#[derive(Clone, Copy, Debug)]
pub struct Ray8 {
    pub ox: f32x8,
    pub oy: f32x8,
    pub oz: f32x8,
    pub dx: f32x8,
    pub dy: f32x8,
    pub dz: f32x8,
    pub tmin: f32x8,
    pub tmax: f32x8,
    /// All bits set in a lane that holds a ray, clear in padding lanes.
    pub active: f32x8,
}

/// A lane mask with the first `n` lanes set.
#[inline]
pub fn first_lanes(n: usize) -> f32x8 {
    let mut m = [0.0f32; LANES];
    for v in m.iter_mut().take(n.min(LANES)) {
        *v = f32::from_bits(u32::MAX);
    }
    f32x8::new(m)
}

impl Ray8 {
    /// No ray in any lane.
    pub const EMPTY: Ray8 = Ray8 {
        ox: f32x8::ZERO,
        oy: f32x8::ZERO,
        oz: f32x8::ZERO,
        dx: f32x8::ZERO,
        dy: f32x8::ZERO,
        dz: f32x8::ZERO,
        tmin: f32x8::ZERO,
        tmax: f32x8::ZERO,
        active: f32x8::ZERO,
    };

    /// Eight rays from origins `o`, directions `d` and extents `[tmin, tmax]` in lanes,
    /// with no `active` bit set: for [`RayBatch::push_lanes`], which sets the bits of the
    /// lanes it keeps.
    #[inline]
    pub fn unmasked(o: [f32x8; 3], d: [f32x8; 3], tmin: f32x8, tmax: f32x8) -> Self {
        Ray8 {
            ox: o[0],
            oy: o[1],
            oz: o[2],
            dx: d[0],
            dy: d[1],
            dz: d[2],
            tmin,
            tmax,
            active: f32x8::ZERO,
        }
    }

    /// Packs up to eight rays; missing lanes are inactive.
    ///
    /// # Panics
    /// If `rays` holds more than eight rays.
    #[inline]
    pub fn from_rays(rays: &[Ray]) -> Self {
        assert!(rays.len() <= LANES, "a packet holds at most {LANES} rays");
        let mut a = [[0.0f32; LANES]; 8];
        for (l, r) in rays.iter().enumerate() {
            let v = [
                r.origin.x, r.origin.y, r.origin.z, r.dir.x, r.dir.y, r.dir.z, r.tmin, r.tmax,
            ];
            for (f, x) in v.into_iter().enumerate() {
                a[f][l] = x;
            }
        }
        let [ox, oy, oz, dx, dy, dz, tmin, tmax] = a.map(f32x8::new);
        Ray8 {
            ox,
            oy,
            oz,
            dx,
            dy,
            dz,
            tmin,
            tmax,
            active: first_lanes(rays.len()),
        }
    }

    /// Lane `l` as a scalar ray.
    #[inline]
    pub fn lane(&self, l: usize) -> Ray {
        Ray {
            origin: Vec3::new(
                self.ox.as_array()[l],
                self.oy.as_array()[l],
                self.oz.as_array()[l],
            ),
            dir: Vec3::new(
                self.dx.as_array()[l],
                self.dy.as_array()[l],
                self.dz.as_array()[l],
            ),
            tmin: self.tmin.as_array()[l],
            tmax: self.tmax.as_array()[l],
        }
    }

    /// Bitmask of the active lanes (bit `l` for lane `l`).
    pub fn active_bits(&self) -> u32 {
        self.active.to_bitmask()
    }
}

/// Closest hits of a packet: `prim` is `-1` in lanes without a hit; `t` is `tmax` there
/// (and NaN in inactive lanes).
#[derive(Clone, Copy, Debug)]
pub struct Hit8 {
    pub t: f32x8,
    pub prim: i32x8,
}

impl Hit8 {
    /// "Nothing hit yet" for `rays`: `t = tmax` in active lanes, NaN in inactive ones, so
    /// that no comparison `t < best` can succeed in an inactive lane.
    #[inline]
    pub fn none(rays: &Ray8) -> Self {
        Hit8 {
            t: rays.active.select(rays.tmax, f32x8::splat(f32::NAN)),
            prim: i32x8::splat(-1),
        }
    }

    /// Lane `l` as a scalar hit.
    #[inline]
    pub fn lane(&self, l: usize) -> Hit {
        let p = self.prim.as_array()[l];
        Hit {
            t: self.t.as_array()[l],
            prim: if p < 0 { NO_HIT } else { p as u32 },
        }
    }
}

/// `COMPRESS[m]`: lane `j` holds the index of the `j`-th set bit of `m` (0 past the last).
const COMPRESS: [[u32; LANES]; 1 << LANES] = {
    let mut t = [[0u32; LANES]; 1 << LANES];
    let mut m = 0;
    while m < 1 << LANES {
        let (mut j, mut l) = (0, 0);
        while l < LANES {
            if m & (1 << l) != 0 {
                t[m][j] = l as u32;
                j += 1;
            }
            l += 1;
        }
        m += 1;
    }
    t
};

/// Appends the kept lanes of eight-lane fields to a list stored as whole packets of eight
/// (a [`RayBatch`], or a caller's list of per-ray values kept beside one): packet `k` is the
/// list's last, partly filled from lane `o`, and `k + 1` a fresh one for what does not fit.
/// One permute a field moves the kept lanes, in order, to lanes `o, o + 1, …` (mod 8).
#[derive(Clone, Copy, Debug)]
pub struct Appender {
    idx: u32x8,
    cur: f32x8,
    next: f32x8,
}

impl Appender {
    /// For appending the lanes set in `keep` (of eight) to a list of length `*len`, which
    /// it advances; also returns the packet `k` the list ends in (its last, or the next
    /// one if the last is full). The caller provides packets `k` and `k + 1` (the second
    /// fresh, its lanes never read), and afterwards keeps `len.div_ceil(8)` of them.
    #[inline]
    pub fn new(len: &mut usize, keep: u32) -> (usize, Appender) {
        let keep = keep & ((1 << LANES) - 1);
        let n = keep.count_ones() as usize;
        let (k, o) = (*len / LANES, *len % LANES);
        *len += n;
        let lane = u32x8::new([0, 1, 2, 3, 4, 5, 6, 7]);
        // Lane j takes the ((j - o) mod 8)-th kept lane.
        let rotate = (lane + u32x8::splat((LANES - o) as u32)) & u32x8::splat(LANES as u32 - 1);
        let idx = u32x8::new(COMPRESS[keep as usize]).shuffle(rotate);
        let on = |m: u32x8| wide::bytemuck::cast::<u32x8, f32x8>(m);
        let (o, end) = (u32x8::splat(o as u32), u32x8::splat((o + n) as u32));
        let cur = on(!lane.simd_lt(o) & lane.simd_lt(end));
        let next = on((lane + u32x8::splat(LANES as u32)).simd_lt(end));
        (k, Appender { idx, cur, next })
    }

    /// Appends the kept lanes of `v`: into `cur` (packet `k`'s field) from lane `o`, the
    /// rest into `next` (packet `k + 1`'s).
    #[inline]
    pub fn append(&self, cur: &mut f32x8, next: &mut f32x8, v: f32x8) {
        use wide::bytemuck::cast;
        let moved: f32x8 = cast(cast::<f32x8, u32x8>(v).shuffle(self.idx));
        // The field's old lanes pass through `black_box`, so that the compiler cannot fuse
        // load, blend and store into a masked store (`vmaskmovps`), which Zen 3 executes
        // far slower than a blend and a whole store (the packet path tracer runs 1.2× as
        // fast there with the plain store).
        *cur = self.cur.select(moved, std::hint::black_box(*cur));
        *next = moved;
    }

    /// Sets the appended lanes of an `active` mask field (through `black_box`, as in
    /// [`Appender::append`]: an or of a mask into memory is a masked store too).
    #[inline]
    pub fn append_mask(&self, cur: &mut f32x8, next: &mut f32x8) {
        *cur = std::hint::black_box(*cur) | self.cur;
        *next = self.next;
    }
}

/// A list of rays in structure-of-arrays form, stored as whole packets, so that packet `k`
/// (rays `8k .. 8k+8`) is one aligned block of nine vectors.
#[derive(Clone, Debug, Default)]
pub struct RayBatch {
    len: usize,
    packets: Vec<Ray8>,
}

impl RayBatch {
    pub fn new() -> Self {
        Self::default()
    }

    pub fn with_capacity(n: usize) -> Self {
        RayBatch {
            len: 0,
            packets: Vec::with_capacity(n.div_ceil(LANES)),
        }
    }

    #[inline]
    pub fn len(&self) -> usize {
        self.len
    }

    #[inline]
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// Number of packets, the last one possibly partial.
    #[inline]
    pub fn num_packets(&self) -> usize {
        self.packets.len()
    }

    pub fn clear(&mut self) {
        self.len = 0;
        self.packets.clear();
    }

    #[inline]
    pub fn push(&mut self, r: Ray) {
        let l = self.len % LANES;
        if l == 0 {
            self.packets.push(Ray8::EMPTY);
        }
        let p = self.packets.last_mut().expect("pushed above");
        let v = [
            r.origin.x, r.origin.y, r.origin.z, r.dir.x, r.dir.y, r.dir.z, r.tmin, r.tmax,
        ];
        let fields = [
            &mut p.ox,
            &mut p.oy,
            &mut p.oz,
            &mut p.dx,
            &mut p.dy,
            &mut p.dz,
            &mut p.tmin,
            &mut p.tmax,
        ];
        for (field, x) in fields.into_iter().zip(v) {
            field.as_mut_array()[l] = x;
        }
        p.active.as_mut_array()[l] = f32::from_bits(u32::MAX);
        self.len += 1;
    }

    /// Appends the lanes of `rays` whose bit is set in `keep`, in lane order (`rays.active`
    /// is not read), a field at a time: each field's kept lanes are packed together and
    /// rotated to the batch's end by one lane permute ([`Appender`]), then blended into the
    /// last packet and written to the next. Taking the lanes out one at a time cost as much
    /// as the arithmetic that made them.
    #[inline]
    pub fn push_lanes(&mut self, rays: &Ray8, keep: u32) {
        if keep & ((1 << LANES) - 1) == 0 {
            return;
        }
        let (k, a) = Appender::new(&mut self.len, keep);
        if self.packets.len() == k {
            self.packets.push(Ray8::EMPTY);
        }
        let cur = &mut self.packets[k];
        // The next packet is built in registers and pushed whole (every field of it is
        // written), rather than pushed empty and then overwritten, and only if the kept
        // lanes reach it.
        let mut next = Ray8::EMPTY;
        let fields = [
            (&mut cur.ox, &mut next.ox, rays.ox),
            (&mut cur.oy, &mut next.oy, rays.oy),
            (&mut cur.oz, &mut next.oz, rays.oz),
            (&mut cur.dx, &mut next.dx, rays.dx),
            (&mut cur.dy, &mut next.dy, rays.dy),
            (&mut cur.dz, &mut next.dz, rays.dz),
            (&mut cur.tmin, &mut next.tmin, rays.tmin),
            (&mut cur.tmax, &mut next.tmax, rays.tmax),
        ];
        for (c, n, v) in fields {
            a.append(c, n, v);
        }
        a.append_mask(&mut cur.active, &mut next.active);
        if self.len > (k + 1) * LANES {
            self.packets.push(next);
        }
    }

    /// Ray `i`.
    #[inline]
    pub fn get(&self, i: usize) -> Ray {
        assert!(
            i < self.len,
            "ray {i} out of range (batch holds {})",
            self.len
        );
        self.packets[i / LANES].lane(i % LANES)
    }

    /// Packet `k`: rays `8k .. min(8k+8, len)`, the rest of the lanes inactive.
    #[inline]
    pub fn packet(&self, k: usize) -> Ray8 {
        self.packets[k]
    }

    /// All packets.
    #[inline]
    pub fn packets(&self) -> &[Ray8] {
        &self.packets
    }

    /// Iterates over the rays in order.
    pub fn iter(&self) -> impl Iterator<Item = Ray> + '_ {
        (0..self.len).map(|i| self.get(i))
    }
}

impl FromIterator<Ray> for RayBatch {
    fn from_iter<I: IntoIterator<Item = Ray>>(iter: I) -> Self {
        let mut b = RayBatch::new();
        for r in iter {
            b.push(r);
        }
        b
    }
}
