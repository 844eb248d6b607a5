//! The contact store: the Verlet list with tangential history, per-contact results, and
//! the fixed-order force evaluation.
//!
//! Determinism: every pair's force is computed independently, and each particle adds its pairs'
//! forces in pair order, then its wall pairs, whichever loop computes them: on one thread the
//! pair loop adds straight into both discs; on several (explicit dashpots) each contiguous pair
//! segment adds straight into the discs it owns (`owners`) and the discs near a cut sum their
//! pairs from a per-pair buffer through the CSR index built at the rebuild; the semi-implicit
//! update sums every disc that way. The wall pairs are a task of their own beside the pairs'
//! (they write no particle's sums) and are added into the discs after all pairs. Per-chunk
//! sums are reduced in chunk order. No float is ever added in thread order, so the result is
//! bit-identical for any thread count. The pair loops may compute several pairs at a time
//! (`lanes`), with the scalar loop's bits, and still add them one pair at a time.

use std::collections::HashMap;
use std::sync::atomic::{AtomicU64, Ordering};

use crate::engine::boundary::Walls;
use crate::engine::contact::{linear_spring_dashpot, KernelInput, KernelOutput, KernelParams, LawTable};
use crate::engine::geometry::{disc_disc, disc_segment, ContactGeometry};
use crate::engine::integrate::{Dashpot, SelfDamping};
use crate::engine::math::Vec2;
use crate::engine::neighbor::{candidate_pairs, wall_candidates, Grid};
use crate::engine::owners::{Segments, SharedBuffer, SharedSums};
use crate::engine::particles::Particles;
use crate::engine::team::CHUNK;

mod lanes;

/// What the force on a pair does to its two bodies (hot: read by the gather).
#[derive(serde::Serialize, serde::Deserialize, Clone, Copy, Debug, Default, PartialEq)]
pub struct PairForce {
    /// Force on body 2 (j, or the wall); body 1 gets the opposite.
    pub on_j: Vec2,
    pub torque_i: f64,
    pub torque_j: f64,
}

/// The contact as the log and the measurements see it, and what the next evaluation books the
/// work of its force from: 64 bytes, one cache line (the lever arm and the dashpot's force
/// follow from the overlap: `arm_i_m`, `damping_n`).
#[derive(serde::Serialize, serde::Deserialize, Clone, Copy, Debug, Default, PartialEq)]
pub struct PairRecord {
    pub normal_n: f64,
    pub tangential_n: f64,
    pub overlap_m: f64,
    /// Unit normal from body 1 to body 2.
    pub normal: Vec2,
    /// The lagged overlap rate the normal force was computed with: the next evaluation books
    /// the dashpot's work with the mid-step rate, second order in Δt.
    pub overlap_rate_m_s: f64,
    /// The lagged slip rate `tangential_n` was computed with, for the same booking.
    pub slip_m_s: f64,
    pub active: bool,
    pub sliding: bool,
}

impl PairRecord {
    /// Force on body 2 (body 1 gets the opposite): the sum the evaluation made, redone from
    /// the record with the same operations, so bit-identical to what the particles felt.
    #[inline]
    pub fn on_j(&self) -> Vec2 {
        self.normal * self.normal_n + self.normal.perp() * self.tangential_n
    }
    /// Lever arm of either disc (radius `radius_m`): centre to contact point along the normal,
    /// the contact point in the middle of the overlap (`geometry`).
    #[inline(always)]
    pub fn arm_m(&self, radius_m: f64) -> f64 {
        radius_m - 0.5 * self.overlap_m
    }
    /// The non-elastic part of the normal force (dashpot, or the no-tension clip) under normal
    /// stiffness `kn_n_m`: the kernel's `damping_n`, by the same operations.
    #[inline(always)]
    pub fn damping_n(&self, kn_n_m: f64) -> f64 {
        self.normal_n - kn_n_m * self.overlap_m
    }
    /// The record of an active contact from its geometry, the kernel's output and the lagged
    /// rates the kernel was given.
    #[inline(always)]
    fn new(g: &ContactGeometry, out: &KernelOutput, overlap_rate_m_s: f64, slip_m_s: f64) -> PairRecord {
        PairRecord {
            normal_n: out.normal_n,
            tangential_n: out.tangential_n,
            overlap_m: g.overlap_m,
            normal: g.normal,
            overlap_rate_m_s,
            slip_m_s,
            active: true,
            sliding: out.sliding,
        }
    }
}

/// A contact's dashpots as each side takes them into its own dashpot matrix (`add_dashpots`),
/// and both lever arms: what the semi-implicit update builds the matrices from. Side i's
/// normal share is `η_n (g_i + g_j) / g_i` (`share`, g the sides' `mobility`; a wall's is zero),
/// side j's likewise: then the contact's own relative rate takes the backward-Euler step
/// `u' = u / (1 + h η (g_i + g_j))` — L-stable, so a stiff dashpot stops a pair instead of
/// reversing it (unscaled, the pair would get the trapezoidal `(1 − hc)/(1 + hc)`, which rebounds
/// at large hc). Computed where the pair is evaluated (the lanes divide several at a time).
#[derive(serde::Serialize, serde::Deserialize, Clone, Copy, Debug, Default, PartialEq)]
pub struct PairDamping {
    pub eta_n_i: f64,
    pub eta_s_i: f64,
    pub eta_n_j: f64,
    pub eta_s_j: f64,
    pub arm_i_m: f64,
    pub arm_j_m: f64,
}

impl PairDamping {
    /// The shares of the acting dashpots `eta_n`, `eta_s` of a contact between sides with lever
    /// arms `arm_i_m`, `arm_j_m` and inverse masses and inertias `i`, `j` (the lanes do these
    /// operations in this order).
    #[inline(always)]
    fn sides(eta_n: f64, eta_s: f64, (arm_i_m, arm_j_m): (f64, f64), i: (f64, f64), j: (f64, f64)) -> PairDamping {
        let (gi, gj) = (mobility(i.0, i.1, arm_i_m), mobility(j.0, j.1, arm_j_m));
        PairDamping {
            eta_n_i: share(eta_n, gi.0, gj.0),
            eta_s_i: share(eta_s, gi.1, gj.1),
            eta_n_j: share(eta_n, gj.0, gi.0),
            eta_s_j: share(eta_s, gj.1, gi.1),
            arm_i_m,
            arm_j_m,
        }
    }

    /// Side j's share (else side i's, a wall pair's only side) and its signed lever arm, as
    /// `add_dashpots` takes them: side j's arm enters negated (the slip rate's gradient).
    #[inline(always)]
    fn side(&self, j: bool) -> ((f64, f64), f64) {
        match j {
            false => ((self.eta_n_i, self.eta_s_i), self.arm_i_m),
            true => ((self.eta_n_j, self.eta_s_j), -self.arm_j_m),
        }
    }

    /// A disc–wall contact's: the wall's mobilities are zero, and it has no matrix of its own.
    #[inline(always)]
    fn wall(eta_n: f64, eta_s: f64, arm_m: f64, (inv_m, inv_i): (f64, f64)) -> PairDamping {
        let g = mobility(inv_m, inv_i, arm_m);
        PairDamping {
            eta_n_i: share(eta_n, g.0, 0.0),
            eta_s_i: share(eta_s, g.1, 0.0),
            arm_i_m: arm_m,
            ..PairDamping::default()
        }
    }
}

/// Empties `v` for `n` new items with a little headroom, giving back a capacity far above it:
/// the pair buffers are refilled at every rebuild, and doubling growth would otherwise leave
/// them up to twice the size they need (memory per particle is a target).
fn refill<T>(v: &mut Vec<T>, n: usize) {
    v.clear();
    let want = n + n / 16 + 16;
    if v.capacity() > want + n / 4 {
        v.shrink_to(want);
    }
    v.reserve_exact(want);
}

/// Sizes `v` to `n` items without rewriting those it keeps (whose values the caller does not
/// read), with `refill`'s headroom and cap.
fn resize_uncleared<T: Clone + Default>(v: &mut Vec<T>, n: usize) {
    v.truncate(n);
    let want = n + n / 16 + 16;
    if v.capacity() > want + n / 4 {
        v.shrink_to(want);
    }
    v.reserve_exact(want - v.len());
    v.resize(n, T::default());
}

