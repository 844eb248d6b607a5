//! The kicks of several particles at once, on the vector unit (`simd::Wide`): lane l is particle
//! `q + l`, and every lane does `implicit_kick`'s (or `explicit_kick`'s) and `finish`'s IEEE
//! operations in their order, each lane's terms then added to the step's sums in particle order,
//! so the result is bit-identical to one particle at a time (tested). A semi-implicit kick is a
//! chain of dependent operations with two divisions; side by side in lanes, the chains of
//! neighbouring particles overlap instead of following one another. The explicit kick and the
//! drift are few operations per particle, on values the lanes load and store four at a time.

use std::mem::offset_of;

use super::{Kick, Kicked, SelfDamping, StepSummary};
use crate::engine::math::Vec2;
use crate::engine::simd::Wide;

/// What the kick reads of consecutive particles (each slice from the chunk's first particle).
#[derive(Clone, Copy)]
pub(super) struct KickInputs<'a> {
    pub damping: &'a [SelfDamping],
    pub mass: &'a [f64],
    pub inv_m: &'a [f64],
    pub inv_i: &'a [f64],
    pub force: &'a [Vec2],
    pub torque: &'a [f64],
    pub v: &'a [Vec2],
    pub w: &'a [f64],
}

/// Particles `q..q + N`'s kicked velocities, spins and the implicit correction's works
/// (`implicit_kick`'s `v + Δv`, `ω + Δω`, normal and tangential), lane by lane.
///
/// # Safety
/// `q + N` is at most every slice's length.
#[inline(always)]
pub(super) unsafe fn implicit_kicks<W: Wide<N>, const N: usize>(
    w: W,
    at: &KickInputs,
    q: usize,
    (gravity, h, rotation): (Vec2, f64, bool),
) -> [(Vec2, f64, f64, f64); N] {
    let lanes = |s: &[SelfDamping], k: usize| -> [*const f64; N] {
        // SAFETY: particle q + l exists (caller); k is the offset of one of its nine values.
        std::array::from_fn(|l| unsafe { (s.as_ptr().add(q + l) as *const f64).add(k) })
    };
    let (normal, tangential) = (offset_of!(SelfDamping, normal) / 8, offset_of!(SelfDamping, tangential) / 8);
    let vec2s = |s: &[Vec2]| -> [*const f64; N] {
        // SAFETY: particle q + l exists (caller).
        std::array::from_fn(|l| unsafe { s.as_ptr().add(q + l) } as *const f64)
    };
    // SAFETY (every load and gather): particles q..q + N exist in every slice (caller), and a
    // `SelfDamping`'s two arrays are `f64`s at the offsets `offset_of!` gives.
    let (n0, n1, n2, t0, t1, t2, t3, t4, t5) = unsafe {
        let (n, t) = (|k| w.gather(lanes(at.damping, normal + k)), |k| w.gather(lanes(at.damping, tangential + k)));
        (n(0), n(1), n(2), t(0), t(1), t(2), t(3), t(4), t(5))
    };
    let (m, inv_i, torque, spin) = unsafe {
        (
            w.load(at.mass.as_ptr().add(q)),
            w.load(at.inv_i.as_ptr().add(q)),
            w.load(at.torque.as_ptr().add(q)),
            w.load(at.w.as_ptr().add(q)),
        )
    };
    let zero = w.splat(0.0);
    let ((fx, fy), (vx, vy)) = unsafe { (w.gather2(vec2s(at.force)), w.gather2(vec2s(at.v))) };
    let hv = w.splat(h);
    let (add, sub, mul) = (|a, b| w.add(a, b), |a, b| w.sub(a, b), |a, b| w.mul(a, b));
    // The load `f + g m` and the body (m, 1/I⁻¹), as `kick_chunk` makes them.
    let (lx, ly) = (add(fx, mul(w.splat(gravity.x), m)), add(fy, mul(w.splat(gravity.y), m)));
    let inertia = w.div(w.splat(1.0), inv_i);
    let (r0, r1, r2) = (mul(lx, hv), mul(ly, hv), mul(torque, hv));
    let a00 = add(m, mul(hv, add(n0, t0)));
    let a01 = mul(hv, add(n1, t1));
    let a11 = add(m, mul(hv, add(n2, t2)));
    let (dx, dy, dw) = if rotation {
        let (a02, a12, a22) = (mul(hv, t3), mul(hv, t4), add(inertia, mul(hv, t5)));
        let m00 = sub(mul(a11, a22), mul(a12, a12));
        let m01 = sub(mul(a01, a22), mul(a12, a02));
        let m02 = sub(mul(a01, a12), mul(a11, a02));
        let det = add(sub(mul(a00, m00), mul(a01, m01)), mul(a02, m02));
        let inv = w.div(w.splat(1.0), det);
        let r1a22_a12r2 = sub(mul(r1, a22), mul(a12, r2));
        let dx = mul(add(sub(mul(r0, m00), mul(a01, r1a22_a12r2)), mul(a02, sub(mul(r1, a12), mul(a11, r2)))), inv);
        let dy = mul(add(sub(mul(a00, r1a22_a12r2), mul(r0, m01)), mul(a02, sub(mul(a01, r2), mul(r1, a02)))), inv);
        let dw = mul(
            add(
                sub(mul(a00, sub(mul(a11, r2), mul(r1, a12))), mul(a01, sub(mul(a01, r2), mul(r1, a02)))),
                mul(r0, m02),
            ),
            inv,
        );
        (dx, dy, dw)
    } else {
        let det = sub(mul(a00, a11), mul(a01, a01));
        (w.div(sub(mul(r0, a11), mul(a01, r1)), det), w.div(sub(mul(a00, r1), mul(a01, r0)), det), zero)
    };
    let half = w.splat(0.5);
    let (mx, my, mw) = (add(vx, mul(half, dx)), add(vy, mul(half, dy)), add(spin, mul(half, dw)));
    let cn = mul(add(mul(add(mul(n0, dx), mul(n1, dy)), mx), mul(add(mul(n1, dx), mul(n2, dy)), my)), hv);
    let ct = mul(
        add(
            add(
                mul(add(add(mul(t0, dx), mul(t1, dy)), mul(t3, dw)), mx),
                mul(add(add(mul(t1, dx), mul(t2, dy)), mul(t4, dw)), my),
            ),
            mul(add(add(mul(t3, dx), mul(t4, dy)), mul(t5, dw)), mw),
        ),
        hv,
    );
    let mut out = [[0.0; N]; 5];
    for (o, v) in out.iter_mut().zip([add(vx, dx), add(vy, dy), add(spin, dw), cn, ct]) {
        w.store(o, v);
    }
    std::array::from_fn(|l| (Vec2::new(out[0][l], out[1][l]), out[2][l], out[3][l], out[4][l]))
}

