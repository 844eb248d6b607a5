//! Broad phase: which pairs may touch before the next rebuild (a Verlet list).
//!
//! Polydisperse-aware uniform grid: the cell size follows the *median* disc, and a disc is
//! entered into every cell its (skin-inflated) box covers, so a 1:100 size ratio costs a few
//! hundred cell entries for each large disc instead of a grid sized for the largest one.
//! A pair shared by several cells is reported only by the cell holding the lower-left
//! corner of the two boxes' intersection: no hashing, no duplicates, a fixed order.

use crate::engine::boundary::Walls;
use crate::engine::geometry::segment_distance;
use crate::engine::math::Vec2;

/// Reusable buffers of the grid, so a rebuild allocates nothing in steady state.
#[derive(serde::Serialize, serde::Deserialize, Clone, Debug, Default)]
pub struct Grid {
    cell_start: Vec<u32>,
    items: Vec<u32>,
    ranges: Vec<[u32; 4]>,
    scratch: Vec<f64>,
}

/// All pairs `(i, j)`, `i < j`, with `|x_i − x_j| < r_i + r_j + margin`, sorted.
pub fn candidate_pairs(x: &[Vec2], r: &[f64], margin_m: f64, grid: &mut Grid, out: &mut Vec<(u32, u32)>) {
    out.clear();
    let n = x.len();
    if n < 2 {
        return;
    }
    let half = 0.5 * margin_m;
    let (mut lo, mut hi) = (Vec2::new(f64::INFINITY, f64::INFINITY), Vec2::new(f64::NEG_INFINITY, f64::NEG_INFINITY));
    for k in 0..n {
        let e = r[k] + half;
        lo.x = lo.x.min(x[k].x - e);
        lo.y = lo.y.min(x[k].y - e);
        hi.x = hi.x.max(x[k].x + e);
        hi.y = hi.y.max(x[k].y + e);
    }
    // Cell edge: twice the median inflated radius, grown if the grid would be too large.
    grid.scratch.clear();
    grid.scratch.extend(r.iter().map(|&ri| ri + half));
    let mid = n / 2;
    let (_, median, _) = grid.scratch.select_nth_unstable_by(mid, |a, b| a.total_cmp(b));
    let mut h = 2.0 * *median;
    let (w, ht) = ((hi.x - lo.x).max(h), (hi.y - lo.y).max(h));
    // At most ≈ 4 cells per disc, however long and thin (or far-flung) the cloud: the area
    // bound alone lets a strip of width < h have w/h cells.
    let max_cells = 4.0 * n as f64 + 16.0;
    let cells = |h: f64| (w / h).ceil() * (ht / h).ceil();
    if cells(h) > max_cells {
        h = (w * ht / max_cells).sqrt().max(w.max(ht) / max_cells) * 1.001;
        for _ in 0..64 {
            if cells(h) <= max_cells {
                break;
            }
            h *= 1.25;
        }
    }
    let nx = ((w / h).ceil() as usize).max(1);
    let ny = ((ht / h).ceil() as usize).max(1);
    let inv_h = 1.0 / h;
    let cell = |v: f64, lo: f64, nmax: usize| (((v - lo) * inv_h) as usize).min(nmax - 1) as u32;

    grid.ranges.clear();
    grid.cell_start.clear();
    grid.cell_start.resize(nx * ny + 1, 0);
    for k in 0..n {
        let e = r[k] + half;
        let rg = [
            cell(x[k].x - e, lo.x, nx),
            cell(x[k].x + e, lo.x, nx),
            cell(x[k].y - e, lo.y, ny),
            cell(x[k].y + e, lo.y, ny),
        ];
        for cy in rg[2]..=rg[3] {
            for cx in rg[0]..=rg[1] {
                grid.cell_start[cy as usize * nx + cx as usize + 1] += 1;
            }
        }
        grid.ranges.push(rg);
    }
    for c in 0..nx * ny {
        grid.cell_start[c + 1] += grid.cell_start[c];
    }
    grid.items.clear();
    grid.items.resize(grid.cell_start[nx * ny] as usize, 0);
    let mut fill: Vec<u32> = grid.cell_start[..nx * ny].to_vec();
    for (k, rg) in grid.ranges.iter().enumerate() {
        for cy in rg[2]..=rg[3] {
            for cx in rg[0]..=rg[1] {
                let c = cy as usize * nx + cx as usize;
                grid.items[fill[c] as usize] = k as u32;
                fill[c] += 1;
            }
        }
    }
    // Each disc's pairs with the later discs that share a cell with it, disc by disc: the list
    // comes out in disc order, and only each disc's few partners need sorting (sorting the
    // whole list, found cell by cell, took as long as the search). Blocks of discs run in
    // parallel; their lists are joined in block order, so the result is the same for any split.
    let grid = &*grid;
    let search = |discs: std::ops::Range<usize>, out: &mut Vec<(u32, u32)>| {
        for i in discs {
            let ri = grid.ranges[i];
            let from = out.len();
            for cy in ri[2]..=ri[3] {
                for cx in ri[0]..=ri[1] {
                    let c = cy as usize * nx + cx as usize;
                    let members = &grid.items[grid.cell_start[c] as usize..grid.cell_start[c + 1] as usize];
                    // A cell's members are in disc order: skip to the later ones.
                    let later = &members[members.partition_point(|&j| j as usize <= i)..];
                    for &j in later {
                        let rj = &grid.ranges[j as usize];
                        // Report only from the cell at the lower-left corner of the overlap.
                        if ri[0].max(rj[0]) != cx || ri[2].max(rj[2]) != cy {
                            continue;
                        }
                        let reach = r[i] + r[j as usize] + margin_m;
                        if (x[j as usize] - x[i]).norm2() < reach * reach {
                            out.push((i as u32, j));
                        }
                    }
                }
            }
            out[from..].sort_unstable();
        }
    };
    let blocks = n.div_ceil(SEARCH_BLOCK);
    if crate::engine::team::runs_inline(blocks) {
        search(0..n, out);
    } else {
        let lists = crate::engine::team::map((0..blocks).collect(), |_, b: usize| {
            let mut list = Vec::new();
            search(b * SEARCH_BLOCK..((b + 1) * SEARCH_BLOCK).min(n), &mut list);
            list
        });
        out.extend(lists.into_iter().flatten());
    }
}