/// Pairs per task of a rebuild's history merge.
const MERGE_BLOCK: usize = 4096;

/// The step a force evaluation follows: the drift `dt_s` (the tangential springs' increment)
/// and the span `kick_s` of the kick before it (the dissipation's booking); `forces_cleared`:
/// the kick left every particle's force and torque at zero (and semi-implicit, every dashpot
/// matrix it had), so the evaluation need not.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Advance {
    pub dt_s: f64,
    pub kick_s: f64,
    pub forces_cleared: bool,
}

/// Sums over one force evaluation, reduced in a fixed order.
#[derive(serde::Serialize, serde::Deserialize, Clone, Copy, Debug, Default, PartialEq)]
pub struct ForceSummary {
    pub dissipated_normal_j: f64,
    pub dissipated_tangential_j: f64,
    /// Largest overlap / smaller radius, and the id of that smaller disc.
    pub max_overlap_ratio: f64,
    pub max_overlap_particle: u64,
}

impl ForceSummary {
    /// Takes a pair's overlap `overlap_m` over the smaller radius `smaller_r_m` (a wall pair's:
    /// its disc's) as the largest ratio if it is, `id` naming that disc; the pair loops call it
    /// in pair order, the wall pairs in theirs.
    #[inline(always)]
    fn note_overlap(&mut self, overlap_m: f64, smaller_r_m: f64, id: impl FnOnce() -> u64) {
        // Divide only for a likely new maximum (the margin covers the product's rounding).
        if overlap_m >= self.max_overlap_ratio * smaller_r_m * (1.0 - 1e-12) {
            let ratio = overlap_m / smaller_r_m;
            if ratio > self.max_overlap_ratio {
                self.max_overlap_ratio = ratio;
                self.max_overlap_particle = id();
            }
        }
    }

    /// Books the work the previous evaluation's force did over the kick just taken (span
    /// `kick_s`), from its record `prev` under normal stiffness `kn_n_m`: the dashpot's with the
    /// mean of the overlap rates before and after the kick, the tangential force's (if any)
    /// likewise with the slip rates. `dv` is body 2's velocity relative to body 1, `spin()` the
    /// bodies' spin at the contact in the last evaluation's geometry (`ω_i R_i + ω_j R_j`; a
    /// wall does not spin). The one place both pair loops and the wall pairs book it (the lanes
    /// do its operations in its order).
    #[inline(always)]
    fn book(&mut self, prev: &PairRecord, kn_n_m: f64, dv: Vec2, spin: impl FnOnce() -> f64, kick_s: f64) {
        let rate = -dv.dot(prev.normal);
        let damping_n = prev.damping_n(kn_n_m);
        self.dissipated_normal_j += damping_n * 0.5 * (prev.overlap_rate_m_s + rate) * kick_s;
        if prev.tangential_n != 0.0 {
            let slip = dv.dot(prev.normal.perp()) - spin();
            self.dissipated_tangential_j -= prev.tangential_n * 0.5 * (prev.slip_m_s + slip) * kick_s;
        }
    }

    fn merge(mut self, o: ForceSummary) -> ForceSummary {
        self.dissipated_normal_j += o.dissipated_normal_j;
        self.dissipated_tangential_j += o.dissipated_tangential_j;
        if o.max_overlap_ratio > self.max_overlap_ratio {
            self.max_overlap_ratio = o.max_overlap_ratio;
            self.max_overlap_particle = o.max_overlap_particle;
        }
        self
    }
}

/// What one evaluation's pair loop reads besides the pair's own state: the particle arrays,
/// all of one length (`checked` makes sure; `eval` relies on it), and the step.
#[derive(Clone, Copy)]
struct PairPass<'a> {
    x: &'a [Vec2],
    v: &'a [Vec2],
    w: &'a [f64],
    r: &'a [f64],
    inv_m: &'a [f64],
    /// Inverse moments of inertia: only the semi-implicit dashpots' scaling reads them.
    inv_i: &'a [f64],
    mat: &'a [u16],
    ids: &'a [u64],
    laws: &'a LawTable,
    /// The law's coefficients when no pair can differ (`LawTable::uniform`).
    uniform: Option<KernelParams>,
    /// The pair loops may run several pairs at a time (`lanes`): the processor has the lanes,
    /// the law is uniform, and the store does not ask for the scalar loop.
    lanes: Option<lanes::Lanes>,
    /// The springs' increment and the kick's span (zero when the evaluation does not follow a
    /// step: the pair loops' `ADVANCE`, compiled for each case).
    spring_dt: f64,
    kick_s: f64,
}

/// The disc–wall pairs and their state, for `PairPass::walls`.
struct WallState<'a> {
    wi: &'a [u32],
    wseg: &'a [u32],
    record: &'a mut [PairRecord],
    spring: &'a mut [f64],
    force: &'a mut [PairForce],
    damp: &'a mut [PairDamping],
}

/// One task of a multi-thread evaluation: a share of the pairs, or all the wall pairs.
enum Task<'a, P> {
    Pairs(P),
    Walls(WallState<'a>, &'a mut Walls),
}

/// What a pair loop does with each pair, in pair order: `take(q, a, b, force, dashpots, normal)`,
/// `normal` the contact's unit normal (`None`: the pair is apart).
/// A closure, or a type whose `take` is `#[inline(always)]`: a closure too large for the
/// inliner is called once per pair, and compiled without the lanes' instruction set.
trait Take {
    fn take(&mut self, q: usize, a: usize, b: usize, force: PairForce, damping: PairDamping, normal: Option<Vec2>);
}

impl<F: FnMut(usize, usize, usize, PairForce, PairDamping, Option<Vec2>)> Take for F {
    #[inline(always)]
    fn take(&mut self, q: usize, a: usize, b: usize, force: PairForce, damping: PairDamping, normal: Option<Vec2>) {
        self(q, a, b, force, damping, normal)
    }
}

/// A pair's force and torques added into its two particles' sums.
///
/// # Safety
/// `a` and `b` are below both slices' length.
#[inline(always)]
unsafe fn add_force(f: &mut [Vec2], tq: &mut [f64], a: usize, b: usize, pf: &PairForce) {
    // SAFETY: a, b in range (caller).
    unsafe {
        *f.get_unchecked_mut(a) -= pf.on_j;
        *tq.get_unchecked_mut(a) += pf.torque_i;
        *f.get_unchecked_mut(b) += pf.on_j;
        *tq.get_unchecked_mut(b) += pf.torque_j;
    }
}

/// `PairPass::sum_damped_into`'s `Take`: each pair's force and torques into its particles'
/// sums, and an active contact's dashpots into their own dashpot matrices.
struct DampedSums<'s> {
    f: &'s mut [Vec2],
    tq: &'s mut [f64],
    d: &'s mut [SelfDamping],
}

impl Take for DampedSums<'_> {
    #[inline(always)]
    fn take(&mut self, _: usize, a: usize, b: usize, pf: PairForce, pd: PairDamping, normal: Option<Vec2>) {
        let Self { f, tq, d } = self;
        // SAFETY: a, b < n, the length of every slice here (`by_chunks`, `sum_damped_into`).
        unsafe {
            add_force(f, tq, a, b, &pf);
            if let Some(normal) = normal {
                add_dashpots(d.get_unchecked_mut(a), normal, pd.side(false));
                add_dashpots(d.get_unchecked_mut(b), normal, pd.side(true));
            }
        }
    }
}

/// A segment task's `Take` (`PairPass::segment`): each pair's force, and under the semi-implicit
/// update (`DAMP`) an active contact's dashpots (`DampedSums`'s terms), added into the sides the
/// segment owns; a pair with a side it does not own also goes into the per-pair buffers, which
/// that side's gather reads (`LateSums`). In a `WHOLE` chunk the segment owns every side; else
/// each pair's bit of `interior` says whether it owns both (then no owner is looked up).
struct SegmentSums<'s, const WHOLE: bool, const DAMP: bool> {
    s: u32,
    out: &'s SharedSums<'s>,
    owner: &'s [u32],
    interior: &'s [u64],
    force: &'s mut [PairForce],
    pdamp: &'s mut [PairDamping],
}

