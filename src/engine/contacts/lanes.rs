//! The pair loops (one thread's, each segment's on several, the semi-implicit update's chunks)
//! several pairs at a time, for one law with constant dashpots (`LawTable::uniform`, the
//! study's): eight with AVX-512F, four with AVX2, two with aarch64's NEON, chosen at run time
//! (`engine::simd`: the widest this processor runs, or `CRUSHDEM_SIMD`'s).
//!
//! Each lane does `PairPass::eval`'s operations in its order, and every one of them is an IEEE
//! operation that rounds the same in any width (Rust never fuses a multiply and an add), so the
//! forces, records and sums are bit-identical to the scalar loop's, which the tests check. What
//! stays scalar is what must happen in pair order: adding each pair's force into its discs, the
//! sums, and the records. A block with an index out of range or coincident centres is left to
//! the scalar loop, which reports or handles it.
//!
//! The AVX2 and NEON blocks are one kernel (`block`) over the few operations of `simd::Wide`,
//! each form's written with its intrinsics; the AVX-512 block (`avx512`) is its own, with its
//! gathers and bit masks. One driver (`drive`) runs any of them.

#[cfg(target_arch = "x86_64")]
mod avx512;

use std::mem::{offset_of, size_of};

use super::{ForceSummary, PairDamping, PairForce, PairPass, PairRecord, Take};
use crate::engine::contact::KernelParams;
use crate::engine::math::Vec2;
#[cfg(target_arch = "x86_64")]
use crate::engine::simd::avx2;
#[cfg(target_arch = "aarch64")]
use crate::engine::simd::neon;
use crate::engine::simd::{Path, Wide};
use crate::engine::team::CHUNK;

const _: () = assert!(CHUNK.is_multiple_of(8) && size_of::<Vec2>() == 16);

/// The forms of the lanes compiled for this target (none off x86-64 and aarch64).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Form {
    #[cfg(target_arch = "x86_64")]
    Avx512,
    #[cfg(target_arch = "x86_64")]
    Avx2,
    #[cfg(target_arch = "aarch64")]
    Neon,
}

/// Proof that this processor runs a form of the lanes: only `Lanes::of` makes one (after
/// detecting the form's instructions), so a pass holding it may call them.
#[derive(Clone, Copy, Debug)]
pub(super) struct Lanes(Form);

impl Lanes {
    /// The lanes of form `path` for `particles` discs, if this processor runs them.
    pub(super) fn of(path: Path, particles: usize) -> Option<Lanes> {
        if !path.runs_here() {
            return None;
        }
        let _ = particles;
        let form = match path {
            #[cfg(target_arch = "x86_64")]
            Path::Avx512 if particles <= avx512::MAX_PARTICLES => Form::Avx512,
            #[cfg(target_arch = "x86_64")]
            Path::Avx2 => Form::Avx2,
            #[cfg(target_arch = "aarch64")]
            Path::Neon => Form::Neon,
            _ => return None,
        };
        Some(Lanes(form))
    }
}

/// The lanes this process runs (`engine::simd::path`), if any (a cached load per evaluation).
pub(super) fn available(particles: usize) -> Option<Lanes> {
    Lanes::of(crate::engine::simd::path(), particles)
}

/// One block's per-lane results, stored for the scalar part (in pair order).
#[repr(C, align(64))]
pub(super) struct Out<const N: usize> {
    booked_n: [f64; N],
    booked_t: [f64; N],
    energy: [f64; N],
    on_j_x: [f64; N],
    on_j_y: [f64; N],
    torque_i: [f64; N],
    torque_j: [f64; N],
    normal_n: [f64; N],
    tangential_n: [f64; N],
    overlap: [f64; N],
    normal_x: [f64; N],
    normal_y: [f64; N],
    rate: [f64; N],
    slip: [f64; N],
    spring: [f64; N],
    smaller_r: [f64; N],
    /// The acting dashpots and lever arms (only when asked for), then each side's shares
    /// (`PairDamping`: side i's in place of the acting ones, `Block::sides`).
    eta_n: [f64; N],
    eta_s: [f64; N],
    arm_i: [f64; N],
    arm_j: [f64; N],
    eta_n_j: [f64; N],
    eta_s_j: [f64; N],
}