/// Discs per task of the parallel candidate search.
const SEARCH_BLOCK: usize = 1024;

/// Reference O(n²) search, for tests and tiny systems.
pub fn brute_force_pairs(x: &[Vec2], r: &[f64], margin_m: f64) -> Vec<(u32, u32)> {
    let mut out = Vec::new();
    for i in 0..x.len() {
        for j in i + 1..x.len() {
            let reach = r[i] + r[j] + margin_m;
            if (x[j] - x[i]).norm2() < reach * reach {
                out.push((i as u32, j as u32));
            }
        }
    }
    out
}

/// All (particle, segment) pairs closer than `r + margin`, sorted by particle then segment.
pub fn wall_candidates(x: &[Vec2], r: &[f64], walls: &Walls, margin_m: f64, out: &mut Vec<(u32, u32)>) {
    out.clear();
    for (s, seg) in walls.segments.iter().enumerate() {
        // Cheap box rejection before the exact distance.
        let lo = Vec2::new(seg.a.x.min(seg.b.x), seg.a.y.min(seg.b.y));
        let hi = Vec2::new(seg.a.x.max(seg.b.x), seg.a.y.max(seg.b.y));
        for k in 0..x.len() {
            let reach = r[k] + margin_m;
            let p = x[k];
            if p.x + reach < lo.x || p.x - reach > hi.x || p.y + reach < lo.y || p.y - reach > hi.y {
                continue;
            }
            if segment_distance(p, seg.a, seg.b) < reach {
                out.push((k as u32, s as u32));
            }
        }
    }
    out.sort_unstable();
}

/// Decides when the Verlet list is stale: a pair can only come into contact after the
/// two discs together moved more than the skin (and a wall contact after disc plus wall).
#[derive(serde::Serialize, serde::Deserialize, Clone, Debug, Default)]
pub struct VerletTracker {
    pub skin_m: f64,
    x_ref: Vec<Vec2>,
    r_ref: Vec<f64>,
    /// Each group's displacement and stretch at the last rebuild.
    wall_ref: Vec<(Vec2, f64)>,
    pub rebuilds: u64,
    pub valid: bool,
}

impl VerletTracker {
    pub fn new(skin_m: f64) -> Self {
        VerletTracker { skin_m, ..Default::default() }
    }