impl<const WHOLE: bool, const DAMP: bool> Take for SegmentSums<'_, WHOLE, DAMP> {
    #[inline(always)]
    fn take(&mut self, q: usize, a: usize, b: usize, pf: PairForce, pd: PairDamping, normal: Option<Vec2>) {
        // SAFETY (every unchecked access): q < the chunk's length, that of `force` and `pdamp`,
        // and q / 64 < interior's; a, b < n, the length of `owner` and the
        // sums (`by_chunks`). This task runs segment s, the only one that adds into what s owns.
        let (own_a, own_b) = if WHOLE || unsafe { at(self.interior, q / 64) } >> (q % 64) & 1 != 0 {
            (true, true)
        } else {
            unsafe { (at(self.owner, a) == self.s, at(self.owner, b) == self.s) }
        };
        let out = self.out;
        unsafe {
            if own_a {
                out.add(a, -pf.on_j, pf.torque_i);
            }
            if own_b {
                out.add(b, pf.on_j, pf.torque_j);
            }
            if let (true, Some(normal)) = (DAMP, normal) {
                if own_a {
                    out.damping(a, |d| add_dashpots(d, normal, pd.side(false)));
                }
                if own_b {
                    out.damping(b, |d| add_dashpots(d, normal, pd.side(true)));
                }
            }
            if !(own_a && own_b) {
                *self.force.get_unchecked_mut(q) = pf;
                if DAMP {
                    *self.pdamp.get_unchecked_mut(q) = pd;
                }
            }
        }
    }
}

/// The force and torque on a particle from its CSR entries `own`, in their order: its pairs
/// (entry `2q` as pair q's first particle, `2q + 1` as its second), then its wall pairs (entry
/// `npairs2 + k`), read through `pair(q)` and `wall(k)`; `each(e)` after each entry (the
/// semi-implicit update's dashpots, in the same pass). The one place these additions are
/// written, so every way of summing a particle adds the same terms in the same order.
#[inline(always)]
fn gather_forces(
    own: &[u32],
    npairs2: u32,
    (pair, wall): (impl Fn(usize) -> PairForce, impl Fn(usize) -> PairForce),
    mut each: impl FnMut(u32),
) -> (Vec2, f64) {
    let (mut f, mut tq) = (Vec2::ZERO, 0.0);
    for &e in own {
        if e < npairs2 {
            let pf = pair((e >> 1) as usize);
            if e & 1 == 0 {
                f -= pf.on_j;
                tq += pf.torque_i;
            } else {
                f += pf.on_j;
                tq += pf.torque_j;
            }
        } else {
            let pf = wall((e - npairs2) as usize);
            f -= pf.on_j;
            tq += pf.torque_i;
        }
        each(e);
    }
    (f, tq)
}

/// A side's mobilities along a contact's normal and slip rates, `(1/m, 1/m + R²/I)`: what the
/// semi-implicit dashpots are scaled by (`PairDamping`).
#[inline(always)]
fn mobility(inv_m: f64, inv_i: f64, arm_m: f64) -> (f64, f64) {
    (inv_m, inv_m + arm_m * arm_m * inv_i)
}

/// A side's share `eta (g_own + g_other) / g_own` of a dashpot `eta` (`PairDamping`).
#[inline(always)]
fn share(eta: f64, own: f64, other: f64) -> f64 {
    eta * (own + other) / own
}

/// Adds one side's share `(eta_n, eta_s)` of an active contact's dashpots with its signed lever
/// arm `arm_m` (`PairDamping::side`; unit normal `normal`) to that side's own dashpot matrix `s`:
/// the slip rate's gradient in this particle's (v, ω) is ∓(t, R_i) on side i and ±(t, −R_j) on
/// side j, and only its outer product matters. The one place these terms are written, so the
/// gather and the one-thread pair loop add the same bits.
#[inline(always)]
fn add_dashpots(s: &mut SelfDamping, normal: Vec2, ((eta_n, eta_s), arm_m): ((f64, f64), f64)) {
    s.add(normal, eta_n, normal.perp(), arm_m, eta_s);
}

/// `s[k]` without a bounds check (the pair loop's were ~5 % of its instructions: one check per
/// pair now covers them all).
///
/// # Safety
/// `k < s.len()`.
#[inline(always)]
unsafe fn at<T: Copy>(s: &[T], k: usize) -> T {
    debug_assert!(k < s.len());
    // SAFETY: `k < s.len()` (the contract).
    unsafe { *s.get_unchecked(k) }
}

impl<'a> PairPass<'a> {
    /// The pass, once its per-particle arrays are checked to be of one length (what `eval`'s
    /// one index check relies on).
    fn checked(self) -> Self {
        let n = self.x.len();
        let lengths = [
            self.v.len(),
            self.w.len(),
            self.r.len(),
            self.inv_m.len(),
            self.inv_i.len(),
            self.mat.len(),
            self.ids.len(),
        ];
        assert!(lengths.iter().all(|&l| l == n), "particle arrays of different lengths: {n} and {lengths:?}");
        self
    }

    /// The pairs `(pi[q], pj[q])` with their records and springs, in pair order, each pair's
    /// force and dashpots handed to `take(q, a, b, force, dashpots, normal)` (`Take`), with `q` below `pi.len()`
    /// and `a`, `b` below the particle count (both loops check every pair's indices first); the
    /// sums per `CHUNK` pairs, as the parallel loop makes them. The dashpots are the pair's own
    /// only with `DAMP` (the semi-implicit update's), otherwise the default. Inlined into its
    /// callers, which are functions of their own taking the pass by value: every length and
    /// coefficient then stays a value (a closure run by the team, or a reference, sees them as
    /// loads, and the index checks stay).
    #[inline(always)]
    fn by_chunks<const ADVANCE: bool, const DAMP: bool>(
        self,
        pairs: (&[u32], &[u32]),
        state: (&mut [PairRecord], &mut [f64]),
        take: impl FnMut(usize, usize, usize, PairForce, PairDamping, Option<Vec2>),
    ) -> Vec<ForceSummary> {
        self.by_chunks_with::<ADVANCE, DAMP>(pairs, state, take)
    }

    /// `by_chunks` handing each pair to a `Take`.
    #[inline(always)]
    fn by_chunks_with<const ADVANCE: bool, const DAMP: bool>(
        self,
        pairs: (&[u32], &[u32]),
        state: (&mut [PairRecord], &mut [f64]),
        take: impl Take,
    ) -> Vec<ForceSummary> {
        if let (Some(proof), Some(params)) = (self.lanes, self.uniform) {
            return self.by_chunks_lanes::<ADVANCE, DAMP>(proof, params, pairs, state, take);
        }
        self.by_chunks_scalar::<ADVANCE, DAMP>(pairs, state, take)
    }

    /// `by_chunks` one pair at a time.
    #[inline(always)]
    fn by_chunks_scalar<const ADVANCE: bool, const DAMP: bool>(
        self,
        (pi, pj): (&[u32], &[u32]),
        (record, spring): (&mut [PairRecord], &mut [f64]),
        mut take: impl Take,
    ) -> Vec<ForceSummary> {
        let npairs = pi.len();
        let (pj, record, spring) = (&pj[..npairs], &mut record[..npairs], &mut spring[..npairs]);
        let mut sums = Vec::with_capacity(npairs.div_ceil(CHUNK));
        for first in (0..npairs).step_by(CHUNK) {
            let mut sum = ForceSummary::default();
            for q in first..(first + CHUNK).min(npairs) {
                let (a, b) = (pi[q] as usize, pj[q] as usize);
                let (pf, pd) = self.eval::<ADVANCE, DAMP>(a, b, &mut record[q], &mut spring[q], &mut sum);
                let rec = &record[q];
                take.take(q, a, b, pf, pd, rec.active.then_some(rec.normal));
            }
            sums.push(sum);
        }
        sums
    }

    /// One thread: each pair's force added straight into the particles' forces and torques.
    #[inline(never)]
    fn sum_into<const ADVANCE: bool>(
        self,
        pairs: (&[u32], &[u32]),
        state: (&mut [PairRecord], &mut [f64]),
        (f, tq): (&mut [Vec2], &mut [f64]),
    ) -> Vec<ForceSummary> {
        let n = self.x.len();
        let (f, tq) = (&mut f[..n], &mut tq[..n]);
        self.by_chunks::<ADVANCE, false>(pairs, state, |_, a, b, pf, _, _| {
            // SAFETY: a, b < n (`by_chunks`; the lanes check them where the compiler cannot see).
            unsafe {
                *f.get_unchecked_mut(a) -= pf.on_j;
                *tq.get_unchecked_mut(a) += pf.torque_i;
                *f.get_unchecked_mut(b) += pf.on_j;
                *tq.get_unchecked_mut(b) += pf.torque_j;
            }
        })
    }