impl<const N: usize> Out<N> {
    fn new() -> Self {
        let z = [0.0; N];
        Out {
            booked_n: z,
            booked_t: z,
            energy: z,
            on_j_x: z,
            on_j_y: z,
            torque_i: z,
            torque_j: z,
            normal_n: z,
            tangential_n: z,
            overlap: z,
            normal_x: z,
            normal_y: z,
            rate: z,
            slip: z,
            spring: z,
            smaller_r: z,
            eta_n: z,
            eta_s: z,
            arm_i: z,
            arm_j: z,
            eta_n_j: z,
            eta_s_j: z,
        }
    }
}

/// Lane masks of one block (bit l: lane l).
pub(super) struct Masks {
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

/// A block of `N` pairs: one form of the lanes.
pub(super) trait Block<const N: usize>: Copy {
    /// Pairs `q..q + N`: their forces, new records and springs and the work of their previous
    /// forces, into `out`; `None` (nothing computed) for the scalar loop to take them.
    ///
    /// # Safety
    /// The processor runs the form; `q + N <= pi.len()`, and `pj`, `record` and `spring` at
    /// least as long; the pass is checked.
    #[allow(clippy::too_many_arguments)]
    unsafe fn block<const ADVANCE: bool, const DAMP: bool>(
        self,
        pass: &PairPass<'_>,
        p: &KernelParams,
        q: usize,
        pairs: (&[u32], &[u32]),
        record: &[PairRecord],
        spring: &[f64],
        out: &mut Out<N>,
    ) -> Option<Masks>;

