//! `Wide` on four lanes with AVX2 (one 256-bit register of `f64`; masks are lanes of all ones).
//! A disc's two coordinates are one 128-bit load, and four of them are transposed into an `x`
//! and a `y` vector (`gather2`): on Zen 3 quicker than two `vgatherdpd`.

use std::arch::x86_64::*;

use super::Wide;

/// The AVX2 token: made only where the processor has AVX2.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Avx2(());

impl Avx2 {
    /// # Safety
    /// The processor has AVX2.
    pub(crate) unsafe fn new_unchecked() -> Avx2 {
        Avx2(())
    }
}

/// The sign bit of every lane.
#[inline(always)]
fn sign() -> __m256d {
    // SAFETY: AVX (the token's, as for every function here).
    unsafe { _mm256_set1_pd(-0.0) }
}

// SAFETY: an `Avx2` exists only where the processor has AVX2 (`new_unchecked`), which every
// intrinsic below needs (each is AVX or older); the functions are inlined into the caller's
// `#[target_feature(enable = "avx2")]` loop.
unsafe impl Wide<4> for Avx2 {
    type F = __m256d;
    type M = __m256d;
    #[inline(always)]
    fn splat(self, x: f64) -> __m256d {
        unsafe { _mm256_set1_pd(x) }
    }
    #[inline(always)]
    fn add(self, a: __m256d, b: __m256d) -> __m256d {
        unsafe { _mm256_add_pd(a, b) }
    }
    #[inline(always)]
    fn sub(self, a: __m256d, b: __m256d) -> __m256d {
        unsafe { _mm256_sub_pd(a, b) }
    }
    #[inline(always)]
    fn mul(self, a: __m256d, b: __m256d) -> __m256d {
        unsafe { _mm256_mul_pd(a, b) }
    }
    #[inline(always)]
    fn div(self, a: __m256d, b: __m256d) -> __m256d {
        unsafe { _mm256_div_pd(a, b) }
    }
    #[inline(always)]
    fn sqrt(self, a: __m256d) -> __m256d {
        unsafe { _mm256_sqrt_pd(a) }
    }
    #[inline(always)]
    fn neg(self, a: __m256d) -> __m256d {
        unsafe { _mm256_xor_pd(a, sign()) }
    }
    #[inline(always)]
    fn abs(self, a: __m256d) -> __m256d {
        unsafe { _mm256_andnot_pd(sign(), a) }
    }
    #[inline(always)]
    fn copysign(self, a: __m256d, s: __m256d) -> __m256d {
        unsafe { _mm256_or_pd(_mm256_andnot_pd(sign(), a), _mm256_and_pd(sign(), s)) }
    }
    #[inline(always)]
    fn lt(self, a: __m256d, b: __m256d) -> __m256d {
        unsafe { _mm256_cmp_pd::<_CMP_LT_OQ>(a, b) }
    }
    #[inline(always)]
    fn gt(self, a: __m256d, b: __m256d) -> __m256d {
        unsafe { _mm256_cmp_pd::<_CMP_GT_OQ>(a, b) }
    }
    #[inline(always)]
    fn le(self, a: __m256d, b: __m256d) -> __m256d {
        unsafe { _mm256_cmp_pd::<_CMP_LE_OQ>(a, b) }
    }
    #[inline(always)]
    fn not_ge(self, a: __m256d, b: __m256d) -> __m256d {
        unsafe { _mm256_cmp_pd::<_CMP_NGE_UQ>(a, b) }
    }
    #[inline(always)]
    fn ne(self, a: __m256d, b: __m256d) -> __m256d {
        unsafe { _mm256_cmp_pd::<_CMP_NEQ_UQ>(a, b) }
    }
    #[inline(always)]
    fn nan(self, a: __m256d) -> __m256d {
        unsafe { _mm256_cmp_pd::<_CMP_UNORD_Q>(a, a) }
    }
    #[inline(always)]
    fn or(self, a: __m256d, b: __m256d) -> __m256d {
        unsafe { _mm256_or_pd(a, b) }
    }
    #[inline(always)]
    fn select(self, m: __m256d, a: __m256d, b: __m256d) -> __m256d {
        unsafe { _mm256_blendv_pd(b, a, m) }
    }
    #[inline(always)]
    fn bits(self, m: __m256d) -> u8 {
        unsafe { _mm256_movemask_pd(m) as u8 }
    }
    #[inline(always)]
    unsafe fn load(self, p: *const f64) -> __m256d {
        // SAFETY: four readable values (caller).
        unsafe { _mm256_loadu_pd(p) }
    }
    #[inline(always)]
    fn store(self, to: &mut [f64; 4], v: __m256d) {
        unsafe { _mm256_storeu_pd(to.as_mut_ptr(), v) }
    }
    #[inline(always)]
    unsafe fn gather(self, p: [*const f64; 4]) -> __m256d {
        // SAFETY: each readable (caller).
        unsafe { _mm256_setr_pd(*p[0], *p[1], *p[2], *p[3]) }
    }
    #[inline(always)]
    unsafe fn gather2(self, p: [*const f64; 4]) -> (__m256d, __m256d) {
        // SAFETY: two readable values at each (caller).
        unsafe {
            // [a0 a1 c0 c1] and [b0 b1 d0 d1]: the low halves interleaved are the first
            // values of lanes 0..4, the high halves the second.
            let ac = _mm256_insertf128_pd::<1>(_mm256_castpd128_pd256(_mm_loadu_pd(p[0])), _mm_loadu_pd(p[2]));
            let bd = _mm256_insertf128_pd::<1>(_mm256_castpd128_pd256(_mm_loadu_pd(p[1])), _mm_loadu_pd(p[3]));
            (_mm256_unpacklo_pd(ac, bd), _mm256_unpackhi_pd(ac, bd))
        }
    }
    #[inline(always)]
    unsafe fn store_at(self, p: *mut f64, v: __m256d) {
        // SAFETY: four writable values (caller).
        unsafe { _mm256_storeu_pd(p, v) }
    }
    #[inline(always)]
    unsafe fn store2(self, p: *mut f64, a: __m256d, b: __m256d) {
        // SAFETY: eight writable values (caller).
        unsafe {
            // [a0 b0 a2 b2] and [a1 b1 a3 b3]: their low halves are pairs 0 and 1, the high 2 and 3.
            let (lo, hi) = (_mm256_unpacklo_pd(a, b), _mm256_unpackhi_pd(a, b));
            _mm256_storeu_pd(p, _mm256_permute2f128_pd::<0x20>(lo, hi));
            _mm256_storeu_pd(p.add(4), _mm256_permute2f128_pd::<0x31>(lo, hi));
        }
    }
}
