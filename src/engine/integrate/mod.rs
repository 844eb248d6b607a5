//! Leapfrog (central difference) integration and the stable time step.
//!
//! Velocities live at half steps: `v ← v + Δt·a(x, v_lagged)`, then `x ← x + Δt·v`.
//! The dashpots read the lagged velocity, which makes the restitution error first order in
//! Δt (docs/physics.md §3); the accuracy benchmark measures it.
//!
//! With the study's constant η the smallest discs are over-damped and the explicit dashpot,
//! not the stiffness, bounds Δt (`Δt ≤ 2m/η`). `Dashpot::SemiImplicit` takes each particle's
//! own dashpots at the new velocity — `(M + h C_aa) Δq = h F(x, q_lagged)`, C_aa the 3×3
//! dashpot matrix of its contacts over (v_x, v_y, ω), the other bodies' velocities still lagged,
//! each contact's share scaled so that its relative rate takes a backward-Euler step (see
//! the gather in `ContactStore::compute_forces`). That is L-stable in the damping: stable for `h ≤ 2/ω`
//! whatever η, and a stiff dashpot stops a pair rather than reversing it. Its price is that
//! a cluster moving rigidly responds as if its over-damped members were heavier (by about
//! `h η (1 + m/m_other)`) until relative motion appears; the accuracy benchmark measures what
//! that does.

use crate::engine::contact::LawTable;
use crate::engine::math::Vec2;
use crate::engine::particles::Particles;
use crate::engine::simd::Path;
use crate::engine::team::CHUNK;

mod lanes;
use lanes::KickInputs;

/// Stable step of one damped mode, `Δt ≤ (2/ω)(√(1+ζ²) − ζ)`, written in the form that
/// stays finite for `k = 0` or `η = 0`: `2 / (c/2 + √(ω² + c²/4))` with `ω² = k/m`, `c = η/m`.
pub fn mode_limit_s(stiffness_n_m: f64, damping_n_s_m: f64, mass_kg: f64) -> f64 {
    let omega2 = stiffness_n_m / mass_kg;
    let c = damping_n_s_m / mass_kg;
    let denom = 0.5 * c + (omega2 + 0.25 * c * c).sqrt();
    if denom > 0.0 {
        2.0 / denom
    } else {
        f64::INFINITY
    }
}

/// Duration of a binary impact of the linear spring–dashpot with reduced mass `mass_kg`
/// (docs/physics.md §3): from first touch until the overlap (`tension`) or the force (no
/// tension: the contact lets go when `k δ + η δ̇` reaches zero) returns to zero. Closed forms for
/// every damping regime (Schwager & Pöschel 2007), with `ω₀² = k/m`, `β = η/2m`:
/// under-damped `(π − atan2(2βω_d, ω₀² − 2β²))/ω_d` without tension and `π/ω_d` with it
/// (`ω_d² = ω₀² − β²`); critically damped `2/β`, over-damped `atanh(2βω_t/(2β² − ω₀²))/ω_t`
/// (`ω_t² = β² − ω₀²`) without tension; infinite with tension from critical damping on, where
/// the overlap only decays.
pub fn contact_time_s(stiffness_n_m: f64, damping_n_s_m: f64, mass_kg: f64, tension: bool) -> f64 {
    let w02 = stiffness_n_m / mass_kg;
    let beta = 0.5 * damping_n_s_m / mass_kg;
    if w02.is_nan() || w02 <= 0.0 {
        return f64::INFINITY;
    }
    if beta * beta < w02 {
        let wd = (w02 - beta * beta).sqrt();
        if tension {
            std::f64::consts::PI / wd
        } else {
            (std::f64::consts::PI - (2.0 * beta * wd).atan2(w02 - 2.0 * beta * beta)) / wd
        }
    } else if tension {
        f64::INFINITY
    } else if beta * beta == w02 {
        2.0 / beta
    } else {
        let wt = (beta * beta - w02).sqrt();
        (2.0 * beta * wt / (2.0 * beta * beta - w02)).atanh() / wt
    }
}

/// How the dashpots enter the velocity update.
#[derive(serde::Serialize, serde::Deserialize, Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Dashpot {
    /// docs/physics.md §3 as written: dashpots read the lagged velocity; damping enters the Δt limit.
    Explicit,
    /// Each particle's own dashpots at the new velocity (see the module doc); Δt from stiffness.
    /// The default: `benches/accuracy.rs` shows the small shear's curves within the seed scatter
    /// of the explicit reference at a twentieth of its run time.
    #[default]
    SemiImplicit,
}

impl Dashpot {
    pub fn name(self) -> &'static str {
        match self {
            Dashpot::Explicit => "explicit",
            Dashpot::SemiImplicit => "semi_implicit",
        }
    }
    /// The dashpot coefficient the Δt limit must count (none when the update is implicit in it).
    #[inline]
    pub fn limit_damping(self, eta: f64) -> f64 {
        match self {
            Dashpot::Explicit => eta,
            Dashpot::SemiImplicit => 0.0,
        }
    }
}

/// One particle's own dashpot matrix over q = (v_x, v_y, ω) from its active contacts: the
/// normal part (translation only: xx, xy, yy) and the tangential part (xx, xy, yy, xω, yω, ωω),
/// kept apart so the energy ledger can book each. Symmetric and positive semi-definite.
#[derive(serde::Serialize, serde::Deserialize, Clone, Copy, Debug, Default, PartialEq)]
#[repr(C)]
pub struct SelfDamping {
    pub normal: [f64; 3],
    pub tangential: [f64; 6],
}