    /// After `block` gave `Some` with `DAMP`: each side's shares of the acting dashpots in
    /// `out` (`side_dashpots`).
    ///
    /// # Safety
    /// As `block`'s, and every particle index of pairs `q..q + N` is below the pass's count.
    unsafe fn sides(self, pass: &PairPass<'_>, q: usize, pairs: (&[u32], &[u32]), out: &mut Out<N>);
}

/// `PairDamping::sides` on the `N` lanes of `out`, `M` at a time: the acting dashpots
/// `out.eta_n`, `out.eta_s` become side i's shares, side j's go to `out.eta_n_j`, `out.eta_s_j`
/// (the same operations in the same order, lane by lane).
///
/// # Safety
/// The processor runs `w`'s form; `M` divides `N`; every particle index of pairs `q..q + N` is
/// below the length of `pass.inv_m` and `pass.inv_i`, and those pairs exist.
#[inline(always)]
pub(super) unsafe fn side_dashpots<W: Wide<M>, const M: usize, const N: usize>(
    w: W,
    pass: &PairPass<'_>,
    q: usize,
    (pi, pj): (&[u32], &[u32]),
    out: &mut Out<N>,
) {
    for h in (0..N).step_by(M) {
        // SAFETY (every unchecked read and gather): the pairs and their particles exist (caller).
        let lanes =
            |p: &[u32]| -> [usize; M] { std::array::from_fn(|l| unsafe { *p.get_unchecked(q + h + l) } as usize) };
        let (ia, ib) = (lanes(pi), lanes(pj));
        let at = |s: &[f64], k: &[usize; M]| unsafe { w.gather(k.map(|k| s.as_ptr().add(k))) };
        let (ma, mb, ja, jb) = (at(pass.inv_m, &ia), at(pass.inv_m, &ib), at(pass.inv_i, &ia), at(pass.inv_i, &ib));
        let get = |a: &[f64; N]| unsafe { w.load(a.as_ptr().add(h)) };
        let (eta_n, eta_s, arm_i, arm_j) = (get(&out.eta_n), get(&out.eta_s), get(&out.arm_i), get(&out.arm_j));
        // `mobility`, then `share` for each side.
        let (gt_a, gt_b) = (w.add(ma, w.mul(w.mul(arm_i, arm_i), ja)), w.add(mb, w.mul(w.mul(arm_j, arm_j), jb)));
        let (gn, gt) = (w.add(ma, mb), w.add(gt_a, gt_b));
        let (en, es) = (w.mul(eta_n, gn), w.mul(eta_s, gt));
        let put = |a: &mut [f64; N], v| w.store((&mut a[h..h + M]).try_into().expect("M lanes"), v);
        put(&mut out.eta_n, w.div(en, ma));
        put(&mut out.eta_s, w.div(es, gt_a));
        put(&mut out.eta_n_j, w.div(en, mb));
        put(&mut out.eta_s_j, w.div(es, gt_b));
    }
}

/// Offsets of a `Vec2`'s and a `PairRecord`'s fields, in `f64`s.
const VX: usize = offset_of!(Vec2, x) / 8;
const VY: usize = offset_of!(Vec2, y) / 8;
const R_NORMAL_N: usize = offset_of!(PairRecord, normal_n) / 8;
const R_TANGENTIAL_N: usize = offset_of!(PairRecord, tangential_n) / 8;
const R_OVERLAP: usize = offset_of!(PairRecord, overlap_m) / 8;
const R_NX: usize = (offset_of!(PairRecord, normal) + offset_of!(Vec2, x)) / 8;
const R_NY: usize = (offset_of!(PairRecord, normal) + offset_of!(Vec2, y)) / 8;
const R_RATE: usize = offset_of!(PairRecord, overlap_rate_m_s) / 8;
const R_SLIP: usize = offset_of!(PairRecord, slip_m_s) / 8;

/// Lane l: fields `i` and `j` (in `f64`s) of the array at `base[l]`, as two vectors — in one pair
/// of loads per lane where they are adjacent (the layout the compiler chose says).
///
/// # Safety
/// Both fields of every `base[l]` are readable `f64`s.
#[inline(always)]
unsafe fn fields<W: Wide<N>, const N: usize>(w: W, base: [*const f64; N], i: usize, j: usize) -> (W::F, W::F) {
    // SAFETY (all three): the fields are readable (caller).
    unsafe {
        if j == i + 1 {
            w.gather2(base.map(|b| b.add(i)))
        } else if i == j + 1 {
            let (b, a) = w.gather2(base.map(|b| b.add(j)));
            (a, b)
        } else {
            (w.gather(base.map(|b| b.add(i))), w.gather(base.map(|b| b.add(j))))
        }
    }
}

/// The AVX2 and NEON block: `PairPass::eval` on `N` pairs at once, operation for operation.
impl<W: Wide<N>, const N: usize> Block<N> for W {
    #[inline(always)]
    unsafe fn block<const ADVANCE: bool, const DAMP: bool>(
        self,
        pass: &PairPass<'_>,
        p: &KernelParams,
        q: usize,
        (pi, pj): (&[u32], &[u32]),
        record: &[PairRecord],
        spring: &[f64],
        out: &mut Out<N>,
    ) -> Option<Masks> {
        let w = self;
        let n = pass.x.len();
        // SAFETY (the unchecked reads): lanes q..q + N of the pair arrays exist (caller).
        let (ia, ib): ([usize; N], [usize; N]) = unsafe {
            (
                std::array::from_fn(|l| *pi.get_unchecked(q + l) as usize),
                std::array::from_fn(|l| *pj.get_unchecked(q + l) as usize),
            )
        };
        if !(0..N).all(|l| ia[l] < n && ib[l] < n) {
            return None;
        }
        // SAFETY (every gather below): each index is below n, the length of every particle
        // array (`checked`), and record q + l exists for every lane (caller).
        let at = |s: &[f64], k: &[usize; N]| k.map(|k| unsafe { s.as_ptr().add(k) });
        let at2 = |s: &[Vec2], k: &[usize; N]| k.map(|k| unsafe { s.as_ptr().add(k) } as *const f64);
        let (x, v) = (pass.x, pass.v);
        let ((xax, xay), (xbx, xby)) = unsafe { (fields(w, at2(x, &ia), VX, VY), fields(w, at2(x, &ib), VX, VY)) };
        let (dx, dy) = (w.sub(xbx, xax), w.sub(xby, xay));
        let (ra, rb) = unsafe { (w.gather(at(pass.r, &ia)), w.gather(at(pass.r, &ib))) };
        let dist2 = w.add(w.mul(dx, dx), w.mul(dy, dy));
        let rsum = w.add(ra, rb);
        let touches = w.not_ge(dist2, w.mul(rsum, rsum));
        let contact = w.bits(touches);
        let zero = w.splat(0.0);
        let degenerate = w.bits(w.or(w.le(dist2, zero), w.nan(dist2)));
        if contact & degenerate != 0 {
            return None;
        }
        let ((vax, vay), (vbx, vby)) = unsafe { (fields(w, at2(v, &ia), VX, VY), fields(w, at2(v, &ib), VX, VY)) };
        let (wa, wb) = unsafe { (w.gather(at(pass.w, &ia)), w.gather(at(pass.w, &ib))) };
        let (dvx, dvy) = (w.sub(vbx, vax), w.sub(vby, vay));
        let half = w.splat(0.5);
        let (kn, kick) = (w.splat(p.kn), w.splat(pass.kick_s));

        // The previous force's work over the step (see `eval`); a contact that ended is
        // cleared whether or not the evaluation follows a step.
        let mut was_active = 0u8;
        for l in 0..N {
            // SAFETY: record q + l exists (caller).
            was_active |= (unsafe { record.get_unchecked(q + l) }.active as u8) << l;
        }
        let mut had_tangential = 0u8;
        if ADVANCE && was_active != 0 {
            let rec: [*const f64; N] = std::array::from_fn(|l| unsafe { record.as_ptr().add(q + l) } as *const f64);
            let ((pnx, pny), (pnn, ptn), (prate, pslip)) = unsafe {
                (fields(w, rec, R_NX, R_NY), fields(w, rec, R_NORMAL_N, R_TANGENTIAL_N), fields(w, rec, R_RATE, R_SLIP))
            };
            let pov = unsafe { w.gather(rec.map(|r| r.add(R_OVERLAP))) };
            let rate = w.neg(w.add(w.mul(dvx, pnx), w.mul(dvy, pny)));
            let damping_n = w.sub(pnn, w.mul(kn, pov));
            let booked_n = w.mul(w.mul(w.mul(damping_n, half), w.add(prate, rate)), kick);
            let half_overlap = w.mul(half, pov);
            let (arm_i, arm_j) = (w.sub(ra, half_overlap), w.sub(rb, half_overlap));
            let along = w.add(w.mul(dvx, w.neg(pny)), w.mul(dvy, pnx));
            let slip = w.sub(along, w.add(w.mul(wa, arm_i), w.mul(wb, arm_j)));
            let booked_t = w.mul(w.mul(w.mul(ptn, half), w.add(pslip, slip)), kick);
            had_tangential = w.bits(w.ne(ptn, zero)) & was_active;
            w.store(&mut out.booked_n, booked_n);
            w.store(&mut out.booked_t, booked_t);
        }

        // The geometry and the kernel (`disc_disc`, `linear_spring_dashpot`).
        let dist = w.sqrt(dist2);
        let inv = w.div(w.splat(1.0), dist);
        let (nx, ny) = (w.mul(dx, inv), w.mul(dy, inv));
        let overlap = w.sub(rsum, dist);
        let half_overlap = w.mul(half, overlap);
        let (arm1, arm2) = (w.sub(ra, half_overlap), w.sub(rb, half_overlap));
        let (tx, ty) = (w.neg(ny), nx);
        let rate = w.neg(w.add(w.mul(dvx, nx), w.mul(dvy, ny)));
        let along = w.add(w.mul(dvx, tx), w.mul(dvy, ty));
        let slip = w.sub(along, w.add(w.mul(wa, arm1), w.mul(wb, arm2)));
        let elastic = w.mul(kn, overlap);
        let mut normal_n = w.add(elastic, w.mul(w.splat(p.eta_n), rate));
        let mut eta_n = w.splat(p.eta_n);
        if !p.allow_tension {
            let pulls = w.lt(normal_n, zero);
            normal_n = w.select(pulls, zero, normal_n);
            eta_n = w.select(pulls, zero, eta_n);
        }
        let (tangential_n, spring_n, energy, sliding, eta_s) = if p.mu == 0.0 {
            (zero, zero, zero, 0u8, zero)
        } else {
            // SAFETY: springs q..q + N exist (caller).
            let s0 = unsafe { w.load(spring.as_ptr().add(q)) };
            let dt = w.splat(pass.spring_dt);
            let trial = w.sub(s0, w.mul(w.mul(w.splat(p.ks), slip), dt));
            let limit = w.mul(w.splat(p.mu), elastic);
            let sliding = w.gt(w.abs(trial), limit);
            let capped = w.copysign(limit, trial);
            let stick_t = w.sub(trial, w.mul(w.splat(p.eta_s), slip));
            let slide_e = w.div(w.sub(w.mul(capped, capped), w.mul(s0, s0)), w.splat(2.0 * p.ks));
            let stick_e = w.mul(w.mul(w.mul(w.splat(-0.5), slip), dt), w.add(trial, s0));
            (
                w.select(sliding, capped, stick_t),
                w.select(sliding, capped, trial),
                w.select(sliding, slide_e, stick_e),
                w.bits(sliding) & contact,
                w.select(sliding, zero, w.splat(p.eta_s)),
            )
        };
        // A pair apart exerts no force (`PairForce::default()`).
        let touching = |v| w.select(touches, v, zero);
        let on_j_x = w.add(w.mul(nx, normal_n), w.mul(tx, tangential_n));
        let on_j_y = w.add(w.mul(ny, normal_n), w.mul(ty, tangential_n));
        let torque_i = w.mul(w.neg(arm1), tangential_n);
        let torque_j = w.mul(w.neg(arm2), tangential_n);
        let b_smaller = w.lt(rb, ra);
        w.store(&mut out.on_j_x, touching(on_j_x));
        w.store(&mut out.on_j_y, touching(on_j_y));
        w.store(&mut out.torque_i, touching(torque_i));
        w.store(&mut out.torque_j, touching(torque_j));
        w.store(&mut out.energy, energy);
        w.store(&mut out.normal_n, normal_n);
        w.store(&mut out.tangential_n, tangential_n);
        w.store(&mut out.overlap, overlap);
        w.store(&mut out.normal_x, nx);
        w.store(&mut out.normal_y, ny);
        w.store(&mut out.rate, rate);
        w.store(&mut out.slip, slip);
        w.store(&mut out.spring, spring_n);
        w.store(&mut out.smaller_r, w.select(b_smaller, rb, ra));
        if DAMP {
            // A pair apart has none (`PairDamping::default()`).
            w.store(&mut out.eta_n, touching(eta_n));
            w.store(&mut out.eta_s, touching(eta_s));
            w.store(&mut out.arm_i, touching(arm1));
            w.store(&mut out.arm_j, touching(arm2));
        }
        Some(Masks { was_active, had_tangential, contact, sliding, b_smaller: w.bits(b_smaller) })
    }

