//! The pair loops (one thread's, each segment's on several, the semi-implicit update's chunks)
//! eight pairs at a time (AVX-512, chosen at run time), for one law with constant dashpots
//! (`LawTable::uniform`, the study's).
//!
//! Each lane does `PairPass::eval`'s operations in its order, and every one of them is an IEEE
//! operation that rounds the same in any width (Rust never fuses a multiply and an add), so the
//! forces, records and sums are bit-identical to the scalar loop's, which the tests check. What
//! stays scalar is what must happen in pair order: adding each pair's force into its discs, the
//! sums, and the records. A block with an index out of range or coincident centres is left to
//! the scalar loop, which reports or handles it.

use std::arch::x86_64::*;
use std::mem::{offset_of, size_of};

use super::{ForceSummary, PairDamping, PairForce, PairPass, PairRecord};
use crate::engine::contact::KernelParams;
use crate::engine::math::Vec2;
use crate::engine::team::CHUNK;

/// Pairs per block: one 512-bit register of `f64`.
const LANES: usize = 8;

/// Byte offsets into the particle arrays are 32-bit lanes: `x` and `v` are 16 bytes a disc.
const MAX_PARTICLES: usize = (i32::MAX as usize) / size_of::<Vec2>();

const _: () = assert!(CHUNK.is_multiple_of(LANES) && size_of::<Vec2>() == 16 && size_of::<PairRecord>() == 64);

/// Proof that this processor runs the lanes (AVX-512F): only `available` makes one, so a pass
/// holding it may call them.
#[derive(Clone, Copy, Debug)]
pub(super) struct Lanes(());

/// The lanes, if this processor runs them (checked once per evaluation: a cached load).
pub(super) fn available(particles: usize) -> Option<Lanes> {
    (particles <= MAX_PARTICLES && is_x86_feature_detected!("avx512f")).then_some(Lanes(()))
}

/// One block's per-lane results, stored for the scalar part (in pair order).
#[derive(Default)]
#[repr(C, align(64))]
struct Out {
    booked_n: [f64; LANES],
    booked_t: [f64; LANES],
    energy: [f64; LANES],
    on_j_x: [f64; LANES],
    on_j_y: [f64; LANES],
    torque_i: [f64; LANES],
    torque_j: [f64; LANES],
    normal_n: [f64; LANES],
    tangential_n: [f64; LANES],
    overlap: [f64; LANES],
    normal_x: [f64; LANES],
    normal_y: [f64; LANES],
    rate: [f64; LANES],
    slip: [f64; LANES],
    spring: [f64; LANES],
    smaller_r: [f64; LANES],
    /// The acting dashpots and lever arms (`PairDamping`; only when asked for).
    eta_n: [f64; LANES],
    eta_s: [f64; LANES],
    arm_i: [f64; LANES],
    arm_j: [f64; LANES],
}

/// Lane masks of one block.
struct Masks {
    /// The previous evaluation had the pair in contact (its force's work is booked).
    was_active: u8,
    /// ... and its tangential force was not zero.
    had_tangential: u8,
    /// The pair overlaps now.
    contact: u8,
    sliding: u8,
    /// `r(b) < r(a)`: b is the smaller disc.
    b_smaller: u8,
}