    /// One thread, semi-implicit dashpots: `sum_into`, and each contact's dashpots added into
    /// its two particles' own dashpot matrices `d`, in pair order.
    #[inline(never)]
    fn sum_damped_into<const ADVANCE: bool>(
        self,
        pairs: (&[u32], &[u32]),
        state: (&mut [PairRecord], &mut [f64]),
        (f, tq, d): (&mut [Vec2], &mut [f64], &mut [SelfDamping]),
    ) -> Vec<ForceSummary> {
        let n = self.x.len();
        let (f, tq, d) = (&mut f[..n], &mut tq[..n], &mut d[..n]);
        self.by_chunks_with::<ADVANCE, true>(pairs, state, DampedSums { f, tq, d })
    }

    /// Segment `s`'s pairs: each pair's force (and under the semi-implicit update, `DAMP`, its
    /// dashpots) added straight into those of its particles that `s` owns, and into the per-pair
    /// buffers when one of them is not (a segment starts at a chunk); `interior` is the
    /// segment's words of `Segments::interior`, `whole` its chunks' flags of `Segments::whole`.
    /// A whole chunk (most) adds every pair as one thread does, without looking at the bits
    /// (they were ≈ 4 % of the segment path's time per pair).
    #[inline(never)]
    #[allow(clippy::too_many_arguments)]
    fn segment<const ADVANCE: bool, const DAMP: bool>(
        self,
        s: u32,
        (pi, pj): (&[u32], &[u32]),
        (record, spring): (&mut [PairRecord], &mut [f64]),
        (force, pdamp): (&mut [PairForce], &mut [PairDamping]),
        (owner, interior, whole): (&[u32], &[u64], &[bool]),
        out: &SharedSums<'_>,
    ) -> Vec<ForceSummary> {
        let npairs = pi.len();
        let (pj, record, spring, force, pdamp) =
            (&pj[..npairs], &mut record[..npairs], &mut spring[..npairs], &mut force[..npairs], &mut pdamp[..npairs]);
        let owner = &owner[..self.x.len()];
        let mut sums = Vec::with_capacity(npairs.div_ceil(CHUNK));
        for (c, first) in (0..npairs).step_by(CHUNK).enumerate() {
            let end = (first + CHUNK).min(npairs);
            let pairs = (&pi[first..end], &pj[first..end]);
            let state = (&mut record[first..end], &mut spring[first..end]);
            let (force, pdamp) = (&mut force[first..end], &mut pdamp[first..end]);
            let interior = &interior[first / 64..end.div_ceil(64)];
            let chunk = if whole[c] {
                let take = SegmentSums::<true, DAMP> { s, out, owner, interior, force, pdamp };
                self.by_chunks_with::<ADVANCE, DAMP>(pairs, state, take)
            } else {
                let take = SegmentSums::<false, DAMP> { s, out, owner, interior, force, pdamp };
                self.mixed_chunk::<ADVANCE, DAMP>(pairs, state, take)
            };
            sums.extend(chunk);
        }
        sums
    }

    /// One chunk of `segment` with pairs of particles it does not own (a function of its own:
    /// the whole chunks' loop stays small).
    #[inline(never)]
    fn mixed_chunk<const ADVANCE: bool, const DAMP: bool>(
        self,
        pairs: (&[u32], &[u32]),
        state: (&mut [PairRecord], &mut [f64]),
        take: SegmentSums<'_, false, DAMP>,
    ) -> Vec<ForceSummary> {
        self.by_chunks_with::<ADVANCE, DAMP>(pairs, state, take)
    }

    /// Every disc–wall pair (few): each pair's force into `force[k]`, summed into the particles
    /// after the pairs, and (`implicit`) its dashpots into `damp[k]`; the wall groups' force and
    /// contact sums. On several threads, a task of its own beside the pairs' (it writes no
    /// particle's sums).
    fn walls(self, (advance, implicit): (bool, bool), state: WallState, walls: &mut Walls) -> ForceSummary {
        let (x, v, spin, r, inv_m, inv_i, mat, ids) =
            (self.x, self.v, self.w, self.r, self.inv_m, self.inv_i, self.mat, self.ids);
        let WallState { wi, wseg, record, spring, force, damp } = state;
        let mut sum = ForceSummary::default();
        for g in &mut walls.groups {
            g.force_n = Vec2::ZERO;
            g.contact_stiffness_n_m = 0.0;
            g.contact_damping_n_s_m = 0.0;
            g.contact_count = 0;
        }
        for k in 0..wi.len() {
            let a = wi[k] as usize;
            let seg = walls.segments[wseg[k] as usize];
            let group = &mut walls.groups[seg.group as usize];
            let params = match self.uniform {
                Some(params) => params,
                None => self.laws.wall(mat[a], group.material).resolve_with(|| 1.0 / inv_m[a]),
            };
            let prev = &record[k];
            if advance && prev.active {
                sum.book(prev, params.kn, group.velocity_m_s - v[a], || spin[a] * prev.arm_m(r[a]), self.kick_s);
            }
            let Some(g) = disc_segment(x[a], r[a], seg.a, seg.b) else {
                force[k] = PairForce::default();
                record[k] = PairRecord::default();
                spring[k] = 0.0;
                if implicit {
                    damp[k] = PairDamping::default();
                }
                continue;
            };
            let dv = group.velocity_m_s - v[a];
            let t = g.normal.perp();
            let rate = -dv.dot(g.normal);
            let slip = dv.dot(t) - spin[a] * g.arm1_m;
            let input = KernelInput {
                overlap_m: g.overlap_m,
                overlap_rate_m_s: rate,
                slip_m_s: slip,
                spring_n: spring[k],
                dt_s: self.spring_dt,
            };
            let out = linear_spring_dashpot(&input, &params);
            spring[k] = out.spring_n;
            let on_wall = g.normal * out.normal_n + t * out.tangential_n;
            force[k] = PairForce { on_j: on_wall, torque_i: -g.arm1_m * out.tangential_n, torque_j: 0.0 };
            record[k] = PairRecord::new(&g, &out, rate, slip);
            if implicit {
                damp[k] = PairDamping::wall(out.eta_n_eff, out.eta_s_eff, g.arm1_m, (inv_m[a], inv_i[a]));
            }
            group.force_n += on_wall;
            group.contact_stiffness_n_m += params.kn;
            group.contact_damping_n_s_m += params.eta_n;
            group.contact_count += 1;
            sum.dissipated_tangential_j -= out.spring_energy_change_j;
            sum.note_overlap(g.overlap_m, r[a], || ids[a]);
        }
        sum
    }