    pub fn record(&mut self, x: &[Vec2], r: &[f64], walls: &Walls) {
        self.x_ref.clear();
        self.x_ref.extend_from_slice(x);
        self.r_ref.clear();
        self.r_ref.extend_from_slice(r);
        self.wall_ref.clear();
        self.wall_ref.extend(walls.groups.iter().map(|g| (g.displacement_m, g.stretch_m)));
        self.rebuilds += 1;
        self.valid = true;
    }

    pub fn invalidate(&mut self) {
        self.valid = false;
    }

    /// The positions of the last rebuild, if they still describe `n` particles.
    pub fn reference(&self, n: usize) -> Option<&[Vec2]> {
        (self.valid && self.x_ref.len() == n).then_some(&self.x_ref[..])
    }

    pub fn needs_rebuild(&self, x: &[Vec2], r: &[f64], walls: &Walls) -> bool {
        if !self.valid || x.len() != self.x_ref.len() {
            return true;
        }
        let worst2 = x.iter().zip(&self.x_ref).map(|(a, b)| (*a - *b).norm2()).fold(0.0, f64::max);
        self.needs_rebuild_moved(worst2, r, true, walls)
    }

    /// `needs_rebuild` with the largest squared displacement since the rebuild already known
    /// (the drift measures it); radii are compared only if they may have changed.
    pub fn needs_rebuild_moved(&self, worst2_m2: f64, r: &[f64], radii_may_change: bool, walls: &Walls) -> bool {
        if !self.valid || r.len() != self.r_ref.len() {
            return true;
        }
        let growth =
            if radii_may_change { r.iter().zip(&self.r_ref).map(|(a, b)| a - b).fold(0.0, f64::max) } else { 0.0 };
        let disc = worst2_m2.sqrt() + growth;
        if 2.0 * disc >= self.skin_m {
            return true;
        }
        let wall = walls
            .groups
            .iter()
            .zip(&self.wall_ref)
            .map(|(g, (d0, s0))| (g.displacement_m - *d0).norm() + (g.stretch_m - s0))
            .fold(0.0, f64::max);
        disc + wall >= self.skin_m
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::engine::math::Rng;

    #[test]
    fn the_grid_stays_small_for_thin_and_far_flung_clouds() {
        // A strip 10⁵ radii long and one disc 10¹⁰⁰ m away: a few cells per disc, the pairs exact.
        let mut x: Vec<Vec2> = (0..64).map(|k| Vec2::new(k as f64 * 1e-3 * 1.9, 0.0)).collect();
        let mut r = vec![1e-3; 64];
        x.push(Vec2::new(1e2, 0.0));
        r.push(1e-3);
        for far in [1e2, 1e16, 1e100, 1e300] {
            x[64] = Vec2::new(far, -far * 1e-3);
            let (mut grid, mut got) = (Grid::default(), Vec::new());
            candidate_pairs(&x, &r, 2e-4, &mut grid, &mut got);
            assert_eq!(got, brute_force_pairs(&x, &r, 2e-4), "disc at {far:e}");
            assert!(grid.cell_start.len() <= 4 * x.len() + 17, "{} cells for a disc at {far:e}", grid.cell_start.len());
        }
    }

    #[test]
    fn grid_matches_brute_force_for_wide_size_ratios() {
        for (seed, ratio) in [(1u64, 1.0f64), (2, 24.0), (3, 100.0), (4, 300.0)] {
            let mut rng = Rng::new(seed);
            let rmin = 0.001;
            let n = 1500;
            let (mut x, mut r) = (Vec::new(), Vec::new());
            for _ in 0..n {
                // Log-uniform radii: many small, some very large.
                let rr = rmin * ratio.powf(rng.uniform().powi(3));
                x.push(Vec2::new(rng.range(0.0, 0.4), rng.range(0.0, 0.3)));
                r.push(rr);
            }
            let want = brute_force_pairs(&x, &r, 0.0005);
            assert!(!want.is_empty());
            // Inline, and in two blocks on a team of two and three threads.
            for threads in [1, 2, 3] {
                let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
                let (mut grid, mut got) = (Grid::default(), Vec::new());
                pool.install(|| candidate_pairs(&x, &r, 0.0005, &mut grid, &mut got));
                assert_eq!(got, want, "seed {seed} ratio {ratio}, {threads} threads");
            }
        }
    }
}
