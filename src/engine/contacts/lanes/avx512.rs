//! The lanes' block eight pairs at a time with AVX-512F (one 512-bit register of `f64`): the
//! index check and the gathers in 32-bit lanes, masks as bits.

use std::arch::x86_64::*;
use std::mem::{offset_of, size_of};

use super::{Block, Masks, Out};
use crate::engine::contact::KernelParams;
use crate::engine::contacts::{PairPass, PairRecord};
use crate::engine::math::Vec2;

/// Byte offsets into the particle arrays are 32-bit lanes: `x` and `v` are 16 bytes a disc.
pub(super) const MAX_PARTICLES: usize = (i32::MAX as usize) / size_of::<Vec2>();

const _: () = assert!(size_of::<Vec2>() == 16 && size_of::<PairRecord>() == 64);

/// The AVX-512F block: made only where the processor has AVX-512F (`Lanes::of`).
#[derive(Clone, Copy, Debug)]
pub(super) struct Avx512(pub(super) ());

impl Block<8> for Avx512 {
    #[inline(always)]
    unsafe fn block<const ADVANCE: bool, const DAMP: bool>(
        self,
        pass: &PairPass<'_>,
        p: &KernelParams,
        q: usize,
        pairs: (&[u32], &[u32]),
        record: &[PairRecord],
        spring: &[f64],
        out: &mut Out<8>,
    ) -> Option<Masks> {
        // SAFETY: the caller's contract, and n ≤ MAX_PARTICLES (`by_chunks_lanes` checks it).
        unsafe { pass.block_avx512::<ADVANCE, DAMP>(p, q, pairs, record, spring, out) }
    }

    /// Four lanes at a time with AVX2, which every AVX-512F processor has (`avx512f` implies it).
    #[inline(always)]
    unsafe fn sides(self, pass: &PairPass<'_>, q: usize, pairs: (&[u32], &[u32]), out: &mut Out<8>) {
        // SAFETY: the caller's contract; AVX2 as said.
        unsafe {
            super::side_dashpots::<_, 4, 8>(crate::engine::simd::avx2::Avx2::new_unchecked(), pass, q, pairs, out)
        }
    }
}