impl SelfDamping {
    /// Adds a contact with normal dashpot `eta_n` along `n`, and tangential dashpot `eta_s`
    /// along `u = (t_x, t_y, arm)` (the slip rate's gradient in this particle's velocities).
    /// Entry k gains `(coefficient · a) · b`, written as loops over the entries so that the
    /// compiler may add several at a time (the same operations per entry either way).
    ///
    /// A zero `eta_s` (a sliding contact, or a law without a tangential dashpot) is skipped: its
    /// terms are ±0, and adding ±0 changes no entry — they start at +0 and a sum is −0 only
    /// when both its terms are, so no entry is ever −0 (for finite `t` and `arm_m`).
    #[inline(always)]
    pub fn add(&mut self, n: Vec2, eta_n: f64, t: Vec2, arm_m: f64, eta_s: f64) {
        let (a, b) = ([n.x, n.x, n.y], [n.x, n.y, n.y]);
        for k in 0..3 {
            self.normal[k] += eta_n * a[k] * b[k];
        }
        if eta_s == 0.0 {
            return;
        }
        let a = [t.x, t.x, t.y, t.x, t.y, arm_m];
        let b = [t.x, t.y, t.y, arm_m, arm_m, arm_m];
        for k in 0..6 {
            self.tangential[k] += eta_s * a[k] * b[k];
        }
    }
    fn is_zero(&self) -> bool {
        self.normal == [0.0; 3] && self.tangential == [0.0; 6]
    }
}

/// The semi-implicit kick of one particle (mass and moment of inertia; force and torque):
/// solves `(M + h C) Δq = h f` for Δq = (Δv, Δω) and
/// returns it with the work the implicit correction `−C Δq` did over the step, normal and
/// tangential (J, positive when it dissipates). `q_old` is the velocity before the kick.
#[inline(always)]
pub fn implicit_kick(
    c: &SelfDamping,
    (mass_kg, inertia): (f64, f64),
    (f, torque): (Vec2, f64),
    q_old: (Vec2, f64),
    h: f64,
    rotation: bool,
) -> (Vec2, f64, f64, f64) {
    let (n, t) = (&c.normal, &c.tangential);
    let (r0, r1, r2) = (f.x * h, f.y * h, torque * h);
    let a00 = mass_kg + h * (n[0] + t[0]);
    let a01 = h * (n[1] + t[1]);
    let a11 = mass_kg + h * (n[2] + t[2]);
    let (dx, dy, dw) = if rotation {
        let (a02, a12, a22) = (h * t[3], h * t[4], inertia + h * t[5]);
        // Cramer's rule on the symmetric positive definite 3×3.
        let m00 = a11 * a22 - a12 * a12;
        let m01 = a01 * a22 - a12 * a02;
        let m02 = a01 * a12 - a11 * a02;
        let det = a00 * m00 - a01 * m01 + a02 * m02;
        let inv = 1.0 / det;
        let dx = (r0 * m00 - a01 * (r1 * a22 - a12 * r2) + a02 * (r1 * a12 - a11 * r2)) * inv;
        let dy = (a00 * (r1 * a22 - a12 * r2) - r0 * m01 + a02 * (a01 * r2 - r1 * a02)) * inv;
        let dw = (a00 * (a11 * r2 - r1 * a12) - a01 * (a01 * r2 - r1 * a02) + r0 * m02) * inv;
        (dx, dy, dw)
    } else {
        let det = a00 * a11 - a01 * a01;
        ((r0 * a11 - a01 * r1) / det, (a00 * r1 - a01 * r0) / det, 0.0)
    };
    // Work of −C Δq with the mid-step velocity q_old + Δq/2 (the leapfrog energy identity).
    let (mx, my, mw) = (q_old.0.x + 0.5 * dx, q_old.0.y + 0.5 * dy, q_old.1 + 0.5 * dw);
    let cn = ((n[0] * dx + n[1] * dy) * mx + (n[1] * dx + n[2] * dy) * my) * h;
    let ct = ((t[0] * dx + t[1] * dy + t[3] * dw) * mx
        + (t[1] * dx + t[2] * dy + t[4] * dw) * my
        + (t[3] * dx + t[4] * dy + t[5] * dw) * mw)
        * h;
    (Vec2::new(dx, dy), dw, cn, ct)
}

/// Which contact mode sets the limit, for reports.
#[derive(serde::Serialize, serde::Deserialize, Clone, Copy, Debug, PartialEq, Eq)]
pub enum LimitingMode {
    DiscDiscNormal,
    DiscDiscTangential,
    DiscWallNormal,
    DiscWallTangential,
    /// The summed stiffness and damping of one particle's candidate contacts (coordination).
    Coordination {
        particle_id: u64,
    },
    /// No contact can form (a single disc and no walls).
    None,
}

impl std::fmt::Display for LimitingMode {
    /// What limits the stable step, in the words a summary uses ("set by …").
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            LimitingMode::DiscDiscNormal => f.write_str("the normal contact of the lightest disc pair"),
            LimitingMode::DiscDiscTangential => f.write_str("the tangential contact of the lightest disc pair"),
            LimitingMode::DiscWallNormal => f.write_str("the normal contact of the lightest disc with a wall"),
            LimitingMode::DiscWallTangential => f.write_str("the tangential contact of the lightest disc with a wall"),
            LimitingMode::Coordination { particle_id } => {
                write!(f, "the contacts of particle {particle_id} together (its coordination)")
            }
            LimitingMode::None => f.write_str("nothing (no contact can form)"),
        }
    }
}

#[derive(serde::Serialize, serde::Deserialize, Clone, Copy, Debug, PartialEq)]
pub struct StepLimit {
    pub dt_s: f64,
    pub mode: LimitingMode,
}

