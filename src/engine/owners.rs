//! Which task of a multi-thread force evaluation may add a pair's force straight into a
//! particle's sums, and what is left to add once some tasks are done.
//!
//! The pair list is cut into contiguous segments, two per thread so that one that finishes early
//! can take another's (whole `CHUNK`s, so the per-chunk sums are those of every other split). A
//! particle all of whose pairs lie in one segment is owned by it: that segment's task adds those
//! pairs' forces into the particle directly, in pair order — the order of its CSR entries. The
//! few particles with pairs in two segments (near a cut; the list is in particle order) are
//! summed from the per-pair buffer, in the same order; the wall pairs' forces are added after
//! the pairs'. Either way every particle adds the same terms in the same order as one thread
//! does: bit-identical for any thread count.
//!
//! Those last additions are `Group`s, each waiting for the tasks it reads: a particle near a cut
//! for the segments it has pairs in, a wall pair for the wall task and its particle's segment.
//! The task that completes a group's set runs it at once, while the other thread may still be
//! busy, instead of the main thread after the loop (≈ 12–17 µs a step alone at 20 000 discs;
//! two threads +4.8 % at 2 000 discs, +0.3 % at 20 000, where the work moved to whichever thread
//! finishes last). A chunk of pairs none of whose particles is near a cut (`whole`) adds as one
//! thread does, without the per-pair `interior` bit.

use crate::engine::integrate::SelfDamping;
use crate::engine::math::Vec2;
use crate::engine::team::CHUNK;

/// Segments per thread: a thread that finishes early takes another's (the team's blocks).
const SEGMENTS_PER_THREAD: usize = 2;

/// Segments at most: one bit each in a `Group`'s `need`, beside `WALLS_BIT`.
const MAX_SEGMENTS: usize = 63;

/// The wall pairs' task in a `Group`'s `need` (segment `s` is bit `s`).
pub const WALLS_BIT: u64 = 1 << 63;

/// `owner` of a particle with pairs in more than one segment.
pub const MIXED: u32 = u32::MAX;
/// `owner` of a particle without pairs.
pub const NONE: u32 = u32::MAX - 1;

/// Additions that wait for a set of tasks: wall pairs whose forces go into particles one
/// segment owns (or none does), or particles near a cut summed whole from the buffers.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Group {
    /// The tasks it reads: bit `s` for segment `s`, `WALLS_BIT` for the wall pairs.
    pub need: u64,
    /// Its wall pairs, `wall_pairs[walls.0..walls.1]`, ascending.
    pub walls: (u32, u32),
    /// Its particles, `mixed[mixed.0..mixed.1]`, ascending.
    pub mixed: (u32, u32),
}

/// The segments of one pair list for one thread count, and each particle's owner.
#[derive(Clone, Debug, Default)]
pub struct Segments {
    /// The thread count and pair and particle counts these were made for (0 threads: none yet).
    made_for: (usize, usize, usize),
    /// Segment `s` is pairs `bounds[s]..bounds[s + 1]`.
    pub bounds: Vec<usize>,
    /// Per particle: its segment, `MIXED` or `NONE`.
    pub owner: Vec<u32>,
    /// The `MIXED` particles, by group (`Group::mixed`), ascending within each.
    pub mixed: Vec<u32>,
    /// The wall pairs of particles that are not `MIXED`, by group (`Group::walls`), ascending
    /// within each (a particle's wall pairs all fall in one group, so it adds them in order).
    pub wall_pairs: Vec<u32>,
    pub groups: Vec<Group>,
    /// Bit `q % 64` of word `q / 64`: segment of pair q owns both its particles (most pairs),
    /// so its task adds without looking their owners up. Segments start at whole chunks, so
    /// a segment's pairs start at a whole word.
    pub interior: Vec<u64>,
    /// Per chunk of pairs: every pair of it is interior.
    pub whole: Vec<bool>,
}

impl Segments {
    /// Forgets the segments (the pair list changed).
    pub fn clear(&mut self) {
        self.made_for = (0, 0, 0);
    }

    /// The `need` bit of task `t` of the evaluation (the segments, then the wall pairs).
    pub fn task_bit(&self, t: usize) -> u64 {
        if t + 1 < self.bounds.len() {
            1 << t
        } else {
            WALLS_BIT
        }
    }

    /// Every task's bit: the `need` of all groups together once the loop is done.
    pub fn all_bits(&self) -> u64 {
        ((1u64 << (self.bounds.len() - 1)) - 1) | WALLS_BIT
    }