/// One chunk's particles for the kicks (each slice from the chunk's first particle, all of one
/// length).
pub(super) struct Chunk<'a> {
    pub x: &'a mut [Vec2],
    pub v: &'a mut [Vec2],
    pub w: &'a mut [f64],
    pub force: &'a mut [Vec2],
    pub torque: &'a mut [f64],
    pub inv_m: &'a [f64],
    pub inv_i: &'a [f64],
    pub mass: &'a [f64],
    pub verlet_ref: Option<&'a [Vec2]>,
}

/// The explicit kick and `finish` of particles `0..len / N · N` of the chunk, `N` at a time,
/// lane l particle `q + l` (`explicit_kick`'s operations, then `finish_lanes`). Returns where
/// the particles left to the scalar loop start.
///
/// # Safety
/// The processor runs `w`'s form; every slice of `c` has `c.x`'s length.
#[inline(always)]
pub(super) unsafe fn explicit_kicks<W: Wide<N>, const N: usize>(
    w: W,
    c: &mut Chunk,
    k: &Kick,
    s: &mut StepSummary,
    probe: &mut f64,
) -> usize {
    let groups = c.x.len() / N * N;
    let kick = w.splat(k.kick_s);
    let (gx, gy) = (w.splat(k.gravity.x), w.splat(k.gravity.y));
    let (add, mul) = (|a, b| w.add(a, b), |a, b| w.mul(a, b));
    for q in (0..groups).step_by(N) {
        // SAFETY (every load and gather): particles q..q + N exist in every slice (q + N ≤ len,
        // the caller's lengths); a `Vec2` is two `f64`s, x then y.
        let load = |v: &[f64]| unsafe { w.load(v.as_ptr().add(q)) };
        let ((fx, fy), (vx, vy)) = unsafe { (w.gather2(pairs(c.force, q)), w.gather2(pairs(c.v, q))) };
        let inv_m = load(c.inv_m);
        let vkx = add(vx, mul(add(mul(fx, inv_m), gx), kick));
        let vky = add(vy, mul(add(mul(fy, inv_m), gy), kick));
        let spin = load(c.w);
        let wk = if k.rotation { add(spin, mul(mul(load(c.torque), load(c.inv_i)), kick)) } else { spin };
        // SAFETY: as above.
        unsafe { finish_lanes(w, c, q, (vkx, vky, wk), k, s, probe) };
    }
    groups
}

/// Lane l: the address of `v[q + l]`'s first value.
#[inline(always)]
fn pairs<const N: usize>(v: &[Vec2], q: usize) -> [*const f64; N] {
    std::array::from_fn(|l| v.as_ptr().wrapping_add(q + l) as *const f64)
}