/// The two-body stability limit over the current particle set (docs/physics.md §3).
///
/// For every pair of materials the two smallest discs give the smallest effective masses:
/// normal `m* = m_i m_j/(m_i+m_j)` (wall: `m`), tangential `1/m_t = 3/m_i + 3/m_j` (wall: `m/3`).
/// The limit is increasing in the mass, so these pairs bound every contact that can form.
/// Tangential modes count only where friction is on. A particle touching several others has a
/// lower limit still: `ContactStore::coordination_limit` bounds that from the Verlet list.
pub fn stable_limit(p: &Particles, laws: &LawTable, wall_materials: &[u16], dashpot: Dashpot) -> StepLimit {
    let nm = laws.n_materials;
    let small = two_smallest_masses(p, nm);
    let mut best = StepLimit { dt_s: f64::INFINITY, mode: LimitingMode::None };
    let mut consider = |dt: f64, mode| {
        if dt < best.dt_s {
            best = StepLimit { dt_s: dt, mode };
        }
    };
    for a in 0..nm {
        for b in a..nm {
            let (ma, mb) = if a == b { (small[a][0], small[a][1]) } else { (small[a][0], small[b][0]) };
            if !ma.is_finite() || !mb.is_finite() {
                continue;
            }
            let law = laws.pair(a as u16, b as u16);
            let reduced = ma * mb / (ma + mb);
            let k = law.resolve(reduced);
            consider(mode_limit_s(k.kn, dashpot.limit_damping(k.eta_n), reduced), LimitingMode::DiscDiscNormal);
            if k.mu > 0.0 {
                let mt = 1.0 / (3.0 / ma + 3.0 / mb);
                consider(mode_limit_s(k.ks, dashpot.limit_damping(k.eta_s), mt), LimitingMode::DiscDiscTangential);
            }
        }
        for &wm in wall_materials {
            let m = small[a][0];
            if !m.is_finite() {
                continue;
            }
            let k = laws.wall(a as u16, wm).resolve(m);
            consider(mode_limit_s(k.kn, dashpot.limit_damping(k.eta_n), m), LimitingMode::DiscWallNormal);
            if k.mu > 0.0 {
                consider(mode_limit_s(k.ks, dashpot.limit_damping(k.eta_s), m / 3.0), LimitingMode::DiscWallTangential);
            }
        }
    }
    best
}

/// The two smallest masses of each material (kg; infinite where it has fewer discs).
fn two_smallest_masses(p: &Particles, n_materials: usize) -> Vec<[f64; 2]> {
    let mut small = vec![[f64::INFINITY; 2]; n_materials];
    for k in 0..p.len() {
        let s = &mut small[p.material[k] as usize];
        let m = p.mass_kg[k];
        if m < s[0] {
            s[1] = s[0];
            s[0] = m;
        } else if m < s[1] {
            s[1] = m;
        }
    }
    small
}

/// The shortest normal contact time any two bodies present can have (`contact_time_s`, s): the
/// lightest disc pair of every material pair, and the lightest disc of each material against
/// every wall material. The time falls with the reduced mass, so these pairs bound every
/// contact that can form; infinite when none can.
pub fn shortest_contact_time_s(p: &Particles, laws: &LawTable, wall_materials: &[u16]) -> f64 {
    let nm = laws.n_materials;
    let small = two_smallest_masses(p, nm);
    let mut shortest = f64::INFINITY;
    for a in 0..nm {
        for b in a..nm {
            let (ma, mb) = if a == b { (small[a][0], small[a][1]) } else { (small[a][0], small[b][0]) };
            if ma.is_finite() && mb.is_finite() {
                let law = laws.pair(a as u16, b as u16);
                let reduced = ma * mb / (ma + mb);
                let k = law.resolve(reduced);
                shortest = shortest.min(contact_time_s(k.kn, k.eta_n, reduced, law.allow_tension));
            }
        }
        for &wm in wall_materials {
            let m = small[a][0];
            if m.is_finite() {
                let law = laws.wall(a as u16, wm);
                let k = law.resolve(m);
                shortest = shortest.min(contact_time_s(k.kn, k.eta_n, m, law.allow_tension));
            }
        }
    }
    shortest
}

/// Sums over one integration step, reduced in a fixed order.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct StepSummary {
    /// Kinetic energy (translation + rotation) at the new half-step velocities (J).
    pub kinetic_j: f64,
    /// Work of gravity over the step, `Σ m g·Δx` (J).
    pub gravity_work_j: f64,
    /// First particle (index) with a non-finite position or velocity.
    pub non_finite: Option<usize>,
    /// Work of the semi-implicit dashpot correction, normal and tangential (J, dissipated).
    pub implicit_normal_j: f64,
    pub implicit_tangential_j: f64,
    /// Largest squared displacement from the Verlet reference (see `VerletTracker`), m².
    pub max_drift2_m2: f64,
    /// Largest squared displacement of this step, m² (the guard's tunnelling test).
    pub max_step2_m2: f64,
}

/// What the kick needs besides the particles.
#[derive(Clone, Copy)]
pub struct Kick<'a> {
    pub gravity: Vec2,
    /// The kick's span (the mean of the previous and the new Δt) and the drift's Δt.
    pub kick_s: f64,
    pub dt_s: f64,
    pub rotation: bool,
    /// Positions at the last neighbour rebuild: the drift reports the largest displacement.
    pub verlet_ref: Option<&'a [Vec2]>,
    /// Zero each particle's force and torque (and semi-implicit, its own dashpot matrix) once
    /// they are used, for the force evaluation that follows: the kick has their cache lines at
    /// hand (a pass of its own was ≈ 2 % of a step on two threads, with a synchronisation, and
    /// more on one).
    pub clear_forces: bool,
}