    /// Makes the segments of pairs `(pi[q], pj[q])` over `n` particles for `threads` threads,
    /// and the groups that finish the sums with the wall pairs of particles `wi[k]`, unless they
    /// are already those (the store clears them when its pairs change).
    pub fn ensure(&mut self, threads: usize, n: usize, (pi, pj): (&[u32], &[u32]), wi: &[u32]) {
        let npairs = pi.len();
        if self.made_for == (threads, npairs, n) {
            return;
        }
        self.made_for = (threads, npairs, n);
        let chunks = npairs.div_ceil(CHUNK);
        let parts = (SEGMENTS_PER_THREAD * threads).clamp(1, chunks.clamp(1, MAX_SEGMENTS));
        self.bounds.clear();
        self.bounds.extend((0..=parts).map(|s| (s * chunks / parts * CHUNK).min(npairs)));
        // Each particle's segments, as `need` bits.
        let mut seen = vec![0u64; n];
        for s in 0..parts {
            for q in self.bounds[s]..self.bounds[s + 1] {
                seen[pi[q] as usize] |= 1 << s;
                seen[pj[q] as usize] |= 1 << s;
            }
        }
        self.owner.clear();
        self.owner.extend(seen.iter().map(|&m| match m.count_ones() {
            0 => NONE,
            1 => m.trailing_zeros(),
            _ => MIXED,
        }));
        self.interior.clear();
        self.interior.resize(npairs.div_ceil(64), 0);
        for s in 0..parts {
            for q in self.bounds[s]..self.bounds[s + 1] {
                if self.owner[pi[q] as usize] == s as u32 && self.owner[pj[q] as usize] == s as u32 {
                    self.interior[q / 64] |= 1 << (q % 64);
                }
            }
        }
        self.whole.clear();
        self.whole.extend((0..chunks).map(|c| {
            let (first, end) = (c * CHUNK, ((c + 1) * CHUNK).min(npairs));
            (first..end).all(|q| self.interior[q / 64] >> (q % 64) & 1 != 0)
        }));

        // A particle near a cut waits for its segments, and for the wall task if it has walls.
        for &a in wi {
            if self.owner[a as usize] == MIXED {
                seen[a as usize] |= WALLS_BIT;
            }
        }
        // The other wall pairs wait for the wall task and their particle's owner (if any).
        // Items as (need, is a wall pair, index): sorted, each need's run is one group, its
        // particles and its wall pairs each ascending.
        let mixed = (0..n as u32).filter(|&k| self.owner[k as usize] == MIXED).map(|k| (seen[k as usize], false, k));
        let walls = (0..wi.len() as u32).filter_map(|k| match self.owner[wi[k as usize] as usize] {
            MIXED => None,
            NONE => Some((WALLS_BIT, true, k)),
            s => Some((WALLS_BIT | 1 << s, true, k)),
        });
        let mut items: Vec<(u64, bool, u32)> = mixed.chain(walls).collect();
        items.sort_unstable();
        self.mixed.clear();
        self.wall_pairs.clear();
        self.groups.clear();
        for run in items.chunk_by(|a, b| a.0 == b.0) {
            let (m0, w0) = (self.mixed.len() as u32, self.wall_pairs.len() as u32);
            for &(_, is_wall, k) in run {
                if is_wall { &mut self.wall_pairs } else { &mut self.mixed }.push(k);
            }
            let (m1, w1) = (self.mixed.len() as u32, self.wall_pairs.len() as u32);
            self.groups.push(Group { need: run[0].0, walls: (w0, w1), mixed: (m0, m1) });
        }
    }
}

/// The particles' force and torque arrays, and under the semi-implicit update their own dashpot
/// matrices, written by several tasks at once: each particle by the one task whose segment owns
/// it.
pub struct SharedSums<'a> {
    f: *mut Vec2,
    tq: *mut f64,
    /// Null without the matrices.
    d: *mut SelfDamping,
    n: usize,
    /// The arrays stay mutably borrowed, by this alone, for as long as it lives.
    _arrays: std::marker::PhantomData<(&'a mut [Vec2], &'a mut [f64], &'a mut [SelfDamping])>,
}

// SAFETY: the arrays are borrowed mutably for `'a` (nothing else reaches them meanwhile), and
// each element is written by one task only (`add`'s contract).
unsafe impl Send for SharedSums<'_> {}
unsafe impl Sync for SharedSums<'_> {}