impl PairPass<'_> {
    /// `by_chunks` over blocks of eight pairs, with the law's coefficients `p`: sound for any
    /// pass, as `_lanes` proves the processor and the lengths are checked here.
    #[inline(always)]
    pub(super) fn by_chunks_lanes<const ADVANCE: bool, const DAMP: bool>(
        self,
        _lanes: Lanes,
        p: KernelParams,
        pairs: (&[u32], &[u32]),
        state: (&mut [PairRecord], &mut [f64]),
        take: impl FnMut(usize, usize, usize, PairForce, PairDamping),
    ) -> Vec<ForceSummary> {
        // The gathers index every per-particle array by the pair's particles, checked against x.
        let pass = self.checked();
        assert!(pass.x.len() <= MAX_PARTICLES);
        // SAFETY: a `Lanes` exists only where the processor has AVX-512F; the pass is checked.
        unsafe { pass.by_chunks_avx512::<ADVANCE, DAMP>(p, pairs, state, take) }
    }

    /// # Safety
    /// The processor must have AVX-512F, and the pass be `checked` with at most `MAX_PARTICLES`.
    #[target_feature(enable = "avx512f")]
    unsafe fn by_chunks_avx512<const ADVANCE: bool, const DAMP: bool>(
        self,
        p: KernelParams,
        (pi, pj): (&[u32], &[u32]),
        (record, spring): (&mut [PairRecord], &mut [f64]),
        mut take: impl FnMut(usize, usize, usize, PairForce, PairDamping),
    ) -> Vec<ForceSummary> {
        let npairs = pi.len();
        let (pj, record, spring) = (&pj[..npairs], &mut record[..npairs], &mut spring[..npairs]);
        let mut out = Out::default();
        let mut sums = Vec::with_capacity(npairs.div_ceil(CHUNK));
        for first in (0..npairs).step_by(CHUNK) {
            let end = (first + CHUNK).min(npairs);
            let mut sum = ForceSummary::default();
            let mut q = first;
            while q < end {
                let lanes = if q + LANES <= end {
                    // SAFETY: lanes q..q + 8 exist; the pass is checked (caller).
                    unsafe { self.block::<ADVANCE, DAMP>(&p, q, (pi, pj), record, spring, &mut out) }
                } else {
                    None
                };
                let Some(m) = lanes else {
                    // The scalar loop: the chunk's tail, or a block it must handle.
                    let stop = if q + LANES <= end { q + LANES } else { end };
                    for k in q..stop {
                        let (a, b) = (pi[k] as usize, pj[k] as usize);
                        let (pf, pd) = self.eval::<ADVANCE>(a, b, &mut record[k], &mut spring[k], &mut sum);
                        take(k, a, b, pf, pd);
                    }
                    q = stop;
                    continue;
                };
                for l in 0..LANES {
                    let k = q + l;
                    let bit = 1u8 << l;
                    let (a, b) = (pi[k] as usize, pj[k] as usize);
                    if ADVANCE && m.was_active & bit != 0 {
                        sum.dissipated_normal_j += out.booked_n[l];
                        if m.had_tangential & bit != 0 {
                            sum.dissipated_tangential_j -= out.booked_t[l];
                        }
                    }
                    if m.contact & bit != 0 {
                        spring[k] = out.spring[l];
                        record[k] = PairRecord {
                            normal_n: out.normal_n[l],
                            tangential_n: out.tangential_n[l],
                            overlap_m: out.overlap[l],
                            normal: Vec2::new(out.normal_x[l], out.normal_y[l]),
                            overlap_rate_m_s: out.rate[l],
                            slip_m_s: out.slip[l],
                            active: true,
                            sliding: m.sliding & bit != 0,
                        };
                        sum.dissipated_tangential_j -= out.energy[l];
                        let smaller = if m.b_smaller & bit != 0 { b } else { a };
                        sum.note_overlap(out.overlap[l], out.smaller_r[l], || self.ids[smaller]);
                    } else if m.was_active & bit != 0 {
                        record[k] = PairRecord::default();
                        spring[k] = 0.0;
                    }
                    let on_j = Vec2::new(out.on_j_x[l], out.on_j_y[l]);
                    let pd = match DAMP {
                        true => PairDamping {
                            eta_n: out.eta_n[l],
                            eta_s: out.eta_s[l],
                            arm_i_m: out.arm_i[l],
                            arm_j_m: out.arm_j[l],
                        },
                        false => PairDamping::default(),
                    };
                    take(k, a, b, PairForce { on_j, torque_i: out.torque_i[l], torque_j: out.torque_j[l] }, pd);
                }
                q += LANES;
            }
            sums.push(sum);
        }
        sums
    }

    /// Pairs `q..q + 8`: their forces, new records and springs and the work of their previous
    /// forces, into `out`; `None` (nothing computed) for the scalar loop to take them.
    ///
    /// # Safety
    /// AVX-512F; `q + 8 <= pi.len()`, and `pj`, `record` and `spring` at least as long; the
    /// pass is checked.
    #[target_feature(enable = "avx512f")]
    unsafe fn block<const ADVANCE: bool, const DAMP: bool>(
        &self,
        p: &KernelParams,
        q: usize,
        (pi, pj): (&[u32], &[u32]),
        record: &[PairRecord],
        spring: &[f64],
        out: &mut Out,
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
        for l in 0..LANES {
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
            let put = |to: &mut [f64; LANES], v: __m512d| _mm512_store_pd(to.as_mut_ptr(), v);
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::engine::contact::LawTable;
    use crate::engine::contact::{ContactLaw, Damping};
    use crate::engine::math::Rng;

    /// Discs crowded in a small box, so that most pairs overlap, some are apart and a few
    /// slide; two share a centre (its block is the scalar loop's). Pairs and previous records
    /// at random: contacts with and without a tangential force, pairs that were apart.
    struct Scene {
        x: Vec<Vec2>,
        v: Vec<Vec2>,
        w: Vec<f64>,
        r: Vec<f64>,
        inv_m: Vec<f64>,
        mat: Vec<u16>,
        ids: Vec<u64>,
        pi: Vec<u32>,
        pj: Vec<u32>,
        record: Vec<PairRecord>,
        spring: Vec<f64>,
    }

    fn scene(seed: u64) -> Scene {
        let mut rng = Rng::new(seed);
        let n = 300;
        let mut x: Vec<Vec2> = (0..n).map(|_| Vec2::new(rng.range(0.0, 0.03), rng.range(0.0, 0.03))).collect();
        x[8] = x[7];
        let v = (0..n).map(|_| Vec2::new(rng.range(-0.5, 0.5), rng.range(-0.5, 0.5))).collect();
        let w = (0..n).map(|_| rng.range(-20.0, 20.0)).collect();
        let r: Vec<f64> = (0..n).map(|_| rng.range(1.0e-3, 2.5e-3)).collect();
        let inv_m = r.iter().map(|r| 1.0 / (1900.0 * std::f64::consts::PI * r * r)).collect();
        // A chunk, then 4 blocks and a tail of 5: every path of the loop.
        let npairs = CHUNK + 4 * LANES + 5;
        let (mut pi, mut pj) = (Vec::new(), Vec::new());
        while pi.len() < npairs {
            let a = (rng.next_u64() % n as u64) as u32;
            let b = (rng.next_u64() % n as u64) as u32;
            if a != b && (x[a as usize] - x[b as usize]).norm() < 1.2 * (r[a as usize] + r[b as usize]) {
                pi.push(a);
                pj.push(b);
            }
        }
        (pi[100], pj[100]) = (7, 8);
        let record = (0..npairs)
            .map(|_| {
                if rng.uniform() < 0.2 {
                    return PairRecord::default();
                }
                let angle = rng.range(0.0, std::f64::consts::TAU);
                PairRecord {
                    normal_n: rng.range(0.0, 50.0),
                    tangential_n: if rng.uniform() < 0.3 { 0.0 } else { rng.range(-20.0, 20.0) },
                    overlap_m: rng.range(0.0, 1e-4),
                    normal: Vec2::new(angle.cos(), angle.sin()),
                    overlap_rate_m_s: rng.range(-0.3, 0.3),
                    slip_m_s: rng.range(-0.3, 0.3),
                    active: true,
                    sliding: rng.uniform() < 0.5,
                }
            })
            .collect();
        // Springs up to far beyond the Coulomb limit: many pairs slide.
        let spring = (0..npairs).map(|_| rng.range(-400.0, 400.0)).collect();
        let ids = (0..n as u64).map(|k| 1000 + k).collect();
        Scene { x, v, w, r, inv_m, mat: vec![0; n], ids, pi, pj, record, spring }
    }

    /// What one evaluation did, as exact text (`{:?}` of an `f64` tells every bit apart,
    /// the sign of zero included).
    fn run(s: &Scene, laws: &LawTable, advance: bool, lanes: Option<Lanes>) -> String {
        let pass = PairPass {
            x: &s.x,
            v: &s.v,
            w: &s.w,
            r: &s.r,
            inv_m: &s.inv_m,
            mat: &s.mat,
            ids: &s.ids,
            laws,
            uniform: laws.uniform(),
            lanes,
            spring_dt: 1e-6,
            kick_s: 1.1e-6,
        }
        .checked();
        let (mut record, mut spring) = (s.record.clone(), s.spring.clone());
        let mut taken = Vec::new();
        let take = |q, a, b, f, d| taken.push((q, a, b, f, d));
        let state = (&mut record[..], &mut spring[..]);
        let sums = match advance {
            true => pass.by_chunks::<true, true>((&s.pi, &s.pj), state, take),
            false => pass.by_chunks::<false, true>((&s.pi, &s.pj), state, take),
        };
        format!("{sums:?}\n{taken:?}\n{record:?}\n{spring:?}")
    }

    #[test]
    #[cfg_attr(not(host_has_avx512f), ignore = "needs AVX-512F, which this processor lacks (the lanes never run here)")]
    fn lanes_give_the_scalar_loops_bits() {
        let proof = available(1).expect("this processor has no AVX-512F: the lanes cannot be compared here");
        for (friction, tension) in [(0.5, false), (0.0, false), (0.5, true)] {
            let law = ContactLaw {
                normal_stiffness_n_m: 3.5e7,
                tangential_stiffness_n_m: 1.2e7,
                damping: Damping::Constant { normal_n_s_m: 2.7e3, tangential_n_s_m: 1.6e3 },
                friction,
                allow_tension: tension,
            };
            let laws = LawTable { n_materials: 1, laws: vec![law; 2] };
            for seed in 0..3 {
                let s = scene(seed);
                for advance in [true, false] {
                    let (scalar, lanes) = (run(&s, &laws, advance, None), run(&s, &laws, advance, Some(proof)));
                    assert!(scalar == lanes, "friction {friction}, tension {tension}, seed {seed}, advance {advance}");
                }
            }
        }
    }
}
