//! What a kernel written once for several widths needs of a vector of `f64` lanes.

/// The operations the lanes' kernels need on `N` lanes of `f64` (`F`) and their masks (`M`), each the
/// one IEEE operation, or bit operation, that the scalar loop does on every lane.
///
/// # Safety
/// A value of an implementing type exists only where the processor runs its instructions (the
/// methods are safe to call given one).
pub(crate) unsafe trait Wide<const N: usize>: Copy {
    type F: Copy;
    type M: Copy;
    fn splat(self, x: f64) -> Self::F;
    fn add(self, a: Self::F, b: Self::F) -> Self::F;
    fn sub(self, a: Self::F, b: Self::F) -> Self::F;
    fn mul(self, a: Self::F, b: Self::F) -> Self::F;
    fn div(self, a: Self::F, b: Self::F) -> Self::F;
    fn sqrt(self, a: Self::F) -> Self::F;
    /// `-a`: the sign bit flipped.
    fn neg(self, a: Self::F) -> Self::F;
    /// `a.abs()`: the sign bit cleared.
    fn abs(self, a: Self::F) -> Self::F;
    /// `a.copysign(sign)`.
    fn copysign(self, a: Self::F, sign: Self::F) -> Self::F;
    /// `a < b`, `a > b`, `a <= b` (false where either is NaN).
    fn lt(self, a: Self::F, b: Self::F) -> Self::M;
    fn gt(self, a: Self::F, b: Self::F) -> Self::M;
    fn le(self, a: Self::F, b: Self::F) -> Self::M;
    /// `!(a >= b)`, `a != b` (true where either is NaN).
    fn not_ge(self, a: Self::F, b: Self::F) -> Self::M;
    fn ne(self, a: Self::F, b: Self::F) -> Self::M;
    /// `a.is_nan()`.
    fn nan(self, a: Self::F) -> Self::M;
    fn or(self, a: Self::M, b: Self::M) -> Self::M;
    /// `if m { a } else { b }` per lane.
    fn select(self, m: Self::M, a: Self::F, b: Self::F) -> Self::F;
    /// Bit l set where lane l of `m` is.
    fn bits(self, m: Self::M) -> u8;
    /// `N` consecutive values from `p`.
    ///
    /// # Safety
    /// `p..p + N` are readable `f64`s.
    unsafe fn load(self, p: *const f64) -> Self::F;
    fn store(self, to: &mut [f64; N], v: Self::F);
    /// Lane l: `*p[l]`.
    ///
    /// # Safety
    /// Each `p[l]` is a readable `f64`.
    unsafe fn gather(self, p: [*const f64; N]) -> Self::F;
    /// Lane l: `*p[l]` and `*p[l].add(1)`, as two vectors.
    ///
    /// # Safety
    /// Each `p[l]..p[l] + 2` are readable `f64`s.
    unsafe fn gather2(self, p: [*const f64; N]) -> (Self::F, Self::F);
    /// `N` consecutive values to `p`.
    ///
    /// # Safety
    /// `p..p + N` are writable `f64`s.
    unsafe fn store_at(self, p: *mut f64, v: Self::F);
    /// Lane l of `a` and of `b` to `p + 2l` and `p + 2l + 1` (`N` consecutive pairs, as a
    /// `Vec2` array holds them).
    ///
    /// # Safety
    /// `p..p + 2N` are writable `f64`s.
    unsafe fn store2(self, p: *mut f64, a: Self::F, b: Self::F);
}