    #[inline(always)]
    unsafe fn sides(self, pass: &PairPass<'_>, q: usize, pairs: (&[u32], &[u32]), out: &mut Out<N>) {
        // SAFETY: the caller's contract.
        unsafe { side_dashpots::<W, N, N>(self, pass, q, pairs, out) }
    }
}

impl PairPass<'_> {
    /// `by_chunks` over blocks of the lanes' width, with the law's coefficients `p`: sound for
    /// any pass, as `lanes` proves the processor and the lengths are checked here.
    #[inline(always)]
    pub(super) fn by_chunks_lanes<const ADVANCE: bool, const DAMP: bool>(
        self,
        lanes: Lanes,
        p: KernelParams,
        pairs: (&[u32], &[u32]),
        state: (&mut [PairRecord], &mut [f64]),
        take: impl Take,
    ) -> Vec<ForceSummary> {
        // The blocks index every per-particle array by the pair's particles, checked against x.
        let pass = self.checked();
        match lanes.0 {
            #[cfg(target_arch = "x86_64")]
            Form::Avx512 => {
                assert!(pass.x.len() <= avx512::MAX_PARTICLES);
                // SAFETY: a `Lanes` of this form exists only where the processor has AVX-512F.
                unsafe { pass.by_chunks_avx512::<ADVANCE, DAMP>(p, pairs, state, take) }
            }
            // SAFETY: a `Lanes` of this form exists only where the processor has AVX2.
            #[cfg(target_arch = "x86_64")]
            Form::Avx2 => unsafe { pass.by_chunks_avx2::<ADVANCE, DAMP>(p, pairs, state, take) },
            #[cfg(target_arch = "aarch64")]
            Form::Neon => pass.by_chunks_neon::<ADVANCE, DAMP>(p, pairs, state, take),
        }
    }