/// `finish` of particles `q..q + N`, kicked to velocities `(vkx, vky)` and spins `wk`: its IEEE
/// operations lane by lane in its order, each lane's terms then added to the step's sums `s` and
/// `probe` in particle order — the bits of one particle at a time (tested).
///
/// # Safety
/// The processor runs `w`'s form; particles `q..q + N` exist in every slice of `c`.
#[inline(always)]
pub(super) unsafe fn finish_lanes<W: Wide<N>, const N: usize>(
    w: W,
    c: &mut Chunk,
    q: usize,
    (vkx, vky, wk): (W::F, W::F, W::F),
    k: &Kick,
    s: &mut StepSummary,
    probe: &mut f64,
) {
    let (dt, half, zero) = (w.splat(k.dt_s), w.splat(0.5), w.splat(0.0));
    let (add, sub, mul) = (|a, b| w.add(a, b), |a, b| w.sub(a, b), |a, b| w.mul(a, b));
    // SAFETY (every load, gather and store): particles q..q + N exist in every slice (caller).
    unsafe {
        if k.clear_forces {
            let f = c.force.as_mut_ptr().add(q) as *mut f64;
            w.store_at(f, zero);
            w.store_at(f.add(N), zero);
            w.store_at(c.torque.as_mut_ptr().add(q), zero);
        }
    }
    let (sx, sy) = (mul(vkx, dt), mul(vky, dt));
    let (px, py) = unsafe { w.gather2(pairs(c.x, q)) };
    let (nx, ny) = (add(px, sx), add(py, sy));
    let m = unsafe { w.load(c.mass.as_ptr().add(q)) };
    let mut ke = mul(mul(half, m), add(mul(vkx, vkx), mul(vky, vky)));
    unsafe {
        w.store2(c.v.as_mut_ptr().add(q) as *mut f64, vkx, vky);
        w.store2(c.x.as_mut_ptr().add(q) as *mut f64, nx, ny);
        if k.rotation {
            w.store_at(c.w.as_mut_ptr().add(q), wk);
            ke = add(ke, w.div(mul(mul(half, wk), wk), w.load(c.inv_i.as_ptr().add(q))));
        }
    }
    let gravity = mul(m, add(mul(w.splat(k.gravity.x), sx), mul(w.splat(k.gravity.y), sy)));
    let step2 = add(mul(sx, sx), mul(sy, sy));
    let term = add(add(add(nx, vkx), add(ny, vky)), wk);
    let mut out = [[0.0; N]; 5];
    for (o, v) in out.iter_mut().zip([ke, gravity, step2, term]) {
        w.store(o, v);
    }
    if let Some(r) = c.verlet_ref {
        // SAFETY: as above (the reference has the chunk's length).
        let (rx, ry) = unsafe { w.gather2(pairs(r, q)) };
        let (dx, dy) = (sub(nx, rx), sub(ny, ry));
        w.store(&mut out[4], add(mul(dx, dx), mul(dy, dy)));
    }
    let [ke, gravity, step2, term, drift2] = out;
    for l in 0..N {
        s.kinetic_j += ke[l];
        s.gravity_work_j += gravity[l];
        if step2[l] > s.max_step2_m2 {
            s.max_step2_m2 = step2[l];
        }
        if c.verlet_ref.is_some() && drift2[l] > s.max_drift2_m2 {
            s.max_drift2_m2 = drift2[l];
        }
        *probe += term[l];
    }
}

