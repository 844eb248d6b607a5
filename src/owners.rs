//! Which task of a multi-thread force evaluation may add a pair's force straight into a
//! particle's sums.
//!
//! The pair list is cut into contiguous segments, two per thread so that one that finishes early
//! can take another's (whole `CHUNK`s, so the per-chunk sums are those of every other split). A particle all of whose pairs lie in one segment is
//! owned by it: that segment's task adds those pairs' forces into the particle directly, in pair
//! order — the order of its CSR entries. The few particles with pairs in two segments (near a
//! cut; the list is in particle order) are summed afterwards from the per-pair buffer, in the
//! same order. Either way every particle adds the same terms in the same order as one thread
//! does: bit-identical for any thread count.

use crate::contacts::CHUNK;
use crate::math::Vec2;

/// Segments per thread: a thread that finishes early takes another's (the team's blocks).
const SEGMENTS_PER_THREAD: usize = 2;

/// `owner` of a particle with pairs in more than one segment.
pub const MIXED: u32 = u32::MAX;
/// `owner` of a particle without pairs.
pub const NONE: u32 = u32::MAX - 1;

/// The segments of one pair list for one thread count, and each particle's owner.
#[derive(Clone, Debug, Default)]
pub struct Segments {
    /// The thread count and pair and particle counts these were made for (0 threads: none yet).
    made_for: (usize, usize, usize),
    /// Segment `s` is pairs `bounds[s]..bounds[s + 1]`.
    pub bounds: Vec<usize>,
    /// Per particle: its segment, `MIXED` or `NONE`.
    pub owner: Vec<u32>,
    /// The `MIXED` particles, ascending.
    pub mixed: Vec<u32>,
    /// Bit `q % 64` of word `q / 64`: segment of pair q owns both its particles (most pairs),
    /// so its task adds without looking their owners up. Segments start at whole chunks, so
    /// a segment's pairs start at a whole word.
    pub interior: Vec<u64>,
}

impl Segments {
    /// Forgets the segments (the pair list changed).
    pub fn clear(&mut self) {
        self.made_for = (0, 0, 0);
    }

    /// Makes the segments of pairs `(pi[q], pj[q])` over `n` particles for `threads` threads,
    /// unless they are already those.
    pub fn ensure(&mut self, threads: usize, n: usize, pi: &[u32], pj: &[u32]) {
        let npairs = pi.len();
        if self.made_for == (threads, npairs, n) {
            return;
        }
        self.made_for = (threads, npairs, n);
        let chunks = npairs.div_ceil(CHUNK);
        let parts = (SEGMENTS_PER_THREAD * threads).clamp(1, chunks.max(1));
        self.bounds.clear();
        self.bounds.extend((0..=parts).map(|s| (s * chunks / parts * CHUNK).min(npairs)));
        self.owner.clear();
        self.owner.resize(n, NONE);
        for s in 0..parts {
            for q in self.bounds[s]..self.bounds[s + 1] {
                for k in [pi[q] as usize, pj[q] as usize] {
                    let o = &mut self.owner[k];
                    *o = if *o == NONE || *o == s as u32 { s as u32 } else { MIXED };
                }
            }
        }
        self.mixed.clear();
        self.mixed.extend((0..n as u32).filter(|&k| self.owner[k as usize] == MIXED));
        self.interior.clear();
        self.interior.resize(npairs.div_ceil(64), 0);
        for s in 0..parts {
            for q in self.bounds[s]..self.bounds[s + 1] {
                if self.owner[pi[q] as usize] == s as u32 && self.owner[pj[q] as usize] == s as u32 {
                    self.interior[q / 64] |= 1 << (q % 64);
                }
            }
        }
    }
}

/// The particles' force and torque arrays, written by several tasks at once: each particle by
/// the one task whose segment owns it.
pub struct SharedSums {
    f: *mut Vec2,
    tq: *mut f64,
    n: usize,
}

// SAFETY: the arrays outlive the pass that holds this (it borrows them mutably for its whole
// life), and each element is written by one task only (`add`'s contract).
unsafe impl Send for SharedSums {}
unsafe impl Sync for SharedSums {}

impl SharedSums {
    pub fn new(f: &mut [Vec2], tq: &mut [f64]) -> SharedSums {
        assert_eq!(f.len(), tq.len(), "force and torque arrays of different lengths");
        SharedSums { f: f.as_mut_ptr(), tq: tq.as_mut_ptr(), n: f.len() }
    }

    /// Adds `df` and `dt` to particle `k`'s force and torque.
    ///
    /// # Safety
    /// `k` is below the arrays' length, and only the task that owns `k` (see `Segments`) may
    /// call this for `k` while `self` lives.
    #[inline(always)]
    pub unsafe fn add(&self, k: usize, df: Vec2, dt: f64) {
        debug_assert!(k < self.n);
        // SAFETY: `k` is in bounds, and no other task touches element `k` (the contract).
        unsafe {
            *self.f.add(k) += df;
            *self.tq.add(k) += dt;
        }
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
        s.ensure(2, 4, &pi, &pj);
        assert_eq!(s.bounds, vec![0, CHUNK, 2 * CHUNK, 3 * CHUNK]);
        assert_eq!(s.owner, vec![0, MIXED, 2, NONE]);
        assert_eq!(s.mixed, vec![1]);
        // No pair has both its particles owned (each touches particle 1).
        assert!(s.interior.iter().all(|&w| w == 0));
        // One thread, two segments: cut at a whole chunk, particle 2 now with 1.
        s.ensure(1, 4, &pi, &pj);
        assert_eq!(s.bounds, vec![0, CHUNK, 3 * CHUNK]);
        assert_eq!(s.owner, vec![0, MIXED, 1, NONE]);
        // More threads than chunks: one segment per chunk.
        s.ensure(8, 4, &pi, &pj);
        assert_eq!(s.bounds.len(), 4);
        // One chunk of pairs: one segment owns every particle with pairs.
        s.ensure(2, 4, &pi[..CHUNK], &pj[..CHUNK]);
        assert_eq!((s.owner.clone(), s.mixed.is_empty()), (vec![0, 0, NONE, NONE], true));
        assert_eq!(s.interior, vec![u64::MAX; CHUNK / 64]);
    }
}
