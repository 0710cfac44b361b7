//! The per-(ray, sphere) math of both forms, scalar and 8-wide side by side, line for line.

use wide::f32x8;

use crate::math::{dot3, dot3x8, mul_sub};
use crate::ray::{Ray, Ray8};

/// Per-ray values hoisted out of the primitive loop.
pub(crate) struct Pre {
    pub(crate) ox: f32,
    pub(crate) oy: f32,
    pub(crate) oz: f32,
    pub(crate) dx: f32,
    pub(crate) dy: f32,
    pub(crate) dz: f32,
    pub(crate) a: f32,
    pub(crate) inv_a: f32,
    pub(crate) tmin: f32,
}

impl Pre {
    pub(crate) fn new(r: &Ray) -> Self {
        let (d, o) = (r.dir, r.origin);
        let a = dot3(d.x, d.y, d.z, d.x, d.y, d.z);
        Pre {
            ox: o.x,
            oy: o.y,
            oz: o.z,
            dx: d.x,
            dy: d.y,
            dz: d.z,
            a,
            inv_a: 1.0 / a,
            tmin: r.tmin,
        }
    }

    pub(crate) fn splat(&self) -> Pre8 {
        let s = f32x8::splat;
        Pre8 {
            ox: s(self.ox),
            oy: s(self.oy),
            oz: s(self.oz),
            dx: s(self.dx),
            dy: s(self.dy),
            dz: s(self.dz),
            a: s(self.a),
            inv_a: s(self.inv_a),
            tmin: s(self.tmin),
        }
    }
}

/// Per-packet values hoisted out of the primitive loop.
pub(crate) struct Pre8 {
    pub(crate) ox: f32x8,
    pub(crate) oy: f32x8,
    pub(crate) oz: f32x8,
    pub(crate) dx: f32x8,
    pub(crate) dy: f32x8,
    pub(crate) dz: f32x8,
    pub(crate) a: f32x8,
    pub(crate) inv_a: f32x8,
    pub(crate) tmin: f32x8,
}

impl Pre8 {
    // Inlined: as a call it would return its nine registers through memory, once per
    // packet and kernel.
    #[inline(always)]
    pub(crate) fn new(r: &Ray8) -> Self {
        let a = dot3x8(r.dx, r.dy, r.dz, r.dx, r.dy, r.dz);
        // Inactive lanes get NaN in `a` and `inv_a`, with the sign bit set: their
        // discriminant is that NaN (x86 propagates a NaN operand), so they never pass the
        // pre-test in either form and never defeat the sign-bit early-out.
        let nan = f32x8::splat(-f32::NAN);
        Pre8 {
            ox: r.ox,
            oy: r.oy,
            oz: r.oz,
            dx: r.dx,
            dy: r.dy,
            dz: r.dz,
            a: r.active.select(a, nan),
            inv_a: r.active.select(f32x8::ONE / a, nan),
            tmin: r.tmin,
        }
    }
}

// ---------------------------------------------------------------------------------------
// The per-(ray, sphere) math, scalar and 8-wide, line for line. `compact_pretest` returns
// (Δ, f); `huge_pretest` returns (b, Δ, C). The pre-test is `Δ >= 0`. `root` gives the
// smallest root above tmin (NaN or a value <= tmin when there is none).
// ---------------------------------------------------------------------------------------

#[inline(always)]
pub(crate) fn compact_pretest(r: &Pre, cx: f32, cy: f32, cz: f32, r2: f32) -> (f32, [f32; 3]) {
    let fx = r.ox - cx;
    let fy = r.oy - cy;
    let fz = r.oz - cz;
    // w = f × d, |w|² = a |l|², so Δ = a r² - |w|².
    let wx = mul_sub(fy, r.dz, fz * r.dy);
    let wy = mul_sub(fz, r.dx, fx * r.dz);
    let wz = mul_sub(fx, r.dy, fy * r.dx);
    let disc = mul_sub(r.a, r2, dot3(wx, wy, wz, wx, wy, wz));
    (disc, [fx, fy, fz])
}

#[inline(always)]
pub(crate) fn compact_pretest8(
    r: &Pre8,
    cx: f32x8,
    cy: f32x8,
    cz: f32x8,
    r2: f32x8,
) -> (f32x8, [f32x8; 3]) {
    let fx = r.ox - cx;
    let fy = r.oy - cy;
    let fz = r.oz - cz;
    let wx = fy.mul_sub(r.dz, fz * r.dy);
    let wy = fz.mul_sub(r.dx, fx * r.dz);
    let wz = fx.mul_sub(r.dy, fy * r.dx);
    let disc = r.a.mul_sub(r2, dot3x8(wx, wy, wz, wx, wy, wz));
    (disc, [fx, fy, fz])
}