    /// # Safety
    /// The processor must have AVX-512F, and the pass be `checked` with at most
    /// `avx512::MAX_PARTICLES`.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx512f")]
    unsafe fn by_chunks_avx512<const ADVANCE: bool, const DAMP: bool>(
        self,
        p: KernelParams,
        pairs: (&[u32], &[u32]),
        state: (&mut [PairRecord], &mut [f64]),
        take: impl Take,
    ) -> Vec<ForceSummary> {
        // SAFETY: the processor has AVX-512F (caller), which the block's token says.
        unsafe { self.drive::<8, ADVANCE, DAMP>(avx512::Avx512(()), p, pairs, state, take) }
    }

    /// # Safety
    /// The processor must have AVX2, and the pass be `checked`.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    unsafe fn by_chunks_avx2<const ADVANCE: bool, const DAMP: bool>(
        self,
        p: KernelParams,
        pairs: (&[u32], &[u32]),
        state: (&mut [PairRecord], &mut [f64]),
        take: impl Take,
    ) -> Vec<ForceSummary> {
        // SAFETY: the processor has AVX2 (caller), which the token says.
        unsafe { self.drive::<4, ADVANCE, DAMP>(avx2::Avx2::new_unchecked(), p, pairs, state, take) }
    }

    /// NEON is part of aarch64: every such processor runs it. The pass must be `checked`.
    #[cfg(target_arch = "aarch64")]
    fn by_chunks_neon<const ADVANCE: bool, const DAMP: bool>(
        self,
        p: KernelParams,
        pairs: (&[u32], &[u32]),
        state: (&mut [PairRecord], &mut [f64]),
        take: impl Take,
    ) -> Vec<ForceSummary> {
        // SAFETY: the pass is checked (caller); NEON is part of the target.
        unsafe { self.drive::<2, ADVANCE, DAMP>(neon::Neon::new(), p, pairs, state, take) }
    }