    /// Books the work the previous force did over the step just taken, then evaluates the
    /// pair `(a, b)` at the current positions: updates its record, spring and the sums, and
    /// returns the force (zero for a pair apart) and with `DAMP` its dashpots' shares.
    #[inline(always)]
    fn eval<const ADVANCE: bool, const DAMP: bool>(
        &self,
        a: usize,
        b: usize,
        record: &mut PairRecord,
        spring: &mut f64,
        sum: &mut ForceSummary,
    ) -> (PairForce, PairDamping) {
        // The one check of both indices: every per-particle array has this length (`checked`).
        let n = self.x.len();
        assert!(a < n && b < n, "pair ({a}, {b}) outside the {n} particles");
        // SAFETY (every `at` below): k is a or b, both < n, and every per-particle array is n long
        // (`checked`); the closures are called with nothing else.
        let (x, v, w, r) = unsafe { (|k| at(self.x, k), |k| at(self.v, k), |k| at(self.w, k), |k| at(self.r, k)) };
        let params = match self.uniform {
            Some(k) => k,
            None => {
                // SAFETY: as above.
                let (m, inv_m) = unsafe { (|k| at(self.mat, k), |k| at(self.inv_m, k)) };
                self.laws.pair(m(a), m(b)).resolve_with(|| 1.0 / (inv_m(a) + inv_m(b)))
            }
        };
        let prev = &*record;
        if ADVANCE && prev.active {
            let spin = || w(a) * prev.arm_m(r(a)) + w(b) * prev.arm_m(r(b));
            sum.book(prev, params.kn, v(b) - v(a), spin, self.kick_s);
        }
        let Some(g) = disc_disc(x(a), r(a), x(b), r(b)) else {
            // A pair that stays apart is already cleared: no writes.
            if prev.active {
                *record = PairRecord::default();
                *spring = 0.0;
            }
            return (PairForce::default(), PairDamping::default());
        };
        let dv = v(b) - v(a);
        let t = g.normal.perp();
        let rate = -dv.dot(g.normal);
        let slip = dv.dot(t) - (w(a) * g.arm1_m + w(b) * g.arm2_m);
        let input = KernelInput {
            overlap_m: g.overlap_m,
            overlap_rate_m_s: rate,
            slip_m_s: slip,
            spring_n: *spring,
            dt_s: self.spring_dt,
        };
        let out = linear_spring_dashpot(&input, &params);
        *spring = out.spring_n;
        *record = PairRecord::new(&g, &out, rate, slip);
        sum.dissipated_tangential_j -= out.spring_energy_change_j;
        // The smaller radius (written so that it is one `minsd`).
        let rs = if r(b) < r(a) { r(b) } else { r(a) };
        // SAFETY: as above.
        sum.note_overlap(g.overlap_m, rs, || unsafe { at(self.ids, if r(b) < r(a) { b } else { a }) });
        let force = PairForce {
            on_j: g.normal * out.normal_n + t * out.tangential_n,
            torque_i: -g.arm1_m * out.tangential_n,
            torque_j: -g.arm2_m * out.tangential_n,
        };
        if !DAMP {
            return (force, PairDamping::default());
        }
        // SAFETY: as above.
        let (inv_m, inv_i) = unsafe { (|k| at(self.inv_m, k), |k| at(self.inv_i, k)) };
        let arms = (g.arm1_m, g.arm2_m);
        (force, PairDamping::sides(out.eta_n_eff, out.eta_s_eff, arms, (inv_m(a), inv_i(a)), (inv_m(b), inv_i(b))))
    }
}

/// One active contact seen from one of its particles.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ContactView {
    /// Unit normal from this particle's centre towards the other body (and the contact point).
    pub normal: Vec2,
    pub normal_n: f64,
    /// Tangential force on the other body along `normal.perp()`.
    pub tangential_n: f64,
    /// Index of the other particle, or `None` for a wall.
    pub other: Option<u32>,
    /// Segment index of a wall contact.
    pub wall_segment: Option<u32>,
}

#[derive(serde::Serialize, serde::Deserialize, Clone, Debug, Default)]
pub struct ContactStore {
    /// Disc–disc candidates, oriented so that `id[i] < id[j]`, sorted by (i, j). Private, as
    /// the multi-thread evaluation's segments are made from them and kept while they stand.
    i: Vec<u32>,
    j: Vec<u32>,
    /// The pair's ids, the key of its history (indices move when particles are removed).
    pub ids: Vec<(u64, u64)>,
    /// Tangential spring force (the history), along the current tangent.
    pub spring_n: Vec<f64>,
    /// Each pair's force and torques for the multi-thread gather (one thread sums them
    /// straight into the particles and leaves this as it was): read `PairRecord::on_j`.
    force: Vec<PairForce>,
    pub record: Vec<PairRecord>,
    /// Disc–wall candidates: particle index and segment index, sorted (`wi` private, as `i`).
    wi: Vec<u32>,
    pub wseg: Vec<u32>,
    pub wids: Vec<u64>,
    pub wspring_n: Vec<f64>,
    /// Each wall pair's force (summed into the particles after the pairs): read `PairRecord::on_j`.
    wforce: Vec<PairForce>,
    pub wrecord: Vec<PairRecord>,
    /// Acting dashpots per pair and wall pair (written only by the semi-implicit update).
    pdamp: Vec<PairDamping>,
    wdamp: Vec<PairDamping>,
    /// Each particle's own dashpot matrix at the last evaluation (semi-implicit update only).
    pub self_damping: Vec<SelfDamping>,
    /// CSR: `entries[start[p]..start[p+1]]` are particle p's contacts in pair order; an entry
    /// `e < 2·npairs` is pair `e/2` on side `e%2`, otherwise wall pair `e − 2·npairs`.
    start: Vec<u32>,
    entries: Vec<u32>,
    grid: Grid,
    scratch: Vec<(u32, u32)>,
    /// The list before the last rebuild (its ids, springs and records), where the rebuild
    /// finds the history; kept for the next one's buffers.
    #[serde(skip)]
    prev_ids: Vec<(u64, u64)>,
    #[serde(skip)]
    prev_spring_n: Vec<f64>,
    #[serde(skip)]
    prev_record: Vec<PairRecord>,
    /// The multi-thread explicit evaluation's segments (made from the pair list when needed).
    #[serde(skip)]
    segments: Segments,
    /// Evaluate one pair at a time even where the pair loop could run several at a time (the
    /// same bits either way: for the tests that check it, and the bench that times it).
    #[serde(skip)]
    pub scalar_loop: bool,
}

impl ContactStore {
    /// Each disc–disc candidate's first particle (index), in pair order.
    pub fn i(&self) -> &[u32] {
        &self.i
    }
    /// Each disc–disc candidate's second particle (index).
    pub fn j(&self) -> &[u32] {
        &self.j
    }
    /// Each disc–wall candidate's particle (index); `wseg` holds its segment.
    pub fn wi(&self) -> &[u32] {
        &self.wi
    }
    pub fn pair_count(&self) -> usize {
        self.i.len()
    }
    /// The multi-thread explicit evaluation's segments as the last one made them (tests and
    /// benches look at which chunks took which path).
    pub fn segments(&self) -> &Segments {
        &self.segments
    }

    pub fn wall_pair_count(&self) -> usize {
        self.wi.len()
    }