/// One leapfrog step for every particle: kick with the current forces over `kick_s`, then
/// drift over `dt_s`; `damping`, each particle's own dashpot matrix, makes the kick the
/// semi-implicit update's (`None`: explicit).
pub fn leapfrog(p: &mut Particles, k: &Kick, damping: Option<&mut [SelfDamping]>) -> StepSummary {
    let bodies = (&p.inv_mass[..], &p.inv_inertia[..], &p.mass_kg[..]);
    let n_chunks = p.x.len().div_ceil(CHUNK);
    let damping: Vec<Option<&mut [SelfDamping]>> = match damping {
        Some(d) => d.chunks_mut(CHUNK).map(Some).collect(),
        None => (0..n_chunks).map(|_| None).collect(),
    };
    let chunks: Vec<_> =
        p.x.chunks_mut(CHUNK)
            .zip(p.v.chunks_mut(CHUNK))
            .zip(p.omega.chunks_mut(CHUNK))
            .zip(p.force.chunks_mut(CHUNK).zip(p.torque.chunks_mut(CHUNK)))
            .zip(damping)
            .collect();
    let sums = crate::engine::team::map(chunks, |c, ((((x, v), w), loads), damping)| {
        kick_chunk(c * CHUNK, (x, v, w), loads, bodies, damping, k, crate::engine::simd::path())
    });
    sums.into_iter().fold(StepSummary::default(), |a, b| StepSummary {
        kinetic_j: a.kinetic_j + b.kinetic_j,
        gravity_work_j: a.gravity_work_j + b.gravity_work_j,
        non_finite: a.non_finite.or(b.non_finite),
        implicit_normal_j: a.implicit_normal_j + b.implicit_normal_j,
        implicit_tangential_j: a.implicit_tangential_j + b.implicit_tangential_j,
        max_drift2_m2: a.max_drift2_m2.max(b.max_drift2_m2),
        max_step2_m2: a.max_step2_m2.max(b.max_step2_m2),
    })
}

/// Every particle's inverse mass, inverse inertia and mass.
type Bodies<'a> = (&'a [f64], &'a [f64], &'a [f64]);

/// Kicks and drifts the particles `first..` of one chunk: positions, velocities and spins, with
/// their forces and torques; several particles at a time on the vector unit where `form` (the
/// pair loop's, `engine::simd::path`) has one: four with AVX2 (also on AVX-512 processors), two
/// with NEON (`lanes`), the same bits as one at a time.
#[inline(always)]
fn kick_chunk(
    first: usize,
    (x, v, w): (&mut [Vec2], &mut [Vec2], &mut [f64]),
    (force, torque): (&mut [Vec2], &mut [f64]),
    (inv_m, inv_i, mass): Bodies,
    damping: Option<&mut [SelfDamping]>,
    k: &Kick,
    form: Path,
) -> StepSummary {
    let mut s = StepSummary::default();
    // Every slice cut to the chunk's length: one bounds check per index covers them all.
    let len = x.len();
    let (v, w) = (&mut v[..len], &mut w[..len]);
    let (force, torque) = (&mut force[..len], &mut torque[..len]);
    let (inv_m, inv_i, mass) = (&inv_m[first..][..len], &inv_i[first..][..len], &mass[first..][..len]);
    let verlet_ref = k.verlet_ref.map(|r| &r[first..][..len]);
    let mut probe = 0.0;
    let Some(damping) = damping else {
        let mut c = lanes::Chunk { x, v, w, force, torque, inv_m, inv_i, mass, verlet_ref };
        // Whole groups of the lanes' width, then the rest one at a time (in particle order).
        let start = match form {
            // SAFETY: the processor has AVX2 (every AVX-512 processor has); the slices are cut
            // to one length above.
            #[cfg(target_arch = "x86_64")]
            Path::Avx2 | Path::Avx512 if std::arch::is_x86_feature_detected!("avx2") => unsafe {
                explicit_chunk_avx2(&mut c, k, &mut s, &mut probe)
            },
            // SAFETY: NEON is part of aarch64; the slices are of one length.
            #[cfg(target_arch = "aarch64")]
            Path::Neon => unsafe {
                lanes::explicit_kicks(crate::engine::simd::neon::Neon::new(), &mut c, k, &mut s, &mut probe)
            },
            _ => 0,
        };
        for q in start..len {
            let (vk, wk) = explicit_kick((c.v[q], c.w[q]), (c.force[q], c.torque[q]), (inv_m[q], inv_i[q]), k);
            finish_one(&mut c, q, (vk, wk, None), k, &mut s, &mut probe);
        }
        let lanes::Chunk { x, v, w, .. } = c;
        return finish_chunk(first, (x, v, w), s, probe);
    };
    let chunk = (lanes::Chunk { x, v, w, force, torque, inv_m, inv_i, mass, verlet_ref }, damping);
    match form {
        // SAFETY: the processor has AVX2 (every AVX-512 processor has).
        #[cfg(target_arch = "x86_64")]
        Path::Avx2 | Path::Avx512 if std::arch::is_x86_feature_detected!("avx2") => unsafe {
            implicit_chunk_avx2(first, chunk, k, s, probe)
        },
        #[cfg(target_arch = "aarch64")]
        Path::Neon => {
            let w = crate::engine::simd::neon::Neon::new();
            // SAFETY (both): particles q..q + 2 exist (`implicit_chunk`).
            implicit_chunk::<2>(
                first,
                chunk,
                k,
                (s, probe),
                |at, q| unsafe { lanes::implicit_kicks(w, at, q, (k.gravity, k.kick_s, k.rotation)) },
                |c, q, kicked, s, probe| unsafe { lanes::finish_kicked(w, c, q, kicked, k, s, probe) },
            )
        }
        _ => implicit_chunk::<1>(
            first,
            chunk,
            k,
            (s, probe),
            |at, q| [implicit_one(at, q, k)],
            |c, q, kicked, s, probe| finish_one(c, q, kicked[0], k, s, probe),
        ),
    }
}