    /// `by_chunks` over blocks of `N` pairs computed by `block`, each pair then taken in pair
    /// order by the scalar part (the chunk's tail, and any block `block` refuses, by `eval`).
    ///
    /// # Safety
    /// The processor runs `block`'s form, and the pass is `checked`.
    #[inline(always)]
    unsafe fn drive<const N: usize, const ADVANCE: bool, const DAMP: bool>(
        self,
        block: impl Block<N>,
        p: KernelParams,
        (pi, pj): (&[u32], &[u32]),
        (record, spring): (&mut [PairRecord], &mut [f64]),
        mut take: impl Take,
    ) -> Vec<ForceSummary> {
        let npairs = pi.len();
        let (pj, record, spring) = (&pj[..npairs], &mut record[..npairs], &mut spring[..npairs]);
        let mut out = Out::<N>::new();
        let mut sums = Vec::with_capacity(npairs.div_ceil(CHUNK));
        for first in (0..npairs).step_by(CHUNK) {
            let end = (first + CHUNK).min(npairs);
            let mut sum = ForceSummary::default();
            let mut q = first;
            while q < end {
                let lanes = if q + N <= end {
                    // SAFETY: lanes q..q + N exist; the processor runs the form and the pass
                    // is checked (caller).
                    unsafe { block.block::<ADVANCE, DAMP>(&self, &p, q, (pi, pj), record, spring, &mut out) }
                } else {
                    None
                };
                let Some(m) = lanes else {
                    // The scalar loop: the chunk's tail, or a block it must handle.
                    let stop = if q + N <= end { q + N } else { end };
                    for k in q..stop {
                        let (a, b) = (pi[k] as usize, pj[k] as usize);
                        let (pf, pd) = self.eval::<ADVANCE, DAMP>(a, b, &mut record[k], &mut spring[k], &mut sum);
                        let rec = &record[k];
                        take.take(k, a, b, pf, pd, rec.active.then_some(rec.normal));
                    }
                    q = stop;
                    continue;
                };
                if DAMP {
                    // SAFETY: `block` checked every index of these pairs (it gave `Some`).
                    unsafe { block.sides(&self, q, (pi, pj), &mut out) };
                }
                for l in 0..N {
                    let k = q + l;
                    let bit = 1u8 << l;
                    let (a, b) = (pi[k] as usize, pj[k] as usize);
                    if ADVANCE && m.was_active & bit != 0 {
                        sum.dissipated_normal_j += out.booked_n[l];
                        if m.had_tangential & bit != 0 {
                            sum.dissipated_tangential_j -= out.booked_t[l];
                        }
                    }
                    let normal = Vec2::new(out.normal_x[l], out.normal_y[l]);
                    if m.contact & bit != 0 {
                        spring[k] = out.spring[l];
                        record[k] = PairRecord {
                            normal_n: out.normal_n[l],
                            tangential_n: out.tangential_n[l],
                            overlap_m: out.overlap[l],
                            normal,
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
                            eta_n_i: out.eta_n[l],
                            eta_s_i: out.eta_s[l],
                            eta_n_j: out.eta_n_j[l],
                            eta_s_j: out.eta_s_j[l],
                            arm_i_m: out.arm_i[l],
                            arm_j_m: out.arm_j[l],
                        },
                        false => PairDamping::default(),
                    };
                    let pf = PairForce { on_j, torque_i: out.torque_i[l], torque_j: out.torque_j[l] };
                    take.take(k, a, b, pf, pd, (m.contact & bit != 0).then_some(normal));
                }
                q += N;
            }
            sums.push(sum);
        }
        sums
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
        // A chunk, then 37 pairs: blocks and a tail of every width (every path of the loop).
        let npairs = CHUNK + 37;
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
            inv_i: &s.inv_m,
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
        let take = |q, a, b, f, d, normal: Option<Vec2>| taken.push((q, a, b, f, d, normal));
        let state = (&mut record[..], &mut spring[..]);
        let sums = match advance {
            true => pass.by_chunks::<true, true>((&s.pi, &s.pj), state, take),
            false => pass.by_chunks::<false, true>((&s.pi, &s.pj), state, take),
        };
        format!("{sums:?}\n{taken:?}\n{record:?}\n{spring:?}")
    }