    /// The active contacts of particle `p`, in pair order (through the CSR index of the last
    /// rebuild; empty before the first).
    pub fn contacts_of(&self, p: usize) -> impl Iterator<Item = ContactView> + '_ {
        let npairs = self.i.len();
        let range = match (self.start.get(p), self.start.get(p + 1)) {
            (Some(&a), Some(&b)) => a as usize..b as usize,
            _ => 0..0,
        };
        self.entries[range].iter().filter_map(move |&e| {
            let e = e as usize;
            if e < 2 * npairs {
                let k = e / 2;
                let rec = &self.record[k];
                // The tangential force on the other body along its t is the stored one for
                // either side: n and t both flip with the side.
                let (normal, other) =
                    if e.is_multiple_of(2) { (rec.normal, self.j[k]) } else { (-rec.normal, self.i[k]) };
                rec.active.then_some(ContactView {
                    normal,
                    normal_n: rec.normal_n,
                    tangential_n: rec.tangential_n,
                    other: Some(other),
                    wall_segment: None,
                })
            } else {
                let k = e - 2 * npairs;
                let rec = &self.wrecord[k];
                rec.active.then_some(ContactView {
                    normal: rec.normal,
                    normal_n: rec.normal_n,
                    tangential_n: rec.tangential_n,
                    other: None,
                    wall_segment: Some(self.wseg[k]),
                })
            }
        })
    }

    /// Rebuilds the Verlet list with margin `skin_m`, carrying tangential history across
    /// by the pair of ids (pairs that were not in contact have none).
    pub fn rebuild(&mut self, p: &Particles, walls: &Walls, skin_m: f64) {
        // The history is the previous list itself: its ids, springs and records move to the
        // `prev_*` buffers (a swap, no copy) and are read there by id pair. They stay allocated
        // between rebuilds, so refilling the list touches no fresh memory: a copied history
        // was ≈ 1.5 ms of a 5 ms rebuild at 20 000 discs, its fresh pages included.
        std::mem::swap(&mut self.ids, &mut self.prev_ids);
        std::mem::swap(&mut self.spring_n, &mut self.prev_spring_n);
        std::mem::swap(&mut self.record, &mut self.prev_record);
        let (prev_ids, prev_spring, prev_record) = (&self.prev_ids, &self.prev_spring_n, &self.prev_record);
        // While ids follow indices (new ids only grow; a breakage's swap-remove breaks that) the
        // previous list is sorted by id pair too; otherwise its entries are looked up through
        // an index sorted by id pair.
        let by_key: Option<Vec<u32>> = (!prev_ids.is_sorted()).then(|| {
            let mut order: Vec<u32> = (0..prev_ids.len() as u32).filter(|&k| prev_record[k as usize].active).collect();
            order.sort_unstable_by_key(|&k| prev_ids[k as usize]);
            order
        });
        let mut whistory: HashMap<(u64, u32), (f64, PairRecord)> = HashMap::new();
        for (k, rec) in self.wrecord.iter().enumerate() {
            if rec.active {
                whistory.insert((self.wids[k], self.wseg[k]), (self.wspring_n[k], *rec));
            }
        }

        candidate_pairs(&p.x, &p.radius_m, skin_m, &mut self.grid, &mut self.scratch);
        // Orient each pair by id so the history's sign convention survives index moves.
        for pair in self.scratch.iter_mut() {
            if p.id[pair.0 as usize] > p.id[pair.1 as usize] {
                *pair = (pair.1, pair.0);
            }
        }
        self.scratch.sort_unstable();
        let n = self.scratch.len();
        // Every entry is written below.
        resize_uncleared(&mut self.i, n);
        resize_uncleared(&mut self.j, n);
        resize_uncleared(&mut self.ids, n);
        resize_uncleared(&mut self.spring_n, n);
        resize_uncleared(&mut self.record, n);
        // The new pairs come in id order too while ids follow indices, so a cursor finds most
        // in O(1), a search the rest. Only contacts have history. In blocks on the team, each
        // block's cursor starting at its first pair's place (≈ 0.9 ms of a rebuild, serial).
        let (ids, by_key) = (&p.id, &by_key);
        let blocks: Vec<_> = self
            .scratch
            .chunks(MERGE_BLOCK)
            .zip(self.i.chunks_mut(MERGE_BLOCK).zip(self.j.chunks_mut(MERGE_BLOCK)))
            .zip(self.ids.chunks_mut(MERGE_BLOCK))
            .zip(self.spring_n.chunks_mut(MERGE_BLOCK).zip(self.record.chunks_mut(MERGE_BLOCK)))
            .collect();
        crate::engine::team::map(blocks, |_, (((pairs, (i, j)), keys), (spring, record))| {
            let key_of = |(a, b): (u32, u32)| (ids[a as usize], ids[b as usize]);
            let mut cursor = pairs.first().map_or(0, |&pair| prev_ids.partition_point(|k| *k < key_of(pair)));
            for (q, &(a, b)) in pairs.iter().enumerate() {
                let key = key_of((a, b));
                let found = match by_key {
                    None => {
                        while cursor < prev_ids.len() && prev_ids[cursor] < key {
                            cursor += 1;
                        }
                        if cursor < prev_ids.len() && prev_ids[cursor] == key {
                            Some(cursor)
                        } else {
                            prev_ids.binary_search(&key).ok()
                        }
                    }
                    Some(order) => {
                        order.binary_search_by_key(&key, |&k| prev_ids[k as usize]).ok().map(|o| order[o] as usize)
                    }
                };
                let found = found.filter(|&k| prev_record[k].active);
                (spring[q], record[q]) = found.map(|k| (prev_spring[k], prev_record[k])).unwrap_or_default();
                (i[q], j[q], keys[q]) = (a, b, key);
            }
        });
        // Only their lengths matter: an evaluation writes a pair's entry before any gather reads
        // it (the segments every pair of a disc near a cut, the semi-implicit chunks every
        // pair), so they are not cleared (refilling them was ≈ 0.5 ms of a 3.5 ms rebuild).
        resize_uncleared(&mut self.force, n);
        resize_uncleared(&mut self.pdamp, n);

        wall_candidates(&p.x, &p.radius_m, walls, skin_m, &mut self.scratch);
        self.wi.clear();
        self.wseg.clear();
        self.wids.clear();
        self.wspring_n.clear();
        self.wrecord.clear();
        for &(a, s) in &self.scratch {
            let id = p.id[a as usize];
            let (spring, rec) = whistory.get(&(id, s)).copied().unwrap_or_default();
            self.wi.push(a);
            self.wseg.push(s);
            self.wids.push(id);
            self.wspring_n.push(spring);
            self.wrecord.push(rec);
        }
        let nw = self.wi.len();
        self.wforce.clear();
        self.wforce.resize(nw, PairForce::default());
        self.wdamp.clear();
        self.wdamp.resize(nw, PairDamping::default());

        self.segments.clear();
        // CSR in pair order per particle (counting sort keeps the order).
        let np = p.len();
        self.start.clear();
        self.start.resize(np + 1, 0);
        for k in 0..n {
            self.start[self.i[k] as usize + 1] += 1;
            self.start[self.j[k] as usize + 1] += 1;
        }
        for &a in &self.wi {
            self.start[a as usize + 1] += 1;
        }
        for q in 0..np {
            self.start[q + 1] += self.start[q];
        }
        refill(&mut self.entries, self.start[np] as usize);
        self.entries.resize(self.start[np] as usize, 0);
        let mut fill: Vec<u32> = self.start[..np].to_vec();
        for k in 0..n {
            for (q, side) in [(self.i[k], 0u32), (self.j[k], 1)] {
                self.entries[fill[q as usize] as usize] = 2 * k as u32 + side;
                fill[q as usize] += 1;
            }
        }
        for (k, &a) in self.wi.iter().enumerate() {
            self.entries[fill[a as usize] as usize] = (2 * n + k) as u32;
            fill[a as usize] += 1;
        }
    }

    /// Stable-step bound from every particle's candidate contacts (they include every contact
    /// that can form before the next rebuild).
    ///
    /// Per particle, a Gershgorin row sum of the mass-weighted stiffness and damping matrices,
    /// `Σ_c k (1/m_i + 1/√(m_i m_j))` (tangential with the disc factor 3 of `1/m + R²/I`), normal
    /// and tangential added, then the one-mode formula of `mode_limit_s`. For one contact of
    /// equal discs and no friction this is the exact two-body limit; with several contacts it
    /// bounds the collective modes (rotating "gear" modes reach 16 k_s/m at four contacts,
    /// above the two-body 6 k_s/m). Returns (limit, id of the limiting particle).
    pub fn coordination_limit(&self, p: &Particles, walls: &Walls, laws: &LawTable, dashpot: Dashpot) -> (f64, u64) {
        let npairs2 = 2 * self.i.len() as u32;
        let (start, entries) = (&self.start, &self.entries);
        if start.len() != p.len() + 1 {
            return (f64::INFINITY, 0);
        }
        // On the team, as the step's loops are: its worker spins between them, and a rayon
        // loop here would share the second core with it.
        let n = p.len();
        let per_chunk: Vec<(f64, u64)> = crate::engine::team::map((0..n.div_ceil(CHUNK)).collect(), |_, ci: usize| {
            let mut best = (f64::INFINITY, 0u64);
            for a in ci * CHUNK..((ci + 1) * CHUNK).min(n) {
                let (mut stiff, mut damp) = (0.0, 0.0);
                let ma = p.mass_kg[a];
                let inv_ma = 1.0 / ma;
                for &e in &entries[start[a] as usize..start[a + 1] as usize] {
                    let (law, mb) = if e < npairs2 {
                        let k = (e >> 1) as usize;
                        let b = if e & 1 == 0 { self.j[k] } else { self.i[k] } as usize;
                        (laws.pair(p.material[a], p.material[b]), p.mass_kg[b])
                    } else {
                        let seg = walls.segments[self.wseg[(e - npairs2) as usize] as usize];
                        (laws.wall(p.material[a], walls.groups[seg.group as usize].material), f64::INFINITY)
                    };
                    // The reduced mass only where the damping model needs it.
                    let k = law.resolve_with(|| if mb.is_finite() { ma * mb / (ma + mb) } else { ma });
                    let w = inv_ma + 1.0 / (ma * mb).sqrt();
                    stiff += k.kn * w;
                    damp += dashpot.limit_damping(k.eta_n) * w;
                    if k.mu > 0.0 {
                        stiff += 3.0 * k.ks * w;
                        damp += 3.0 * dashpot.limit_damping(k.eta_s) * w;
                    }
                }
                if stiff > 0.0 {
                    // `mode_limit_s` with unit mass: the sums are already per unit mass.
                    let dt = crate::engine::integrate::mode_limit_s(stiff, damp, 1.0);
                    if dt < best.0 {
                        best = (dt, p.id[a]);
                    }
                }
            }
            best
        });
        per_chunk.into_iter().fold((f64::INFINITY, 0), |a, b| if b.0 < a.0 { b } else { a })
    }

    /// Contact forces at the current positions (with the lagged velocities), summed into
    /// `p.force` / `p.torque` and into the wall groups' `force_n`.
    ///
    /// After a step (`advance`), the work the previous evaluation's dashpot and tangential
    /// forces did over the step just taken is booked, with the mean of the rates before and
    /// after the kick over the kick's span `kick_s` (the discrete energy identity of leapfrog:
    /// the first kick is half a step), and the tangential springs take their increment over the
    /// drift `dt_s`. Without it (re-evaluation at an unchanged state, e.g. after a removal) the
    /// springs and the ledger stay as they are.
    ///
    /// The pairs run on one thread (`pairs_one_thread`, `pairs_one_thread_damped`) or in
    /// segments on several (`pairs_by_segments`): each way adds a particle's terms in the same
    /// order.
    pub fn compute_forces(
        &mut self,
        p: &mut Particles,
        walls: &mut Walls,
        laws: &LawTable,
        advance: Option<Advance>,
        dashpot: Dashpot,
    ) -> ForceSummary {
        // Every per-particle slice cut to one length: one bounds check per index covers them all.
        let n = p.len();
        let (x, v, w, r) = (&p.x[..n], &p.v[..n], &p.omega[..n], &p.radius_m[..n]);
        let (inv_m, inv_i, mat, ids) = (&p.inv_mass[..n], &p.inv_inertia[..n], &p.material[..n], &p.id[..n]);
        let implicit = dashpot == Dashpot::SemiImplicit;
        let (advance, Advance { dt_s: spring_dt, kick_s, forces_cleared }) = match advance {
            Some(a) => (true, a),
            None => (false, Advance { dt_s: 0.0, kick_s: 0.0, forces_cleared: false }),
        };
        let pass = PairPass {
            x,
            v,
            w,
            r,
            inv_m,
            inv_i,
            mat,
            ids,
            laws,
            // One law with constant dashpots (the study): resolved once, not per pair (the
            // table lookup and the match on the damping model were ~3 % of a step).
            uniform: laws.uniform(),
            // An evaluation without a step is rare (a run's start, a breakage) and takes the
            // kernel's cap on spring and dashpot together, which the lanes leave out.
            lanes: if advance && !self.scalar_loop { lanes::available(n) } else { None },
            spring_dt,
            kick_s,
        }
        .checked();
        // Zeroed here only if the kick did not (it clears them while it has their lines at hand);
        // the semi-implicit gather sets every sum.
        let (forces, clear) = ((&mut p.force[..n], &mut p.torque[..n]), !forces_cleared);
        // The pairs' sums in pair order, then the wall pairs' sum. The segments the team would
        // run follow the particles.
        let one_thread = crate::engine::team::runs_inline(n.div_ceil(CHUNK));
        let sums = match (implicit, one_thread) {
            (true, true) => self.pairs_one_thread_damped(pass, advance, forces, clear, walls),
            (false, true) => self.pairs_one_thread(pass, advance, forces, clear, walls),
            (_, false) => self.pairs_by_segments(pass, (advance, implicit), forces, clear, walls),
        };
        // Every sum is complete: added in the pair loops, the wall pass and the groups.
        if !implicit {
            self.self_damping.clear();
        }
        sums.into_iter().fold(ForceSummary::default(), ForceSummary::merge)
    }

    /// One thread under explicit dashpots: each pair's force goes straight into its two
    /// particles' sums `f`, `tq` (zeroed first if `clear`), in pair order, then the wall pairs'
    /// — the gather's additions in the gather's order (a particle's CSR entries are exactly its
    /// pairs in pair order, then its wall pairs), without a per-pair force buffer to write and
    /// read back. Apart pairs add their zero force as the gather does, so even the sign of a
    /// zero sum agrees: bit-identical to the gather for any thread count. The pairs' sums, then
    /// the wall pairs'.
    fn pairs_one_thread(
        &mut self,
        pass: PairPass,
        advance: bool,
        (f, tq): (&mut [Vec2], &mut [f64]),
        clear: bool,
        walls: &mut Walls,
    ) -> Vec<ForceSummary> {
        let Self { i, j, record, spring_n, wi, wseg, wrecord, wspring_n, wforce, wdamp, .. } = self;
        if clear {
            f.fill(Vec2::ZERO);
            tq.fill(0.0);
        }
        let (pairs, state) = ((&i[..], &j[..]), (&mut record[..], &mut spring_n[..]));
        let mut sums = match advance {
            true => pass.sum_into::<true>(pairs, state, (f, tq)),
            false => pass.sum_into::<false>(pairs, state, (f, tq)),
        };
        let state = WallState { wi, wseg, record: wrecord, spring: wspring_n, force: wforce, damp: wdamp };
        sums.push(pass.walls((advance, false), state, walls));
        // The wall pairs after all pairs, as in each particle's CSR entries.
        for (pf, &a) in wforce.iter().zip(wi.iter()) {
            f[a as usize] -= pf.on_j;
            tq[a as usize] += pf.torque_i;
        }
        sums
    }

    /// One thread, semi-implicit dashpots: `pairs_one_thread` with each particle's own dashpot
    /// matrix (`self_damping`) summed beside its force, in the same order — the gather's terms in
    /// the gather's order (`LateSums`, for the particles near a cut on several threads), so the
    /// same bits, without per-pair force and dashpot buffers written and read back through the
    /// CSR index.
    fn pairs_one_thread_damped(
        &mut self,
        pass: PairPass,
        advance: bool,
        (f, tq): (&mut [Vec2], &mut [f64]),
        clear: bool,
        walls: &mut Walls,
    ) -> Vec<ForceSummary> {
        let Self { i, j, record, spring_n, wi, wseg, wrecord, wspring_n, wforce, wdamp, self_damping, .. } = self;
        if clear {
            f.fill(Vec2::ZERO);
            tq.fill(0.0);
        }
        reset_damping(self_damping, f.len(), clear);
        let (pairs, state) = ((&i[..], &j[..]), (&mut record[..], &mut spring_n[..]));
        let sums_into = (&mut f[..], &mut tq[..], &mut self_damping[..]);
        let mut sums = match advance {
            true => pass.sum_damped_into::<true>(pairs, state, sums_into),
            false => pass.sum_damped_into::<false>(pairs, state, sums_into),
        };
        let state = WallState { wi, wseg, record: wrecord, spring: wspring_n, force: wforce, damp: wdamp };
        sums.push(pass.walls((advance, true), state, walls));
        // The wall pairs after all pairs, as in each particle's CSR entries.
        for (k, &a) in wi.iter().enumerate() {
            let (a, pf, rec, pd) = (a as usize, &wforce[k], &wrecord[k], &wdamp[k]);
            f[a] -= pf.on_j;
            tq[a] += pf.torque_i;
            if rec.active {
                add_dashpots(&mut self_damping[a], rec.normal, pd.side(false));
            }
        }
        sums
    }

    /// Several threads: each segment's task adds straight into the particles it owns (forces,
    /// and under the semi-implicit update, `implicit`, their own dashpot matrices), and only the
    /// pairs of the few particles near a cut go through the per-pair buffers and a gather. The
    /// wall pairs are the last task. The gathers and the wall pairs' additions run in groups,
    /// each as soon as the tasks it reads are done (`owners`, `LateSums`). The sums per task, in
    /// task order.
    fn pairs_by_segments(
        &mut self,
        pass: PairPass,
        (advance, implicit): (bool, bool),
        (f, tq): (&mut [Vec2], &mut [f64]),
        clear: bool,
        walls: &mut Walls,
    ) -> Vec<ForceSummary> {
        let Self { i, j, force, record, spring_n, pdamp, wi, wseg, wrecord, wspring_n, wforce, wdamp, .. } = self;
        let (pi, pj, wi) = (&i[..], &j[..], &wi[..]);
        let seg = &mut self.segments;
        seg.ensure(rayon::current_num_threads(), f.len(), (pi, pj), wi);
        // Zeroed by the team: the main thread alone kept the others waiting (+1.5 %).
        if clear {
            let zero: Vec<_> = f.chunks_mut(CHUNK).zip(tq.chunks_mut(CHUNK)).collect();
            crate::engine::team::map(zero, |_, (f, tq)| {
                f.fill(Vec2::ZERO);
                tq.fill(0.0);
            });
        }
        let damping = match implicit {
            true => {
                reset_damping(&mut self.self_damping, f.len(), clear);
                Some(&mut self.self_damping[..])
            }
            false => None,
        };
        // The buffers the groups read once the tasks that wrote them are done.
        let force = SharedBuffer::new(&mut force[..]);
        let (record, pdamp) = (SharedBuffer::new(&mut record[..]), SharedBuffer::new(&mut pdamp[..]));
        let (wforce, wrecord, wdamp) = (
            SharedBuffer::new(&mut wforce[..]),
            SharedBuffer::new(&mut wrecord[..]),
            SharedBuffer::new(&mut wdamp[..]),
        );
        let mut tasks = Vec::with_capacity(seg.bounds.len() + 1);
        let mut spring = &mut spring_n[..];
        for s in seg.bounds.windows(2) {
            let len = s[1] - s[0];
            let (s0, s1) = std::mem::take(&mut spring).split_at_mut(len);
            spring = s1;
            // SAFETY: the segments do not overlap, and these are each buffer's only slices.
            let (r0, f0, d0) = unsafe { (record.slice(s[0], len), force.slice(s[0], len), pdamp.slice(s[0], len)) };
            tasks.push(Task::Pairs(((&pi[s[0]..s[1]], &pj[s[0]..s[1]]), (r0, s0), (f0, d0))));
        }
        let nw = wi.len();
        // SAFETY: the wall pairs' whole buffers, their only slices.
        let (wall_record, wall_force, wall_damp) =
            unsafe { (wrecord.slice(0, nw), wforce.slice(0, nw), wdamp.slice(0, nw)) };
        let state = WallState { wi, wseg, record: wall_record, spring: wspring_n, force: wall_force, damp: wall_damp };
        tasks.push(Task::Walls(state, walls));
        let seg = &*seg;
        let (owner, interior, whole, bounds) = (&seg.owner[..], &seg.interior[..], &seg.whole[..], &seg.bounds[..]);
        let sums = SharedSums::new(f, tq, damping);
        let late = LateSums {
            seg,
            done: AtomicU64::new(0),
            csr: (&self.start, &self.entries),
            npairs2: 2 * pi.len() as u32,
            wi,
            buffers: (&force, &wforce),
            damping: implicit.then_some(((&record, &pdamp), (&wrecord, &wdamp))),
            sums: &sums,
        };
        let per_task = crate::engine::team::map(tasks, |s, task| {
            let out = match task {
                Task::Pairs((pairs, state, buffers)) => {
                    let owners = (owner, &interior[bounds[s] / 64..], &whole[bounds[s] / CHUNK..]);
                    let s = s as u32;
                    match (advance, implicit) {
                        (true, false) => pass.segment::<true, false>(s, pairs, state, buffers, owners, &sums),
                        (false, false) => pass.segment::<false, false>(s, pairs, state, buffers, owners, &sums),
                        (true, true) => pass.segment::<true, true>(s, pairs, state, buffers, owners, &sums),
                        (false, true) => pass.segment::<false, true>(s, pairs, state, buffers, owners, &sums),
                    }
                }
                Task::Walls(state, walls) => vec![pass.walls((advance, implicit), state, walls)],
            };
            late.task_done(s);
            out
        });
        debug_assert_eq!(late.done.into_inner(), seg.all_bits(), "every task ran and every group with it");
        per_task.into_iter().flatten().collect()
    }
}