/// `finish_lanes` of a group of `N` particles from `q` kicked one by one (`Kicked`, the
/// semi-implicit kick's): their velocities and spins gathered into lanes.
///
/// # Safety
/// As `finish_lanes`'.
#[inline(always)]
pub(super) unsafe fn finish_kicked<W: Wide<N>, const N: usize>(
    w: W,
    c: &mut Chunk,
    q: usize,
    kicked: &Kicked<N>,
    k: &Kick,
    s: &mut StepSummary,
    probe: &mut f64,
) {
    let mut lanes = [[0.0; N]; 3];
    for (l, (vk, wk, _)) in kicked.iter().enumerate() {
        (lanes[0][l], lanes[1][l], lanes[2][l]) = (vk.x, vk.y, *wk);
    }
    // SAFETY: three arrays of N values; the rest is the caller's.
    unsafe {
        let [vx, vy, wk] = lanes.map(|a| w.load(a.as_ptr()));
        finish_lanes(w, c, q, (vx, vy, wk), k, s, probe)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::engine::integrate::{kick_group, kick_one, Kick};
    use crate::engine::math::Rng;

    /// What `KickInputs` borrows: damping; mass, 1/I; force; torque; v; ω.
    type Owned = (Vec<SelfDamping>, Vec<f64>, Vec<f64>, Vec<Vec2>, Vec<f64>, Vec<Vec2>, Vec<f64>);

    /// Particles without contacts and with contacts of every kind (normal and tangential dashpots, zero and not,
    /// spins, lever arms), loads and velocities at random over several orders of magnitude.
    fn particles(seed: u64, n: usize) -> Owned {
        let mut rng = Rng::new(seed);
        let mut damping = Vec::new();
        let (mut mass, mut inv_i, mut force, mut torque, mut v, mut w) =
            (vec![], vec![], vec![], vec![], vec![], vec![]);
        for k in 0..n {
            let r: f64 = rng.range(1e-3, 6e-3);
            let m = 2650.0 * std::f64::consts::PI * r * r;
            let mut c = SelfDamping::default();
            // Every seventh particle has no contact (a rattler): its kick is the explicit one.
            for _ in 0..if k % 7 == 3 { 0 } else { 1 + k % 5 } {
                let a = rng.range(0.0, std::f64::consts::TAU);
                let n = Vec2::new(a.cos(), a.sin());
                let eta_s = if k % 3 == 0 { 0.0 } else { rng.range(0.0, 2e3) };
                c.add(n, rng.range(0.0, 5e3), n.perp(), if k % 2 == 0 { r } else { -r } * rng.range(0.9, 1.0), eta_s);
            }
            damping.push(c);
            mass.push(m);
            inv_i.push(1.0 / (0.5 * m * r * r));
            force.push(Vec2::new(rng.range(-50.0, 50.0), rng.range(-50.0, 50.0)));
            torque.push(rng.range(-0.1, 0.1));
            v.push(Vec2::new(rng.range(-1.0, 1.0), rng.range(-1.0, 1.0)));
            w.push(rng.range(-100.0, 100.0));
        }
        (damping, mass, inv_i, force, torque, v, w)
    }

    /// Every lane gives `implicit_kick`'s bits for its particle, with and without rotation; a
    /// group with a particle without contacts is kicked one at a time.
    fn lanes_match_one_at_a_time<W: Wide<N>, const N: usize>(w: W) {
        let n = 64;
        let (damping, mass, inv_i, force, torque, v, spin) = particles(2017, n);
        let inv_m: Vec<f64> = mass.iter().map(|m| 1.0 / m).collect();
        let at = KickInputs {
            damping: &damping,
            mass: &mass,
            inv_m: &inv_m,
            inv_i: &inv_i,
            force: &force,
            torque: &torque,
            v: &v,
            w: &spin,
        };
        let mut with_contacts = 0;
        let gravity = Vec2::new(0.0, -9.81);
        for (h, rotation) in [(3e-6, true), (2.5e-5, true), (3e-6, false)] {
            for q in (0..n).step_by(N) {
                // SAFETY: particles q..q + N exist (n is a multiple of N).
                let k = Kick { gravity, kick_s: h, dt_s: h, rotation, verlet_ref: None, clear_forces: false };
                // SAFETY: particles q..q + N exist (n is a multiple of N).
                let group = |at: &KickInputs, q| unsafe { implicit_kicks(w, at, q, (gravity, h, rotation)) };
                let lanes = kick_group(&at, (q, q + N), &k, &group);
                for (l, got) in lanes.into_iter().enumerate() {
                    let p = q + l;
                    let one = kick_one(&at, p, &k);
                    let bits = |(v, w, work): (Vec2, f64, Option<(f64, f64)>)| {
                        ([v.x, v.y, w].map(f64::to_bits), work.map(|(n, t)| [n, t].map(f64::to_bits)))
                    };
                    assert_eq!(bits(got), bits(one), "particle {p}, h {h}, rotation {rotation}");
                    with_contacts += one.2.is_some() as usize;
                }
            }
        }
        // Both kinds of particle, in lanes side by side.
        assert!(with_contacts > 0 && with_contacts < 3 * n, "{with_contacts} kicks of particles with contacts");
    }

    #[cfg(target_arch = "x86_64")]
    #[test]
    fn avx2_kicks_have_the_bits_of_one_particle_at_a_time() {
        if !std::arch::is_x86_feature_detected!("avx2") {
            eprintln!("no AVX2 here: not run");
            return;
        }
        // SAFETY: the processor has AVX2 (just detected).
        let w = unsafe { crate::engine::simd::avx2::Avx2::new_unchecked() };
        // SAFETY: as above; the test's body runs with the feature enabled.
        #[target_feature(enable = "avx2")]
        unsafe fn run(w: crate::engine::simd::avx2::Avx2) {
            lanes_match_one_at_a_time(w)
        }
        unsafe { run(w) }
    }

    #[cfg(target_arch = "aarch64")]
    #[test]
    fn neon_kicks_have_the_bits_of_one_particle_at_a_time() {
        lanes_match_one_at_a_time(crate::engine::simd::neon::Neon::new())
    }
}