    /// Every form of the lanes this processor runs (the widest too, as `auto` picks it).
    fn forms_here() -> Vec<(Path, Lanes)> {
        Path::ALL.into_iter().filter_map(|p| Lanes::of(p, 1).map(|l| (p, l))).collect()
    }

    #[test]
    #[cfg_attr(
        not(host_has_lanes),
        ignore = "needs AVX2, AVX-512F or NEON, which this processor lacks (the lanes never run here)"
    )]
    fn lanes_give_the_scalar_loops_bits() {
        let forms = forms_here();
        assert!(!forms.is_empty(), "this processor runs no form of the lanes: they cannot be compared here");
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
                    let scalar = run(&s, &laws, advance, None);
                    for &(path, proof) in &forms {
                        let lanes = run(&s, &laws, advance, Some(proof));
                        assert!(
                            scalar == lanes,
                            "{path}: friction {friction}, tension {tension}, seed {seed}, advance {advance}"
                        );
                    }
                }
            }
        }
    }

    #[test]
    fn the_forms_compiled_for_this_target_are_the_ones_it_may_run() {
        let here: Vec<Path> = forms_here().into_iter().map(|(p, _)| p).collect();
        #[cfg(target_arch = "x86_64")]
        assert!(here.iter().all(|p| [Path::Avx2, Path::Avx512].contains(p)), "{here:?}");
        #[cfg(target_arch = "aarch64")]
        assert_eq!(here, [Path::Neon]);
        assert!(Lanes::of(Path::Scalar, 1).is_none());
        // The widest form runs by default wherever one does.
        assert_eq!(available(1).is_some(), crate::engine::simd::path() != Path::Scalar);
    }
}