/// Each particle's kicked velocity and spin, and the implicit correction's work (`None`: the
/// explicit kick of a particle without contacts).
type Kicked<const N: usize> = [(Vec2, f64, Option<(f64, f64)>); N];

/// The kicks of particles `q..end` (at most `N`): all `N` by `group` where all have contacts,
/// else one at a time (`kick_one`).
#[inline(always)]
fn kick_group<const N: usize>(
    at: &KickInputs,
    (q, end): (usize, usize),
    k: &Kick,
    group: &impl Fn(&KickInputs, usize) -> [(Vec2, f64, f64, f64); N],
) -> Kicked<N> {
    let mut kicked = [(Vec2::ZERO, 0.0, None); N];
    if end - q == N && at.damping[q..end].iter().all(|d| !d.is_zero()) {
        for (l, (vk, wk, en, et)) in group(at, q).into_iter().enumerate() {
            kicked[l] = (vk, wk, Some((en, et)));
        }
        return kicked;
    }
    for p in q..end {
        kicked[p - q] = kick_one(at, p, k);
    }
    kicked
}

/// The kick of particle `p`: semi-implicit where it has contacts, else explicit.
#[inline(always)]
fn kick_one(at: &KickInputs, p: usize, k: &Kick) -> (Vec2, f64, Option<(f64, f64)>) {
    if at.damping[p].is_zero() {
        let (vk, wk) = explicit_kick((at.v[p], at.w[p]), (at.force[p], at.torque[p]), (at.inv_m[p], at.inv_i[p]), k);
        return (vk, wk, None);
    }
    let (vk, wk, en, et) = implicit_one(at, p, k);
    (vk, wk, Some((en, et)))
}

/// `implicit_kick` of particle `p`: its kicked velocity and spin, and the correction's works.
#[inline(always)]
fn implicit_one(at: &KickInputs, p: usize, k: &Kick) -> (Vec2, f64, f64, f64) {
    let body = (at.mass[p], 1.0 / at.inv_i[p]);
    let load = (at.force[p] + k.gravity * at.mass[p], at.torque[p]);
    let (dv, dw, en, et) = implicit_kick(&at.damping[p], body, load, (at.v[p], at.w[p]), k.kick_s, k.rotation);
    (at.v[p] + dv, at.w[p] + dw, en, et)
}

/// One chunk's particles for the semi-implicit kick: `kick_chunk`'s slices, and their own
/// dashpot matrices.
type ImplicitChunk<'a> = (lanes::Chunk<'a>, &'a mut [SelfDamping]);

/// `finish` of particle `q` of a chunk, kicked to `(vk, wk)`.
#[inline(always)]
fn finish_one(
    c: &mut lanes::Chunk,
    q: usize,
    (vk, wk, _): (Vec2, f64, Option<(f64, f64)>),
    k: &Kick,
    s: &mut StepSummary,
    probe: &mut f64,
) {
    let lanes::Chunk { x, v, w, force, torque, inv_i, mass, verlet_ref, .. } = c;
    let (xq, vq, wq, fq, tq) = (&mut x[q], &mut v[q], &mut w[q], &mut force[q], &mut torque[q]);
    finish((xq, vq, wq), (fq, tq), (mass[q], inv_i[q]), (vk, wk), verlet_ref.map(|r| r[q]), k, s, probe);
}

/// `lanes::explicit_kicks` four particles at a time with AVX2.
///
/// # Safety
/// The processor has AVX2; every slice of `c` has `c.x`'s length.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn explicit_chunk_avx2(c: &mut lanes::Chunk, k: &Kick, s: &mut StepSummary, probe: &mut f64) -> usize {
    // SAFETY: the processor has AVX2, and the lengths are the caller's.
    unsafe { lanes::explicit_kicks(crate::engine::simd::avx2::Avx2::new_unchecked(), c, k, s, probe) }
}

/// `implicit_chunk` four particles at a time with AVX2.
///
/// # Safety
/// The processor has AVX2.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn implicit_chunk_avx2(first: usize, c: ImplicitChunk, k: &Kick, s: StepSummary, probe: f64) -> StepSummary {
    // SAFETY: the processor has AVX2 (caller).
    let w = unsafe { crate::engine::simd::avx2::Avx2::new_unchecked() };
    let (gravity, h, rotation) = (k.gravity, k.kick_s, k.rotation);
    // SAFETY (both): particles q..q + 4 exist (`implicit_chunk`).
    implicit_chunk::<4>(
        first,
        c,
        k,
        (s, probe),
        |at, q| unsafe { lanes::implicit_kicks(w, at, q, (gravity, h, rotation)) },
        |c, q, kicked, s, probe| unsafe { lanes::finish_kicked(w, c, q, kicked, k, s, probe) },
    )
}