impl<'a> SharedSums<'a> {
    pub fn new(f: &'a mut [Vec2], tq: &'a mut [f64], d: Option<&'a mut [SelfDamping]>) -> SharedSums<'a> {
        assert_eq!(f.len(), tq.len(), "force and torque arrays of different lengths");
        let d = match d {
            Some(d) => {
                assert_eq!(d.len(), f.len(), "dashpot matrices for a different number of particles");
                d.as_mut_ptr()
            }
            None => std::ptr::null_mut(),
        };
        SharedSums { f: f.as_mut_ptr(), tq: tq.as_mut_ptr(), d, n: f.len(), _arrays: std::marker::PhantomData }
    }

    /// Adds `df` and `dt` to particle `k`'s force and torque.
    ///
    /// # Safety
    /// `k` is below the arrays' length, and no other thread touches element `k` meanwhile: the
    /// caller is the task that owns `k` (see `Segments`), or a `Group` that runs after it.
    #[inline(always)]
    pub unsafe fn add(&self, k: usize, df: Vec2, dt: f64) {
        debug_assert!(k < self.n);
        // SAFETY: `k` is in bounds, and no other task touches element `k` (the contract).
        unsafe {
            *self.f.add(k) += df;
            *self.tq.add(k) += dt;
        }
    }

    /// Sets particle `k`'s force and torque.
    ///
    /// # Safety
    /// As for `add`.
    #[inline(always)]
    pub unsafe fn set(&self, k: usize, f: Vec2, t: f64) {
        debug_assert!(k < self.n);
        // SAFETY: as for `add`.
        unsafe {
            *self.f.add(k) = f;
            *self.tq.add(k) = t;
        }
    }

    /// Applies `change` to particle `k`'s own dashpot matrix.
    ///
    /// # Safety
    /// As for `add`, and the sums were made with the matrices.
    #[inline(always)]
    pub unsafe fn damping(&self, k: usize, change: impl FnOnce(&mut SelfDamping)) {
        debug_assert!(k < self.n && !self.d.is_null());
        // SAFETY: as for `add`; the matrices exist (the contract).
        change(unsafe { &mut *self.d.add(k) })
    }
}

/// A per-pair buffer that several tasks write at once, each its own entries, and that a `Group`
/// reads once the tasks that wrote the entries it reads are done.
pub struct SharedBuffer<'a, T> {
    p: *mut T,
    n: usize,
    _buffer: std::marker::PhantomData<&'a mut [T]>,
}

// SAFETY: as for `SharedSums`: the buffer is borrowed for `'a`, and each entry is written by one
// task, and read only after that task is done (`slice`'s and `get`'s contracts).
unsafe impl<T: Send> Send for SharedBuffer<'_, T> {}
unsafe impl<T: Send> Sync for SharedBuffer<'_, T> {}

impl<'a, T: Copy> SharedBuffer<'a, T> {
    pub fn new(v: &'a mut [T]) -> Self {
        SharedBuffer { p: v.as_mut_ptr(), n: v.len(), _buffer: std::marker::PhantomData }
    }