/// Sizes the particles' own dashpot matrices to `n`, zeroed if `clear` or new (else the kick
/// zeroed them, `Advance::forces_cleared`).
fn reset_damping(d: &mut Vec<SelfDamping>, n: usize, clear: bool) {
    if clear || d.len() != n {
        d.clear();
        d.resize(n, SelfDamping::default());
    }
}

/// What the tasks of a multi-thread evaluation leave to the groups (`owners::Group`): the wall
/// pairs' additions into their discs, and the sums of the discs near a cut from the per-pair
/// buffers — under the semi-implicit update their own dashpot matrices too, each term as one
/// thread adds it (`pairs_one_thread_damped`); each group is run by the task that completes the
/// set of tasks it reads.
struct LateSums<'a> {
    seg: &'a Segments,
    /// The tasks done so far, as `Group::need` bits.
    done: AtomicU64,
    /// The CSR index (`start`, `entries`).
    csr: (&'a [u32], &'a [u32]),
    /// Twice the pair count: CSR entries below it are pairs' sides, the rest wall pairs.
    npairs2: u32,
    wi: &'a [u32],
    /// The pairs' and the wall pairs' force buffers.
    buffers: (&'a SharedBuffer<'a, PairForce>, &'a SharedBuffer<'a, PairForce>),
    /// Semi-implicit: the pairs' and the wall pairs' records and dashpots.
    damping: Option<LateDamping<'a>>,
    sums: &'a SharedSums<'a>,
}