/// The semi-implicit kick of one chunk: `N` particles at a time by `group` (their kicked
/// velocities, spins and corrections' works, `implicit_one`'s for each) where all `N` have
/// contacts, one at a time otherwise (`kick_one`); then the corrections' works added in order,
/// and the particles finished: a whole group by `finish_group` (`finish` of each, in order),
/// the chunk's tail one at a time.
#[inline(always)]
fn implicit_chunk<const N: usize>(
    first: usize,
    (mut c, damping): ImplicitChunk,
    k: &Kick,
    (mut s, mut probe): (StepSummary, f64),
    group: impl Fn(&KickInputs, usize) -> [(Vec2, f64, f64, f64); N],
    finish_group: impl Fn(&mut lanes::Chunk, usize, &Kicked<N>, &mut StepSummary, &mut f64),
) -> StepSummary {
    let len = c.x.len();
    let damping = &mut damping[..len];
    let mut q = 0;
    while q < len {
        let end = (q + N).min(len);
        let lanes::Chunk { v, w, force, torque, inv_m, inv_i, mass, .. } = &c;
        let at = KickInputs { damping, mass, inv_m, inv_i, force, torque, v, w };
        let kicked = kick_group(&at, (q, end), k, &group);
        for (p, &(_, _, work)) in (q..end).zip(&kicked) {
            if let Some((en, et)) = work {
                s.implicit_normal_j += en;
                s.implicit_tangential_j += et;
            }
            if k.clear_forces {
                damping[p] = SelfDamping::default();
            }
        }
        if end - q == N {
            finish_group(&mut c, q, &kicked, &mut s, &mut probe);
        } else {
            for p in q..end {
                finish_one(&mut c, p, kicked[p - q], k, &mut s, &mut probe);
            }
        }
        q = end;
    }
    let lanes::Chunk { x, v, w, .. } = c;
    finish_chunk(first, (x, v, w), s, probe)
}

/// The explicit kick of one particle: its velocity and spin after it.
#[inline(always)]
fn explicit_kick((v, w): (Vec2, f64), (f, torque): (Vec2, f64), (inv_m, inv_i): (f64, f64), k: &Kick) -> (Vec2, f64) {
    let wk = if k.rotation { w + torque * inv_i * k.kick_s } else { w };
    (v + (f * inv_m + k.gravity) * k.kick_s, wk)
}

/// One particle after its kick to velocity `vk` and spin `wk`: clears its force (if asked),
/// drifts it, and adds it to the step's sums.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn finish(
    (x, v, w): (&mut Vec2, &mut Vec2, &mut f64),
    (force, torque): (&mut Vec2, &mut f64),
    (m, inv_i): (f64, f64),
    (vk, wk): (Vec2, f64),
    verlet_ref: Option<Vec2>,
    k: &Kick,
    s: &mut StepSummary,
    probe: &mut f64,
) {
    if k.clear_forces {
        *force = Vec2::ZERO;
        *torque = 0.0;
    }
    let step = vk * k.dt_s;
    // The new position stays in a register for the sums and the test below.
    let xn = *x + step;
    *v = vk;
    *x = xn;
    let mut ke = 0.5 * m * vk.norm2();
    if k.rotation {
        *w = wk;
        ke += 0.5 * wk * wk / inv_i;
    }
    s.kinetic_j += ke;
    s.gravity_work_j += m * k.gravity.dot(step);
    let step2 = step.norm2();
    if step2 > s.max_step2_m2 {
        s.max_step2_m2 = step2;
    }
    if let Some(r) = verlet_ref {
        // A compare, not `f64::max` (whose NaN handling took five instructions): a NaN
        // drift is caught below either way.
        let d2 = (xn - r).norm2();
        if d2 > s.max_drift2_m2 {
            s.max_drift2_m2 = d2;
        }
    }
    // One sum over the chunk tests every value: an infinity or a NaN makes it non-finite
    // (so could an overflow of finite values, which the search below then clears). No
    // test per particle: per-value `is_finite` tests were a quarter of the kick's
    // instructions, and a test per particle cost ≈ 3 % of a step.
    let nv = xn + vk;
    *probe += (nv.x + nv.y) + wk;
}