impl PairPass<'_> {
    /// Pairs `q..q + 8`: their forces, new records and springs and the work of their previous
    /// forces, into `out`; `None` (nothing computed) for the scalar loop to take them.
    ///
    /// # Safety
    /// AVX-512F; `q + 8 <= pi.len()`, and `pj`, `record` and `spring` at least as long; the
    /// pass is checked, with at most `MAX_PARTICLES` particles.
    #[target_feature(enable = "avx512f")]
    unsafe fn block_avx512<const ADVANCE: bool, const DAMP: bool>(
        &self,
        p: &KernelParams,
        q: usize,
        (pi, pj): (&[u32], &[u32]),
        record: &[PairRecord],
        spring: &[f64],
        out: &mut Out<8>,
    ) -> Option<Masks> {
        let n = self.x.len();
        // SAFETY (all the unaligned loads and gathers below): lanes q..q + 8 of the pair arrays
        // exist (caller); every particle index is checked against n here, n ≤ MAX_PARTICLES
        // keeps the byte offsets in i32, and every particle array has length n (`checked`).
        let ia = unsafe { _mm256_loadu_si256(pi.as_ptr().add(q) as *const __m256i) };
        let ib = unsafe { _mm256_loadu_si256(pj.as_ptr().add(q) as *const __m256i) };
        let last = _mm256_set1_epi32(n.checked_sub(1)? as i32);
        let hi = _mm256_max_epu32(ia, ib);
        if _mm256_movemask_epi8(_mm256_cmpeq_epi32(_mm256_min_epu32(hi, last), hi)) != -1 {
            return None;
        }
        let (a16, b16) = (_mm256_slli_epi32::<4>(ia), _mm256_slli_epi32::<4>(ib));
        let (a8, b8) = (_mm256_slli_epi32::<3>(ia), _mm256_slli_epi32::<3>(ib));
        let vec2 = |s: &[Vec2], at: __m256i| {
            let base = s.as_ptr() as *const u8;
            unsafe {
                (
                    _mm512_i32gather_pd::<1>(at, base.add(offset_of!(Vec2, x)) as *const f64),
                    _mm512_i32gather_pd::<1>(at, base.add(offset_of!(Vec2, y)) as *const f64),
                )
            }
        };
        let scalar = |s: &[f64], at: __m256i| unsafe { _mm512_i32gather_pd::<1>(at, s.as_ptr()) };
        let (xax, xay) = vec2(self.x, a16);
        let (xbx, xby) = vec2(self.x, b16);
        let (dx, dy) = (_mm512_sub_pd(xbx, xax), _mm512_sub_pd(xby, xay));
        let (ra, rb) = (scalar(self.r, a8), scalar(self.r, b8));
        let dist2 = _mm512_add_pd(_mm512_mul_pd(dx, dx), _mm512_mul_pd(dy, dy));
        let rsum = _mm512_add_pd(ra, rb);
        let contact = _mm512_cmp_pd_mask::<_CMP_NGE_UQ>(dist2, _mm512_mul_pd(rsum, rsum));
        let degenerate = _mm512_cmp_pd_mask::<_CMP_LE_OQ>(dist2, _mm512_setzero_pd())
            | _mm512_cmp_pd_mask::<_CMP_UNORD_Q>(dist2, dist2);
        if contact & degenerate != 0 {
            return None;
        }
        let (vax, vay) = vec2(self.v, a16);
        let (vbx, vby) = vec2(self.v, b16);
        let (wa, wb) = (scalar(self.w, a8), scalar(self.w, b8));
        let (dvx, dvy) = (_mm512_sub_pd(vbx, vax), _mm512_sub_pd(vby, vay));
        let sign = _mm512_set1_epi64(i64::MIN);
        let neg = |x: __m512d| _mm512_castsi512_pd(_mm512_xor_si512(_mm512_castpd_si512(x), sign));
        let half = _mm512_set1_pd(0.5);
        let (kn, kick) = (_mm512_set1_pd(p.kn), _mm512_set1_pd(self.kick_s));

        // The previous force's work over the step (see `eval`); a contact that ended is
        // cleared whether or not the evaluation follows a step.
        let mut was_active = 0u8;
        for l in 0..8 {
            was_active |= (record[q + l].active as u8) << l;
        }
        let mut had_tangential = 0u8;
        if ADVANCE && was_active != 0 {
            let base = unsafe { record.as_ptr().add(q) } as *const u8;
            let rows = _mm256_mullo_epi32(_mm256_setr_epi32(0, 1, 2, 3, 4, 5, 6, 7), _mm256_set1_epi32(64));
            let field = |off: usize| unsafe { _mm512_i32gather_pd::<1>(rows, base.add(off) as *const f64) };
            let normal = offset_of!(PairRecord, normal);
            let (pnx, pny) = (field(normal + offset_of!(Vec2, x)), field(normal + offset_of!(Vec2, y)));
            let pov = field(offset_of!(PairRecord, overlap_m));
            let pnn = field(offset_of!(PairRecord, normal_n));
            let ptn = field(offset_of!(PairRecord, tangential_n));
            let prate = field(offset_of!(PairRecord, overlap_rate_m_s));
            let pslip = field(offset_of!(PairRecord, slip_m_s));
            let rate = neg(_mm512_add_pd(_mm512_mul_pd(dvx, pnx), _mm512_mul_pd(dvy, pny)));
            let damping_n = _mm512_sub_pd(pnn, _mm512_mul_pd(kn, pov));
            let booked_n =
                _mm512_mul_pd(_mm512_mul_pd(_mm512_mul_pd(damping_n, half), _mm512_add_pd(prate, rate)), kick);
            let half_overlap = _mm512_mul_pd(half, pov);
            let (arm_i, arm_j) = (_mm512_sub_pd(ra, half_overlap), _mm512_sub_pd(rb, half_overlap));
            let along = _mm512_add_pd(_mm512_mul_pd(dvx, neg(pny)), _mm512_mul_pd(dvy, pnx));
            let slip = _mm512_sub_pd(along, _mm512_add_pd(_mm512_mul_pd(wa, arm_i), _mm512_mul_pd(wb, arm_j)));
            let booked_t = _mm512_mul_pd(_mm512_mul_pd(_mm512_mul_pd(ptn, half), _mm512_add_pd(pslip, slip)), kick);
            had_tangential = _mm512_cmp_pd_mask::<_CMP_NEQ_UQ>(ptn, _mm512_setzero_pd()) & was_active;
            unsafe {
                _mm512_store_pd(out.booked_n.as_mut_ptr(), booked_n);
                _mm512_store_pd(out.booked_t.as_mut_ptr(), booked_t);
            }
        }

        // The geometry and the kernel (`disc_disc`, `linear_spring_dashpot`).
        let dist = _mm512_sqrt_pd(dist2);
        let inv = _mm512_div_pd(_mm512_set1_pd(1.0), dist);
        let (nx, ny) = (_mm512_mul_pd(dx, inv), _mm512_mul_pd(dy, inv));
        let overlap = _mm512_sub_pd(rsum, dist);
        let half_overlap = _mm512_mul_pd(half, overlap);
        let (arm1, arm2) = (_mm512_sub_pd(ra, half_overlap), _mm512_sub_pd(rb, half_overlap));
        let (tx, ty) = (neg(ny), nx);
        let rate = neg(_mm512_add_pd(_mm512_mul_pd(dvx, nx), _mm512_mul_pd(dvy, ny)));
        let along = _mm512_add_pd(_mm512_mul_pd(dvx, tx), _mm512_mul_pd(dvy, ty));
        let slip = _mm512_sub_pd(along, _mm512_add_pd(_mm512_mul_pd(wa, arm1), _mm512_mul_pd(wb, arm2)));
        let elastic = _mm512_mul_pd(kn, overlap);
        let mut normal_n = _mm512_add_pd(elastic, _mm512_mul_pd(_mm512_set1_pd(p.eta_n), rate));
        let mut eta_n = _mm512_set1_pd(p.eta_n);
        if !p.allow_tension {
            let pulls = _mm512_cmp_pd_mask::<_CMP_LT_OQ>(normal_n, _mm512_setzero_pd());
            normal_n = _mm512_mask_blend_pd(pulls, normal_n, _mm512_setzero_pd());
            eta_n = _mm512_mask_blend_pd(pulls, eta_n, _mm512_setzero_pd());
        }
        let zero = _mm512_setzero_pd();
        let (tangential_n, spring_n, energy, sliding, eta_s) = if p.mu == 0.0 {
            (zero, zero, zero, 0u8, zero)
        } else {
            let s0 = unsafe { _mm512_loadu_pd(spring.as_ptr().add(q)) };
            let dt = _mm512_set1_pd(self.spring_dt);
            let trial = _mm512_sub_pd(s0, _mm512_mul_pd(_mm512_mul_pd(_mm512_set1_pd(p.ks), slip), dt));
            let limit = _mm512_mul_pd(_mm512_set1_pd(p.mu), elastic);
            let magnitude = _mm512_castsi512_pd(_mm512_andnot_si512(sign, _mm512_castpd_si512(trial)));
            let sliding = _mm512_cmp_pd_mask::<_CMP_GT_OQ>(magnitude, limit);
            let capped = _mm512_castsi512_pd(_mm512_or_si512(
                _mm512_andnot_si512(sign, _mm512_castpd_si512(limit)),
                _mm512_and_si512(sign, _mm512_castpd_si512(trial)),
            ));
            let stick_t = _mm512_sub_pd(trial, _mm512_mul_pd(_mm512_set1_pd(p.eta_s), slip));
            let slide_e = _mm512_div_pd(
                _mm512_sub_pd(_mm512_mul_pd(capped, capped), _mm512_mul_pd(s0, s0)),
                _mm512_set1_pd(2.0 * p.ks),
            );
            let stick_e =
                _mm512_mul_pd(_mm512_mul_pd(_mm512_mul_pd(_mm512_set1_pd(-0.5), slip), dt), _mm512_add_pd(trial, s0));
            (
                _mm512_mask_blend_pd(sliding, stick_t, capped),
                _mm512_mask_blend_pd(sliding, trial, capped),
                _mm512_mask_blend_pd(sliding, stick_e, slide_e),
                sliding & contact,
                _mm512_mask_blend_pd(sliding, _mm512_set1_pd(p.eta_s), zero),
            )
        };
        // A pair apart exerts no force (`PairForce::default()`).
        let on_j_x = _mm512_add_pd(_mm512_mul_pd(nx, normal_n), _mm512_mul_pd(tx, tangential_n));
        let on_j_y = _mm512_add_pd(_mm512_mul_pd(ny, normal_n), _mm512_mul_pd(ty, tangential_n));
        let torque_i = _mm512_mul_pd(neg(arm1), tangential_n);
        let torque_j = _mm512_mul_pd(neg(arm2), tangential_n);
        let b_smaller = _mm512_cmp_pd_mask::<_CMP_LT_OQ>(rb, ra);
        unsafe {
            let put = |to: &mut [f64; 8], v: __m512d| _mm512_store_pd(to.as_mut_ptr(), v);
            put(&mut out.on_j_x, _mm512_maskz_mov_pd(contact, on_j_x));
            put(&mut out.on_j_y, _mm512_maskz_mov_pd(contact, on_j_y));
            put(&mut out.torque_i, _mm512_maskz_mov_pd(contact, torque_i));
            put(&mut out.torque_j, _mm512_maskz_mov_pd(contact, torque_j));
            put(&mut out.energy, energy);
            put(&mut out.normal_n, normal_n);
            put(&mut out.tangential_n, tangential_n);
            put(&mut out.overlap, overlap);
            put(&mut out.normal_x, nx);
            put(&mut out.normal_y, ny);
            put(&mut out.rate, rate);
            put(&mut out.slip, slip);
            put(&mut out.spring, spring_n);
            put(&mut out.smaller_r, _mm512_mask_blend_pd(b_smaller, ra, rb));
            if DAMP {
                // A pair apart has none (`PairDamping::default()`).
                put(&mut out.eta_n, _mm512_maskz_mov_pd(contact, eta_n));
                put(&mut out.eta_s, _mm512_maskz_mov_pd(contact, eta_s));
                put(&mut out.arm_i, _mm512_maskz_mov_pd(contact, arm1));
                put(&mut out.arm_j, _mm512_maskz_mov_pd(contact, arm2));
            }
        }
        Some(Masks { was_active, had_tangential, contact, sliding, b_smaller })
    }
}
