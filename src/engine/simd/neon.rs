//! `Wide` on two lanes with aarch64's NEON (one 128-bit register of `f64`; masks are lanes of
//! all ones). A disc's two coordinates are one load, and two of them are interleaved into an
//! `x` and a `y` vector (`gather2`).

use std::arch::aarch64::*;

use super::Wide;

/// The NEON token (NEON is part of aarch64).
#[derive(Clone, Copy, Debug)]
pub(crate) struct Neon(());

impl Neon {
    pub(crate) fn new() -> Neon {
        Neon(())
    }
}

#[inline(always)]
fn not(m: uint64x2_t) -> uint64x2_t {
    unsafe { vreinterpretq_u64_u32(vmvnq_u32(vreinterpretq_u32_u64(m))) }
}

// SAFETY: every aarch64 processor runs NEON, which is all the intrinsics below use.
unsafe impl Wide<2> for Neon {
    type F = float64x2_t;
    type M = uint64x2_t;
    #[inline(always)]
    fn splat(self, x: f64) -> float64x2_t {
        unsafe { vdupq_n_f64(x) }
    }
    #[inline(always)]
    fn add(self, a: float64x2_t, b: float64x2_t) -> float64x2_t {
        unsafe { vaddq_f64(a, b) }
    }
    #[inline(always)]
    fn sub(self, a: float64x2_t, b: float64x2_t) -> float64x2_t {
        unsafe { vsubq_f64(a, b) }
    }
    #[inline(always)]
    fn mul(self, a: float64x2_t, b: float64x2_t) -> float64x2_t {
        unsafe { vmulq_f64(a, b) }
    }
    #[inline(always)]
    fn div(self, a: float64x2_t, b: float64x2_t) -> float64x2_t {
        unsafe { vdivq_f64(a, b) }
    }
    #[inline(always)]
    fn sqrt(self, a: float64x2_t) -> float64x2_t {
        unsafe { vsqrtq_f64(a) }
    }
    #[inline(always)]
    fn neg(self, a: float64x2_t) -> float64x2_t {
        unsafe { vnegq_f64(a) }
    }
    #[inline(always)]
    fn abs(self, a: float64x2_t) -> float64x2_t {
        unsafe { vabsq_f64(a) }
    }
    #[inline(always)]
    fn copysign(self, a: float64x2_t, s: float64x2_t) -> float64x2_t {
        // The sign bit from `s`, every other bit from `a`.
        unsafe { vbslq_f64(vdupq_n_u64(1 << 63), s, a) }
    }
    #[inline(always)]
    fn lt(self, a: float64x2_t, b: float64x2_t) -> uint64x2_t {
        unsafe { vcltq_f64(a, b) }
    }
    #[inline(always)]
    fn gt(self, a: float64x2_t, b: float64x2_t) -> uint64x2_t {
        unsafe { vcgtq_f64(a, b) }
    }
    #[inline(always)]
    fn le(self, a: float64x2_t, b: float64x2_t) -> uint64x2_t {
        unsafe { vcleq_f64(a, b) }
    }
    #[inline(always)]
    fn not_ge(self, a: float64x2_t, b: float64x2_t) -> uint64x2_t {
        not(unsafe { vcgeq_f64(a, b) })
    }
    #[inline(always)]
    fn ne(self, a: float64x2_t, b: float64x2_t) -> uint64x2_t {
        not(unsafe { vceqq_f64(a, b) })
    }
    #[inline(always)]
    fn nan(self, a: float64x2_t) -> uint64x2_t {
        not(unsafe { vceqq_f64(a, a) })
    }
    #[inline(always)]
    fn or(self, a: uint64x2_t, b: uint64x2_t) -> uint64x2_t {
        unsafe { vorrq_u64(a, b) }
    }
    #[inline(always)]
    fn select(self, m: uint64x2_t, a: float64x2_t, b: float64x2_t) -> float64x2_t {
        unsafe { vbslq_f64(m, a, b) }
    }
    #[inline(always)]
    fn bits(self, m: uint64x2_t) -> u8 {
        unsafe { (vgetq_lane_u64::<0>(m) & 1) as u8 | ((vgetq_lane_u64::<1>(m) & 1) as u8) << 1 }
    }
    #[inline(always)]
    unsafe fn load(self, p: *const f64) -> float64x2_t {
        // SAFETY: two readable values (caller).
        unsafe { vld1q_f64(p) }
    }
    #[inline(always)]
    fn store(self, to: &mut [f64; 2], v: float64x2_t) {
        unsafe { vst1q_f64(to.as_mut_ptr(), v) }
    }
    #[inline(always)]
    unsafe fn gather(self, p: [*const f64; 2]) -> float64x2_t {
        // SAFETY: each readable (caller).
        unsafe { vcombine_f64(vld1_f64(p[0]), vld1_f64(p[1])) }
    }
    #[inline(always)]
    unsafe fn gather2(self, p: [*const f64; 2]) -> (float64x2_t, float64x2_t) {
        // SAFETY: two readable values at each (caller).
        unsafe {
            let (a, b) = (vld1q_f64(p[0]), vld1q_f64(p[1]));
            (vzip1q_f64(a, b), vzip2q_f64(a, b))
        }
    }
    #[inline(always)]
    unsafe fn store_at(self, p: *mut f64, v: float64x2_t) {
        // SAFETY: two writable values (caller).
        unsafe { vst1q_f64(p, v) }
    }
    #[inline(always)]
    unsafe fn store2(self, p: *mut f64, a: float64x2_t, b: float64x2_t) {
        // SAFETY: four writable values (caller).
        unsafe {
            vst1q_f64(p, vzip1q_f64(a, b));
            vst1q_f64(p.add(2), vzip2q_f64(a, b));
        }
    }
}
