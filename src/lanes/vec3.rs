//! Three-component vectors of lanes, with `glam`'s operations in `glam`'s order (so that
//! at width 1 they compute what `Vec3` and `DVec3` compute).

use std::ops::{Add, AddAssign, Div, Mul, MulAssign, Neg, Sub};

use glam::{DVec3, Vec3};

use super::real::Real;

/// A vector whose components are lanes.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct V3<T> {
    pub x: T,
    pub y: T,
    pub z: T,
}

impl<T: Real> V3<T> {
    #[inline(always)]
    pub fn new(x: T, y: T, z: T) -> Self {
        V3 { x, y, z }
    }

    #[inline(always)]
    pub fn splat(v: T) -> Self {
        V3 { x: v, y: v, z: v }
    }

    /// Every lane the same vector.
    #[inline(always)]
    pub fn broadcast(x: T::Elem, y: T::Elem, z: T::Elem) -> Self {
        V3::new(T::splat(x), T::splat(y), T::splat(z))
    }

    #[inline(always)]
    pub fn zero() -> Self {
        V3::splat(T::zero())
    }

    #[inline(always)]
    pub fn dot(self, o: Self) -> T {
        (self.x * o.x) + (self.y * o.y) + (self.z * o.z)
    }

    #[inline(always)]
    pub fn cross(self, o: Self) -> Self {
        V3::new(
            self.y * o.z - o.y * self.z,
            self.z * o.x - o.z * self.x,
            self.x * o.y - o.x * self.y,
        )
    }

    #[inline(always)]
    pub fn length_squared(self) -> T {
        self.dot(self)
    }

    #[inline(always)]
    pub fn length(self) -> T {
        self.dot(self).sqrt()
    }

    #[inline(always)]
    pub fn normalize(self) -> Self {
        self * (T::one() / self.length())
    }

    /// Component-wise product.
    #[inline(always)]
    pub fn mul_v(self, o: Self) -> Self {
        V3::new(self.x * o.x, self.y * o.y, self.z * o.z)
    }

    #[inline(always)]
    pub fn abs(self) -> Self {
        V3::new(self.x.abs(), self.y.abs(), self.z.abs())
    }

    #[inline(always)]
    pub fn max_element(self) -> T {
        self.x.max(self.y).max(self.z)
    }

    /// `a` where `m` is set, else `b`.
    #[inline(always)]
    pub fn select(m: T::Mask, a: Self, b: Self) -> Self {
        V3::new(
            T::select(m, a.x, b.x),
            T::select(m, a.y, b.y),
            T::select(m, a.z, b.z),
        )
    }

    /// Zero where `m` is clear.
    #[inline(always)]
    pub fn masked(self, m: T::Mask) -> Self {
        V3::select(m, self, V3::zero())
    }

    /// Whether every component is finite.
    #[inline(always)]
    pub fn is_finite(self) -> T::Mask {
        self.x.is_finite() & self.y.is_finite() & self.z.is_finite()
    }

    /// Two unit vectors completing the unit vector `self` to an orthonormal frame (Duff et
    /// al., "Building an orthonormal basis, revisited"; `glam`'s construction).
    #[inline(always)]
    pub fn any_orthonormal_pair(self) -> (Self, Self) {
        let one = T::one();
        // `signum`: -1 where the sign bit is set (-0.0 included).
        let sign = T::select(self.z.sign_negative(), -one, one);
        let a = -one / (sign + self.z);
        let b = self.x * self.y * a;
        (
            V3::new(one + sign * self.x * self.x * a, sign * b, -sign * self.x),
            V3::new(b, sign + self.y * self.y * a, -self.y),
        )
    }

    /// Lane `l`'s components.
    #[inline(always)]
    pub fn lane(self, l: usize) -> [T::Elem; 3] {
        [self.x.lane(l), self.y.lane(l), self.z.lane(l)]
    }
}

impl<T: Real> Add for V3<T> {
    type Output = Self;
    #[inline(always)]
    fn add(self, o: Self) -> Self {
        V3::new(self.x + o.x, self.y + o.y, self.z + o.z)
    }
}

impl<T: Real> AddAssign for V3<T> {
    #[inline(always)]
    fn add_assign(&mut self, o: Self) {
        *self = *self + o;
    }
}

impl<T: Real> Sub for V3<T> {
    type Output = Self;
    #[inline(always)]
    fn sub(self, o: Self) -> Self {
        V3::new(self.x - o.x, self.y - o.y, self.z - o.z)
    }
}

impl<T: Real> Neg for V3<T> {
    type Output = Self;
    #[inline(always)]
    fn neg(self) -> Self {
        V3::new(-self.x, -self.y, -self.z)
    }
}

impl<T: Real> Mul<T> for V3<T> {
    type Output = Self;
    #[inline(always)]
    fn mul(self, s: T) -> Self {
        V3::new(self.x * s, self.y * s, self.z * s)
    }
}

impl<T: Real> Div<T> for V3<T> {
    type Output = Self;
    #[inline(always)]
    fn div(self, s: T) -> Self {
        V3::new(self.x / s, self.y / s, self.z / s)
    }
}

impl<T: Real> MulAssign<T> for V3<T> {
    #[inline(always)]
    fn mul_assign(&mut self, s: T) {
        *self = *self * s;
    }
}

impl From<Vec3> for V3<f32> {
    #[inline(always)]
    fn from(v: Vec3) -> Self {
        V3::new(v.x, v.y, v.z)
    }
}

impl From<V3<f32>> for Vec3 {
    #[inline(always)]
    fn from(v: V3<f32>) -> Self {
        Vec3::new(v.x, v.y, v.z)
    }
}

impl From<DVec3> for V3<f64> {
    #[inline(always)]
    fn from(v: DVec3) -> Self {
        V3::new(v.x, v.y, v.z)
    }
}

impl From<V3<f64>> for DVec3 {
    #[inline(always)]
    fn from(v: V3<f64>) -> Self {
        DVec3::new(v.x, v.y, v.z)
    }
}