    /// Entries `first..first + len`, for one task to write.
    ///
    /// # Safety
    /// No other slice taken from `self` overlaps it.
    pub unsafe fn slice(&self, first: usize, len: usize) -> &'a mut [T] {
        assert!(first + len <= self.n, "entries {first}..{} of {}", first + len, self.n);
        // SAFETY: in bounds (checked) and no other slice overlaps it (the contract).
        unsafe { std::slice::from_raw_parts_mut(self.p.add(first), len) }
    }

    /// Entry `k`.
    ///
    /// # Safety
    /// `k` is in bounds, and the task that wrote it is done: the caller's acquire saw its
    /// release.
    #[inline(always)]
    pub unsafe fn get(&self, k: usize) -> T {
        debug_assert!(k < self.n);
        // SAFETY: in bounds, and no task writes it any more (the contract).
        unsafe { *self.p.add(k) }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_particle_is_owned_only_when_all_its_pairs_share_a_segment() {
        // Three chunks of pairs: particle 0 in the first only, 1 in all, 2 in the last only.
        let npairs = 3 * CHUNK;
        let pi: Vec<u32> = (0..npairs).map(|q| if q < CHUNK { 0 } else { 1 }).collect();
        let pj: Vec<u32> = (0..npairs).map(|q| if q < 2 * CHUNK { 1 } else { 2 }).collect();
        let mut s = Segments::default();
        // Two threads, four segments wanted: one per chunk.
        s.ensure(2, 4, (&pi, &pj), &[]);
        assert_eq!(s.bounds, vec![0, CHUNK, 2 * CHUNK, 3 * CHUNK]);
        assert_eq!(s.owner, vec![0, MIXED, 2, NONE]);
        assert_eq!(s.mixed, vec![1]);
        // No pair has both its particles owned (each touches particle 1).
        assert!(s.interior.iter().all(|&w| w == 0));
        // One thread, two segments: cut at a whole chunk, particle 2 now with 1.
        s.ensure(1, 4, (&pi, &pj), &[]);
        assert_eq!(s.bounds, vec![0, CHUNK, 3 * CHUNK]);
        assert_eq!(s.owner, vec![0, MIXED, 1, NONE]);
        // More threads than chunks: one segment per chunk.
        s.ensure(8, 4, (&pi, &pj), &[]);
        assert_eq!(s.bounds.len(), 4);
        // One chunk of pairs: one segment owns every particle with pairs.
        s.ensure(2, 4, (&pi[..CHUNK], &pj[..CHUNK]), &[]);
        assert_eq!((s.owner.clone(), s.mixed.is_empty()), (vec![0, 0, NONE, NONE], true));
        assert_eq!(s.interior, vec![u64::MAX; CHUNK / 64]);
    }

    #[test]
    fn each_late_addition_waits_for_exactly_the_tasks_it_reads() {
        // Three chunks, three segments (two threads clamp to the three chunks): particle 0 in
        // segment 0, 1 in 1 and 2, 2 in segment 2, 3 in 0 and 1; 4 has no pairs.
        let npairs = 3 * CHUNK;
        let pi: Vec<u32> = (0..npairs).map(|q| if q < CHUNK { 0 } else { 1 }).collect();
        let pj: Vec<u32> = (0..npairs).map(|q| [3, 3, 2][q / CHUNK]).collect();
        // Wall pairs of particles 2, 1, 4, 0, 2 and 3 (the wall task is the last).
        let wi = [2, 1, 4, 0, 2, 3];
        let mut s = Segments::default();
        s.ensure(2, 5, (&pi, &pj), &wi);
        assert_eq!(s.bounds.len(), 4);
        assert_eq!(s.owner, vec![0, MIXED, 2, MIXED, NONE]);
        assert_eq!((s.task_bit(0), s.task_bit(2), s.task_bit(3)), (1, 4, WALLS_BIT));
        assert_eq!(s.all_bits(), 0b111 | WALLS_BIT);
        let of = |g: &Group| {
            let walls = s.wall_pairs[g.walls.0 as usize..g.walls.1 as usize].to_vec();
            (g.need, walls, s.mixed[g.mixed.0 as usize..g.mixed.1 as usize].to_vec())
        };
        let mut groups: Vec<_> = s.groups.iter().map(of).collect();
        groups.sort();
        assert_eq!(
            groups,
            vec![
                // Wall pair 3 (particle 0, owned by segment 0).
                (0b001 | WALLS_BIT, vec![3], vec![]),
                // Wall pairs 0 and 4 (particle 2, segment 2), in order.
                (0b100 | WALLS_BIT, vec![0, 4], vec![]),
                // Particle 1, near the second cut, with a wall pair: its whole sum.
                (0b110 | WALLS_BIT, vec![], vec![1]),
                // Particle 3, near the first cut, with a wall pair.
                (0b011 | WALLS_BIT, vec![], vec![3]),
                // Wall pair 2 (particle 4, no pairs): only the wall task.
                (WALLS_BIT, vec![2], vec![]),
            ]
            .into_iter()
            .collect::<std::collections::BTreeSet<_>>()
            .into_iter()
            .collect::<Vec<_>>()
        );
        // Every wall pair of a particle that is not near a cut is added once; every particle
        // near a cut is summed once.
        let mut walls: Vec<u32> = s.wall_pairs.clone();
        walls.sort();
        assert_eq!(walls, vec![0, 2, 3, 4]);
        assert_eq!(s.mixed.len(), 2);
        // Without wall pairs, the particles near a cut wait only for their segments.
        s.clear();
        s.ensure(2, 5, (&pi, &pj), &[]);
        let mut needs: Vec<u64> = s.groups.iter().map(|g| g.need).collect();
        needs.sort();
        assert_eq!(needs, vec![0b011, 0b110]);
    }
}