/// `LateSums::damping`.
type LateDamping<'a> = (
    (&'a SharedBuffer<'a, PairRecord>, &'a SharedBuffer<'a, PairDamping>),
    (&'a SharedBuffer<'a, PairRecord>, &'a SharedBuffer<'a, PairDamping>),
);

impl LateSums<'_> {
    /// Task `s` is done: publishes its writes and runs the groups it completes (each exactly
    /// once: one `fetch_or` completes a group's set).
    fn task_done(&self, s: usize) {
        let (seg, (start, entries), wi, npairs2, (force, wforce), sums) =
            (self.seg, self.csr, self.wi, self.npairs2, self.buffers, self.sums);
        let bit = seg.task_bit(s);
        let before = self.done.fetch_or(bit, Ordering::AcqRel);
        let now = before | bit;
        for g in seg.groups.iter().filter(|g| g.need & !now == 0 && g.need & !before != 0) {
            // SAFETY (all below): the tasks that wrote what the group reads are done (their
            // `fetch_or`s were seen); its particles are owned by a segment that is done or by
            // none, and no other group has them; indices are the store's own.
            for &k in &seg.wall_pairs[g.walls.0 as usize..g.walls.1 as usize] {
                let (k, a) = (k as usize, wi[k as usize] as usize);
                let pf = unsafe { wforce.get(k) };
                unsafe { sums.add(a, -pf.on_j, pf.torque_i) };
                if let Some((_, (wrecord, wdamp))) = self.damping {
                    let rec = unsafe { wrecord.get(k) };
                    if rec.active {
                        let pd = unsafe { wdamp.get(k) };
                        let add = |d: &mut SelfDamping| add_dashpots(d, rec.normal, pd.side(false));
                        unsafe { sums.damping(a, add) };
                    }
                }
            }
            for &a in &seg.mixed[g.mixed.0 as usize..g.mixed.1 as usize] {
                let a = a as usize;
                let own = &entries[start[a] as usize..start[a + 1] as usize];
                let (pair, wall) = (|q| unsafe { force.get(q) }, |k| unsafe { wforce.get(k) });
                let Some(((record, pdamp), (wrecord, wdamp))) = self.damping else {
                    let (f, t) = gather_forces(own, npairs2, (pair, wall), |_| {});
                    unsafe { sums.set(a, f, t) };
                    continue;
                };
                let mut d = SelfDamping::default();
                let (f, t) = gather_forces(own, npairs2, (pair, wall), |e| {
                    let (rec, pd, side_j) = if e < npairs2 {
                        let k = (e >> 1) as usize;
                        let (rec, pd) = unsafe { (record.get(k), pdamp.get(k)) };
                        (rec, pd, e & 1 != 0)
                    } else {
                        let k = (e - npairs2) as usize;
                        unsafe { (wrecord.get(k), wdamp.get(k), false) }
                    };
                    if rec.active {
                        add_dashpots(&mut d, rec.normal, pd.side(side_j));
                    }
                });
                unsafe {
                    sums.set(a, f, t);
                    sums.damping(a, |m| *m = d);
                }
            }
        }
    }
}