/// The chunk's sums, with the first non-finite particle if its probe says there is one.
#[inline(always)]
fn finish_chunk(first: usize, (x, v, w): (&[Vec2], &[Vec2], &[f64]), mut s: StepSummary, probe: f64) -> StepSummary {
    if !probe.is_finite() {
        s.non_finite =
            (0..x.len()).find(|&q| !(x[q].is_finite() && v[q].is_finite() && w[q].is_finite())).map(|q| first + q);
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    #[cfg_attr(
        not(host_has_lanes),
        ignore = "needs AVX2, AVX-512F or NEON, which this processor lacks (the lanes never run here)"
    )]
    fn every_form_kicks_a_chunk_with_the_bits_of_one_particle_at_a_time() {
        // `kick_chunk` in every form this processor runs against the scalar one, explicit and
        // semi-implicit, with and without rotation, the Verlet reference and the clearing: every
        // position, velocity, spin, force, torque, dashpot matrix and sum, bit for bit. 61
        // particles, no multiple of any width: the lanes' groups and the scalar tail both run;
        // every fifth has no contact (semi-implicit, its group is kicked one at a time).
        let n = 61;
        let mut rng = crate::engine::math::Rng::new(29);
        let r: Vec<f64> = (0..n).map(|_| rng.range(1e-3, 6e-3)).collect();
        let mass: Vec<f64> = r.iter().map(|r| 2650.0 * std::f64::consts::PI * r * r).collect();
        let inv_m: Vec<f64> = mass.iter().map(|m| 1.0 / m).collect();
        let inv_i: Vec<f64> = mass.iter().zip(&r).map(|(m, r)| 2.0 / (m * r * r)).collect();
        let vec2 = |rng: &mut crate::engine::math::Rng, s: f64| Vec2::new(rng.range(-s, s), rng.range(-s, s));
        let x: Vec<Vec2> = (0..n).map(|_| vec2(&mut rng, 1.0)).collect();
        let reference: Vec<Vec2> = x.iter().map(|p| *p + vec2(&mut rng, 1e-3)).collect();
        let (v, f): (Vec<Vec2>, Vec<Vec2>) = (0..n).map(|_| (vec2(&mut rng, 1.0), vec2(&mut rng, 50.0))).unzip();
        let (spin, torque): (Vec<f64>, Vec<f64>) =
            (0..n).map(|_| (rng.range(-100.0, 100.0), rng.range(-0.1, 0.1))).unzip();
        let damping: Vec<SelfDamping> = (0..n)
            .map(|p| {
                let mut c = SelfDamping::default();
                for _ in 0..if p % 5 == 2 { 0 } else { 1 + p % 4 } {
                    let a = rng.range(0.0, std::f64::consts::TAU);
                    let n = Vec2::new(a.cos(), a.sin());
                    let eta_s = if p % 3 == 0 { 0.0 } else { rng.range(0.0, 2e3) };
                    c.add(n, rng.range(0.0, 5e3), n.perp(), r[p] * rng.range(-1.0, 1.0), eta_s);
                }
                c
            })
            .collect();
        let run = |form: Path, implicit: bool, (rotation, verlet, clear): (bool, bool, bool)| {
            let (mut x, mut v, mut w, mut f, mut t, mut d) =
                (x.clone(), v.clone(), spin.clone(), f.clone(), torque.clone(), damping.clone());
            let verlet_ref = verlet.then_some(&reference[..]);
            let k = Kick {
                gravity: Vec2::new(0.0, -9.81),
                kick_s: 2e-5,
                dt_s: 1.9e-5,
                rotation,
                verlet_ref,
                clear_forces: clear,
            };
            let bodies = (&inv_m[..], &inv_i[..], &mass[..]);
            let d_in = implicit.then_some(&mut d[..]);
            let s = kick_chunk(0, (&mut x, &mut v, &mut w), (&mut f, &mut t), bodies, d_in, &k, form);
            let sums = [
                s.kinetic_j,
                s.gravity_work_j,
                s.implicit_normal_j,
                s.implicit_tangential_j,
                s.max_drift2_m2,
                s.max_step2_m2,
            ];
            let values = x.iter().chain(&v).chain(&f).flat_map(|p| [p.x, p.y]).chain(w).chain(t);
            let matrices = d.iter().flat_map(|c| c.normal.iter().chain(&c.tangential).copied().collect::<Vec<_>>());
            (values.chain(matrices).chain(sums).map(f64::to_bits).collect::<Vec<_>>(), s.non_finite)
        };
        let forms: Vec<Path> = [Path::Avx2, Path::Avx512, Path::Neon].into_iter().filter(|p| p.runs_here()).collect();
        assert!(!forms.is_empty(), "this processor runs no form of the lanes: they cannot be compared here");
        for implicit in [false, true] {
            for flags in [(true, true, true), (false, true, false), (true, false, true)] {
                let scalar = run(Path::Scalar, implicit, flags);
                for &form in &forms {
                    assert!(
                        run(form, implicit, flags) == scalar,
                        "{form}, implicit {implicit}, (rotation, verlet, clear) {flags:?}"
                    );
                }
            }
        }
    }

    #[test]
    fn a_zero_tangential_dashpot_skipped_changes_no_bit() {
        // `SelfDamping::add` skips the six tangential terms of a contact with η_s = 0: against
        // all nine added, whatever the contacts' directions and arms (their ±0 products
        // included) and whether other contacts have a tangential dashpot, each entry's bits.
        let mut rng = crate::engine::math::Rng::new(11);
        for _ in 0..200 {
            let (mut skipped, mut full) = (SelfDamping::default(), SelfDamping::default());
            for _ in 0..1 + rng.next_u64() % 6 {
                let a = rng.range(0.0, std::f64::consts::TAU);
                let n = Vec2::new(a.cos(), a.sin());
                let arm = if rng.uniform() < 0.5 { -1.0 } else { 1.0 } * rng.range(1e-3, 5e-3);
                let eta_n = rng.range(0.0, 5e3);
                let eta_s = if rng.uniform() < 0.6 { 0.0 } else { rng.range(0.0, 2e3) };
                skipped.add(n, eta_n, n.perp(), arm, eta_s);
                let t = n.perp();
                let e = [eta_n, eta_n, eta_n, eta_s, eta_s, eta_s, eta_s, eta_s, eta_s];
                let x = [n.x, n.x, n.y, t.x, t.x, t.y, t.x, t.y, arm];
                let y = [n.x, n.y, n.y, t.x, t.y, t.y, arm, arm, arm];
                for k in 0..9 {
                    let term = e[k] * x[k] * y[k];
                    match k {
                        0..3 => full.normal[k] += term,
                        _ => full.tangential[k - 3] += term,
                    }
                }
            }
            let bits = |d: &SelfDamping| d.normal.iter().chain(&d.tangential).map(|v| v.to_bits()).collect::<Vec<_>>();
            assert_eq!(bits(&skipped), bits(&full), "{skipped:?} against {full:?}");
        }
    }

    #[test]
    fn implicit_kick_solves_its_system_and_books_the_correction() {
        // A particle with three contacts (normal and tangential dashpots, lever arms): the
        // returned Δq solves (M + hC) Δq = h f, and the booked work is that of −CΔq with the
        // mid-step velocity.
        let mut c = SelfDamping::default();
        for (a, eta_n, arm, eta_s) in [(0.3f64, 2e3, 0.004, 1e3), (2.1, 5e3, 0.0039, 0.0), (4.0, 1e2, 0.0041, 7e2)] {
            let n = Vec2::new(a.cos(), a.sin());
            c.add(n, eta_n, n.perp(), arm, eta_s);
        }
        let (m, inertia, h) = (0.05, 0.05 * 0.004f64.powi(2) / 2.0, 1e-5);
        let (f, torque, q) = (Vec2::new(3.0, -7.0), 0.02, (Vec2::new(0.1, 0.2), 5.0));
        let (dv, dw, en, et) = implicit_kick(&c, (m, inertia), (f, torque), q, h, true);
        let (n, t) = (c.normal, c.tangential);
        let cq = |d: [f64; 3]| {
            let cn = [n[0] * d[0] + n[1] * d[1], n[1] * d[0] + n[2] * d[1], 0.0];
            let ct = [
                t[0] * d[0] + t[1] * d[1] + t[3] * d[2],
                t[1] * d[0] + t[2] * d[1] + t[4] * d[2],
                t[3] * d[0] + t[4] * d[1] + t[5] * d[2],
            ];
            (cn, ct)
        };
        let d = [dv.x, dv.y, dw];
        let (cn, ct) = cq(d);
        let residual = [
            m * d[0] + h * (cn[0] + ct[0]) - h * f.x,
            m * d[1] + h * (cn[1] + ct[1]) - h * f.y,
            inertia * d[2] + h * ct[2] - h * torque,
        ];
        let scale = [h * f.x.abs(), h * f.y.abs(), h * torque.abs()];
        for k in 0..3 {
            assert!(residual[k].abs() <= 1e-12 * scale[k].max(1e-300), "row {k}: {residual:?}");
        }
        let mid = [q.0.x + 0.5 * d[0], q.0.y + 0.5 * d[1], q.1 + 0.5 * d[2]];
        let work = |c: [f64; 3]| h * (c[0] * mid[0] + c[1] * mid[1] + c[2] * mid[2]);
        assert!((en - work(cn)).abs() <= 1e-12 * work(cn).abs() && (et - work(ct)).abs() <= 1e-12 * work(ct).abs());
        // Without rotation the ω row drops out and Δω = 0.
        let (_, dw, _, _) = implicit_kick(&c, (m, inertia), (f, torque), q, h, false);
        assert_eq!(dw, 0.0);
    }

    #[test]
    fn the_kick_names_the_first_non_finite_particle_and_only_a_non_finite_one() {
        use crate::engine::particles::{NewParticle, Particles};
        let mut p = Particles::default();
        for k in 0..3 * CHUNK {
            p.push(NewParticle::at(Vec2::new(k as f64 * 0.01, 0.0), 0.004), 2650.0);
        }
        let kick = Kick {
            gravity: Vec2::ZERO,
            kick_s: 1e-6,
            dt_s: 1e-6,
            rotation: true,
            verlet_ref: None,
            clear_forces: false,
        };
        assert_eq!(leapfrog(&mut p, &kick, None).non_finite, None);
        // In the second chunk: a NaN torque and, later, an infinite force.
        let (a, b) = (CHUNK + 7, CHUNK + 9);
        p.torque[a] = f64::NAN;
        p.force[b] = Vec2::new(f64::INFINITY, 0.0);
        assert_eq!(leapfrog(&mut p, &kick, None).non_finite, Some(a));
        // Huge but finite values whose sum overflows are not reported.
        let mut q = Particles::default();
        for k in 0..4 {
            q.push(
                NewParticle { v: Vec2::new(1e308, 1e308), ..NewParticle::at(Vec2::new(k as f64, 0.0), 0.004) },
                2650.0,
            );
        }
        let still = Kick { dt_s: 0.0, kick_s: 0.0, ..kick };
        assert_eq!(leapfrog(&mut q, &still, None).non_finite, None);
    }

    #[test]
    fn a_clearing_kick_uses_every_force_then_zeroes_it() {
        use crate::engine::particles::{NewParticle, Particles};
        let mut p = Particles::default();
        for k in 0..2 * CHUNK + 5 {
            p.push(NewParticle::at(Vec2::new(k as f64 * 0.01, 0.0), 0.004), 2650.0);
            p.force[k] = Vec2::new(1.0 + k as f64, -2.0);
            p.torque[k] = 0.5 + k as f64;
        }
        let mut q = p.clone();
        let kick = Kick {
            gravity: Vec2::new(0.0, -9.81),
            kick_s: 1e-4,
            dt_s: 1e-4,
            rotation: true,
            verlet_ref: None,
            clear_forces: true,
        };
        let cleared = leapfrog(&mut p, &kick, None);
        let kept = leapfrog(&mut q, &Kick { clear_forces: false, ..kick }, None);
        // The same motion and sums, to the bit; only the loads differ.
        assert_eq!((p.x.clone(), p.v.clone(), p.omega.clone()), (q.x.clone(), q.v.clone(), q.omega.clone()));
        assert_eq!(cleared.kinetic_j.to_bits(), kept.kinetic_j.to_bits());
        assert!(p.force.iter().all(|f| *f == Vec2::ZERO) && p.torque.iter().all(|&t| t == 0.0));
        assert!(q.force.iter().all(|f| f.x != 0.0) && q.torque.iter().all(|&t| t != 0.0));
        assert!(p.v.iter().all(|v| v.x > 0.0), "every force was used before it was cleared");
    }

    #[test]
    fn mode_limit_matches_closed_form() {
        let (k, m) = (1e6f64, 0.01f64);
        let omega = (k / m).sqrt();
        assert!((mode_limit_s(k, 0.0, m) - 2.0 / omega).abs() < 1e-15);
        for zeta in [0.1, 1.0, 5.0] {
            let eta = zeta * 2.0 * (k * m).sqrt();
            let expect = 2.0 / omega * ((1.0 + zeta * zeta).sqrt() - zeta);
            assert!((mode_limit_s(k, eta, m) / expect - 1.0).abs() < 1e-12);
        }
        // Strongly over-damped: tends to 2m/η.
        assert!((mode_limit_s(1.0, 1e6, 1.0) / (2.0 / 1e6) - 1.0).abs() < 1e-6);
        assert_eq!(mode_limit_s(0.0, 0.0, 1.0), f64::INFINITY);
    }
}
