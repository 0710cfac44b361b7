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
use wide::{f32x8, i32x8};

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
    pub fn new(origin: Vec3, dir: Vec3, tmin: f32, tmax: f32) -> Self {
        Ray {
            origin,
            dir,
            tmin,
            tmax,
        }
    }

    /// The point at parameter `t`.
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
    pub fn none(tmax: f32) -> Self {
        Hit {
            t: tmax,
            prim: NO_HIT,
        }
    }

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
pub fn first_lanes(n: usize) -> f32x8 {
    let mut m = [0.0f32; LANES];
    for v in m.iter_mut().take(n.min(LANES)) {
        *v = f32::from_bits(u32::MAX);
    }
    f32x8::new(m)
}

impl Ray8 {
    /// Packs up to eight rays; missing lanes are inactive.
    ///
    /// # Panics
    /// If `rays` holds more than eight rays.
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
    pub fn none(rays: &Ray8) -> Self {
        Hit8 {
            t: rays.active.select(rays.tmax, f32x8::splat(f32::NAN)),
            prim: i32x8::splat(-1),
        }
    }

    /// Lane `l` as a scalar hit.
    pub fn lane(&self, l: usize) -> Hit {
        let p = self.prim.as_array()[l];
        Hit {
            t: self.t.as_array()[l],
            prim: if p < 0 { NO_HIT } else { p as u32 },
        }
    }
}

/// A list of rays in structure-of-arrays form, padded to whole packets, so that packet `k`
/// (rays `8k .. 8k+8`) is eight aligned vector loads.
#[derive(Clone, Debug, Default)]
pub struct RayBatch {
    len: usize,
    ox: Vec<f32x8>,
    oy: Vec<f32x8>,
    oz: Vec<f32x8>,
    dx: Vec<f32x8>,
    dy: Vec<f32x8>,
    dz: Vec<f32x8>,
    tmin: Vec<f32x8>,
    tmax: Vec<f32x8>,
}

impl RayBatch {
    pub fn new() -> Self {
        Self::default()
    }

    pub fn with_capacity(n: usize) -> Self {
        let p = n.div_ceil(LANES);
        RayBatch {
            len: 0,
            ox: Vec::with_capacity(p),
            oy: Vec::with_capacity(p),
            oz: Vec::with_capacity(p),
            dx: Vec::with_capacity(p),
            dy: Vec::with_capacity(p),
            dz: Vec::with_capacity(p),
            tmin: Vec::with_capacity(p),
            tmax: Vec::with_capacity(p),
        }
    }

    pub fn len(&self) -> usize {
        self.len
    }

    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// Number of packets, the last one possibly partial.
    pub fn num_packets(&self) -> usize {
        self.len.div_ceil(LANES)
    }

    pub fn clear(&mut self) {
        self.len = 0;
        for v in self.fields_mut() {
            v.clear();
        }
    }

    fn fields_mut(&mut self) -> [&mut Vec<f32x8>; 8] {
        [
            &mut self.ox,
            &mut self.oy,
            &mut self.oz,
            &mut self.dx,
            &mut self.dy,
            &mut self.dz,
            &mut self.tmin,
            &mut self.tmax,
        ]
    }

    pub fn push(&mut self, r: Ray) {
        let (p, l) = (self.len / LANES, self.len % LANES);
        let v = [
            r.origin.x, r.origin.y, r.origin.z, r.dir.x, r.dir.y, r.dir.z, r.tmin, r.tmax,
        ];
        for (field, x) in self.fields_mut().into_iter().zip(v) {
            if l == 0 {
                field.push(f32x8::ZERO);
            }
            field[p].as_mut_array()[l] = x;
        }
        self.len += 1;
    }

    /// Ray `i`.
    pub fn get(&self, i: usize) -> Ray {
        assert!(
            i < self.len,
            "ray {i} out of range (batch holds {})",
            self.len
        );
        let (p, l) = (i / LANES, i % LANES);
        Ray {
            origin: Vec3::new(
                self.ox[p].as_array()[l],
                self.oy[p].as_array()[l],
                self.oz[p].as_array()[l],
            ),
            dir: Vec3::new(
                self.dx[p].as_array()[l],
                self.dy[p].as_array()[l],
                self.dz[p].as_array()[l],
            ),
            tmin: self.tmin[p].as_array()[l],
            tmax: self.tmax[p].as_array()[l],
        }
    }

    /// Packet `k`: rays `8k .. min(8k+8, len)`, the rest of the lanes inactive.
    pub fn packet(&self, k: usize) -> Ray8 {
        let live = (self.len - k * LANES).min(LANES);
        Ray8 {
            ox: self.ox[k],
            oy: self.oy[k],
            oz: self.oz[k],
            dx: self.dx[k],
            dy: self.dy[k],
            dz: self.dz[k],
            tmin: self.tmin[k],
            tmax: self.tmax[k],
            active: if live == LANES {
                f32x8::splat(f32::from_bits(u32::MAX))
            } else {
                first_lanes(live)
            },
        }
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
