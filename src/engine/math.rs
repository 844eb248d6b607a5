//! Small vector and tensor types: the one place that chooses `f64`.
//!
//! A hand-written `Vec2` keeps the hot loop free of generic machinery and makes every
//! operation's rounding explicit, which the determinism contract relies on.

use std::ops::{Add, AddAssign, Mul, Neg, Sub, SubAssign};

/// Out-of-plane thickness of every disc (docs/physics.md §1): forces are per metre of thickness.
pub const THICKNESS_M: f64 = 1.0;

#[derive(serde::Serialize, serde::Deserialize, Clone, Copy, Debug, Default, PartialEq)]
pub struct Vec2 {
    pub x: f64,
    pub y: f64,
}

impl Vec2 {
    pub const ZERO: Vec2 = Vec2 { x: 0.0, y: 0.0 };

    #[inline(always)]
    pub const fn new(x: f64, y: f64) -> Self {
        Vec2 { x, y }
    }
    #[inline(always)]
    pub fn dot(self, o: Vec2) -> f64 {
        self.x * o.x + self.y * o.y
    }
    /// z-component of the 3D cross product `self × o`.
    #[inline(always)]
    pub fn cross(self, o: Vec2) -> f64 {
        self.x * o.y - self.y * o.x
    }
    #[inline(always)]
    pub fn norm2(self) -> f64 {
        self.dot(self)
    }
    #[inline(always)]
    pub fn norm(self) -> f64 {
        self.norm2().sqrt()
    }
    /// Rotated by +90°: `ẑ × self`, the tangent `t = (−n_y, n_x)` of docs/physics.md §3.
    #[inline(always)]
    pub fn perp(self) -> Vec2 {
        Vec2::new(-self.y, self.x)
    }
    #[inline(always)]
    pub fn is_finite(self) -> bool {
        self.x.is_finite() && self.y.is_finite()
    }
    /// Unit vector, or `None` for a zero or non-finite vector.
    pub fn normalized(self) -> Option<Vec2> {
        let n = self.norm();
        (n > 0.0 && n.is_finite()).then(|| self * (1.0 / n))
    }
}

impl Add for Vec2 {
    type Output = Vec2;
    #[inline(always)]
    fn add(self, o: Vec2) -> Vec2 {
        Vec2::new(self.x + o.x, self.y + o.y)
    }
}
impl Sub for Vec2 {
    type Output = Vec2;
    #[inline(always)]
    fn sub(self, o: Vec2) -> Vec2 {
        Vec2::new(self.x - o.x, self.y - o.y)
    }
}
impl Mul<f64> for Vec2 {
    type Output = Vec2;
    #[inline(always)]
    fn mul(self, s: f64) -> Vec2 {
        Vec2::new(self.x * s, self.y * s)
    }
}
impl Neg for Vec2 {
    type Output = Vec2;
    #[inline(always)]
    fn neg(self) -> Vec2 {
        Vec2::new(-self.x, -self.y)
    }
}
impl AddAssign for Vec2 {
    #[inline(always)]
    fn add_assign(&mut self, o: Vec2) {
        self.x += o.x;
        self.y += o.y;
    }
}
impl SubAssign for Vec2 {
    #[inline(always)]
    fn sub_assign(&mut self, o: Vec2) {
        self.x -= o.x;
        self.y -= o.y;
    }
}

/// A general 2×2 tensor, row-major: `[[xx, xy], [yx, yy]]`.
#[derive(serde::Serialize, serde::Deserialize, Clone, Copy, Debug, Default, PartialEq)]
pub struct Mat2 {
    pub xx: f64,
    pub xy: f64,
    pub yx: f64,
    pub yy: f64,
}

impl Mat2 {
    /// Dyadic product `a ⊗ b` (component `ij = a_i b_j`).
    #[inline(always)]
    pub fn outer(a: Vec2, b: Vec2) -> Mat2 {
        Mat2 { xx: a.x * b.x, xy: a.x * b.y, yx: a.y * b.x, yy: a.y * b.y }
    }
    pub fn scale(self, s: f64) -> Mat2 {
        Mat2 { xx: self.xx * s, xy: self.xy * s, yx: self.yx * s, yy: self.yy * s }
    }
    /// Principal values of the symmetric part, λ1 ≥ λ2, and the direction of λ1 as an axial
    /// angle in [0, π).
    pub fn principal(self) -> (f64, f64, f64) {
        let (a, d, b) = (self.xx, self.yy, 0.5 * (self.xy + self.yx));
        let (mean, half) = (0.5 * (a + d), (0.25 * (a - d) * (a - d) + b * b).sqrt());
        let mut theta = 0.5 * (2.0 * b).atan2(a - d);
        if theta < 0.0 {
            theta += std::f64::consts::PI;
        }
        (mean + half, mean - half, theta)
    }
    /// Largest absolute component, for relative comparisons.
    pub fn max_abs(self) -> f64 {
        self.xx.abs().max(self.xy.abs()).max(self.yx.abs()).max(self.yy.abs())
    }
}

impl Add for Mat2 {
    type Output = Mat2;
    fn add(self, o: Mat2) -> Mat2 {
        Mat2 { xx: self.xx + o.xx, xy: self.xy + o.xy, yx: self.yx + o.yx, yy: self.yy + o.yy }
    }
}
impl Sub for Mat2 {
    type Output = Mat2;
    fn sub(self, o: Mat2) -> Mat2 {
        Mat2 { xx: self.xx - o.xx, xy: self.xy - o.xy, yx: self.yx - o.yx, yy: self.yy - o.yy }
    }
}
impl AddAssign for Mat2 {
    fn add_assign(&mut self, o: Mat2) {
        *self = *self + o;
    }
}

/// Deterministic, version-stable random numbers (SplitMix64). Generators seed one stream per
/// purpose so that adding a consumer never shifts another's numbers.
#[derive(Clone, Debug)]
pub struct Rng {
    state: u64,
}

impl Rng {
    pub fn new(seed: u64) -> Self {
        Rng { state: seed }
    }
    /// A stream derived from a seed and a purpose tag.
    pub fn stream(seed: u64, tag: u64) -> Self {
        let mut r = Rng::new(seed ^ tag.wrapping_mul(0x9E37_79B9_7F4A_7C15));
        r.next_u64();
        r
    }
    pub fn next_u64(&mut self) -> u64 {
        self.state = self.state.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.state;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }
    /// Uniform on [0, 1) with 53 random bits.
    pub fn uniform(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
    }
    pub fn range(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.uniform()
    }
}