#[inline(always)]
pub(crate) fn compact_b(r: &Pre, f: [f32; 3]) -> f32 {
    dot3(f[0], f[1], f[2], r.dx, r.dy, r.dz)
}

#[inline(always)]
pub(crate) fn compact_b8(r: &Pre8, f: [f32x8; 3]) -> f32x8 {
    dot3x8(f[0], f[1], f[2], r.dx, r.dy, r.dz)
}

#[inline(always)]
pub(crate) fn compact_c(f: [f32; 3], r2: f32) -> f32 {
    dot3(f[0], f[1], f[2], f[0], f[1], f[2]) - r2
}

#[inline(always)]
pub(crate) fn compact_c8(f: [f32x8; 3], r2: f32x8) -> f32x8 {
    dot3x8(f[0], f[1], f[2], f[0], f[1], f[2]) - r2
}

#[inline(always)]
pub(crate) fn huge_pretest(
    r: &Pre,
    c: [f32; 3],
    p: [f32; 3],
    q: [f32; 3],
    k: f32,
) -> (f32, f32, f32) {
    let fx = r.ox - c[0];
    let fy = r.oy - c[1];
    let fz = r.oz - c[2];
    let b = dot3(fx, fy, fz, r.dx, r.dy, r.dz);
    let gx = r.ox - p[0];
    let gy = r.oy - p[1];
    let gz = r.oz - p[2];
    let ux = r.ox - q[0];
    let uy = r.oy - q[1];
    let uz = r.oz - q[2];
    let cc = dot3(gx, gy, gz, ux, uy, uz) + k;
    let disc = mul_sub(b, b, r.a * cc);
    (b, disc, cc)
}

#[inline(always)]
pub(crate) fn huge_pretest8(
    r: &Pre8,
    c: [f32x8; 3],
    p: [f32x8; 3],
    q: [f32x8; 3],
    k: f32x8,
) -> (f32x8, f32x8, f32x8) {
    let fx = r.ox - c[0];
    let fy = r.oy - c[1];
    let fz = r.oz - c[2];
    let b = dot3x8(fx, fy, fz, r.dx, r.dy, r.dz);
    let gx = r.ox - p[0];
    let gy = r.oy - p[1];
    let gz = r.oz - p[2];
    let ux = r.ox - q[0];
    let uy = r.oy - q[1];
    let uz = r.oz - q[2];
    let cc = dot3x8(gx, gy, gz, ux, uy, uz) + k;
    let disc = b.mul_sub(b, r.a * cc);
    (b, disc, cc)
}

#[inline(always)]
pub(crate) fn root(r: &Pre, b: f32, disc: f32, cc: f32) -> f32 {
    let q = -(b + disc.sqrt().copysign(b));
    let t0 = cc / q;
    let t1 = q * r.inv_a;
    let (tn, tf) = if t0 < t1 { (t0, t1) } else { (t1, t0) };
    if tn > r.tmin { tn } else { tf }
}

#[inline(always)]
pub(crate) fn root8(r: &Pre8, b: f32x8, disc: f32x8, cc: f32x8) -> f32x8 {
    let q = -(b + disc.sqrt().copysign(b));
    let t0 = cc / q;
    let t1 = q * r.inv_a;
    let near_first = t0.simd_lt(t1);
    let (tn, tf) = (near_first.select(t0, t1), near_first.select(t1, t0));
    tn.simd_gt(r.tmin).select(tn, tf)
}

/// The scalar pre-test, `Δ >= 0`: false for NaN, exactly like the packet mask `simd_ge`.
#[inline(always)]
pub(crate) fn passes(x: f32) -> bool {
    x >= 0.0
}

/// The packet early-out: true when every lane's sign bit is set, so that no lane can pass
/// `Δ >= 0`. It is one `vmovmskps` instead of a compare and a test. It is conservative: a
/// lane holding -0.0 (which passes) cannot occur, since `Δ` is computed as `x - y` with
/// `x, y >= 0`, where an exact zero is +0.0; a NaN with a clear sign bit only sends the
/// packet on to the exact mask `Δ >= 0`, which rejects it. Inactive lanes carry a NaN with
/// the sign set (see [`Pre8::new`]), so they never cause the slow path.
#[inline(always)]
pub(crate) fn maybe_none(disc: f32x8) -> bool {
    disc.to_bitmask() == 0xff
}
