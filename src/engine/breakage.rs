//! Grain crushing on a world (docs/physics.md §4): who meets the criterion now (`find`, in id order) and
//! the mass-conserving eight-fragment replacement (`replace`, a transaction between steps). The
//! criterion itself is `criterion`'s; the relaxation that follows is the stage runner's.

use crate::engine::criterion::{anisotropy, fragment_pattern, BreakageSettings, Insertion, FRAGMENT_SCALE};
use crate::engine::events::{BreakageEvent, ContactAtBreak, Fragment};
use crate::engine::math::{Vec2, THICKNESS_M};
use crate::engine::particles::NewParticle;
use crate::engine::team::CHUNK;
use crate::engine::world::World;

/// A disc that is to break, found on the state before any replacement.
#[derive(Clone, Debug, PartialEq)]
pub struct Candidate {
    pub index: usize,
    pub f_max_n: f64,
    /// Unit vector from the centre towards the F_max contact: the fragments' orientation.
    pub e_f: Vec2,
    pub anisotropy: f64,
    pub tensile_pa: f64,
    pub strength_pa: f64,
}

/// Every disc that breaks at the current state (forces current), in id order: the same set for
/// any thread count (the contact forces are).
pub fn find(w: &World, s: &BreakageSettings) -> Vec<Candidate> {
    let p = &w.particles;
    if let Some(floor) = s.breaking_force_floor_n(&p.radius_m) {
        // Only a disc with a contact at or above the least breaking force can break: one pass
        // over the contact records (in memory order) names those few, and the criterion runs on
        // them alone — the same verdicts as asking every disc, at a fraction of the cost.
        let c = &w.contacts;
        let mut loaded: Vec<usize> = Vec::new();
        for (k, rec) in c.record.iter().enumerate() {
            if rec.active && rec.normal_n >= floor {
                loaded.extend([c.i()[k] as usize, c.j()[k] as usize]);
            }
        }
        for (k, rec) in c.wrecord.iter().enumerate() {
            if rec.active && rec.normal_n >= floor {
                loaded.push(c.wi()[k] as usize);
            }
        }
        loaded.sort_unstable();
        loaded.dedup();
        let mut found: Vec<Candidate> = loaded.into_iter().filter_map(|k| check_one(w, s, k)).collect();
        found.sort_by_key(|f| p.id[f.index]);
        return found;
    }
    // In parallel by chunks of discs; each disc's verdict is its own, and the list is put in id
    // order below, so the result does not depend on the thread count.
    let chunks: Vec<std::ops::Range<usize>> =
        (0..p.len().div_ceil(CHUNK)).map(|q| q * CHUNK..((q + 1) * CHUNK).min(p.len())).collect();
    let per_chunk = crate::engine::team::map(chunks, |_, range| {
        let mut found = Vec::new();
        for k in range {
            if let Some(f) = check_one(w, s, k) {
                found.push(f);
            }
        }
        found
    });
    let mut found: Vec<Candidate> = per_chunk.into_iter().flatten().collect();
    found.sort_by_key(|f| w.particles.id[f.index]);
    found
}

/// The criterion for disc `k`: `Some` if it breaks now (`find` asks it of the loaded discs only).
pub fn check_one(w: &World, s: &BreakageSettings, k: usize) -> Option<Candidate> {
    let (p, c) = (&w.particles, &w.contacts);
    let r = p.radius_m[k];
    if 2.0 * r < s.d_min_break_m {
        return None;
    }
    // F_max first: cheap, and most discs stop here.
    let (mut f_max, mut e_f) = (0.0, Vec2::ZERO);
    for v in c.contacts_of(k) {
        if v.normal_n > f_max {
            f_max = v.normal_n;
            e_f = v.normal;
        }
    }
    if f_max <= 0.0 {
        return None;
    }
    let tensile = f_max / (std::f64::consts::PI * r * THICKNESS_M);
    let strength = s.strength_pa(p.id[k], r);
    if tensile < strength {
        return None;
    }
    let a = anisotropy(c.contacts_of(k).map(|v| (v.normal, v.normal_n)));
    (a > s.anisotropy_threshold).then_some(Candidate {
        index: k,
        f_max_n: f_max,
        e_f,
        anisotropy: a,
        tensile_pa: tensile,
        strength_pa: strength,
    })
}

/// Replaces each found disc by its fragments, in the order found (id order, so new ids do not
/// depend on the thread count), inserted as `insertion` says. Returns one event per breakage.
pub fn replace(w: &mut World, found: &[Candidate], insertion: Insertion) -> Vec<BreakageEvent> {
    let mut events = Vec::with_capacity(found.len());
    // Record everything first (indices move when parents are removed).
    let staged: Vec<(BreakageEvent, NewParticleBatch)> = found.iter().map(|f| stage_one(w, f, insertion)).collect();
    let mut parents: Vec<usize> = found.iter().map(|f| f.index).collect();
    parents.sort_unstable_by(|a, b| b.cmp(a));
    for k in parents {
        w.remove_particle(k);
    }
    for (mut event, batch) in staged {
        for (frag, np) in event.fragments.iter_mut().zip(batch) {
            frag.id = w.add_particle(np);
        }
        events.push(event);
    }
    events
}

type NewParticleBatch = [NewParticle; 8];

/// The event and the fragments of one breakage, from the state before any replacement.
fn stage_one(w: &World, f: &Candidate, insertion: Insertion) -> (BreakageEvent, NewParticleBatch) {
    let p = &w.particles;
    let k = f.index;
    let (x, r, v, omega) = (p.x[k], p.radius_m[k], p.v[k], p.omega[k]);
    let pattern = match insertion {
        Insertion::Enlarged => fragment_pattern(x, r, f.e_f, FRAGMENT_SCALE),
        Insertion::Inscribed | Insertion::Growing => fragment_pattern(x, r, f.e_f, 1.0),
    };
    // Inscribed fragments carry their share of the parent's mass, (r_f / r)² · 6/5 of it, so the
    // eight sum to the parent's mass whatever its density (a fragment of a fragment too).
    let mass_of = |rf: f64| match insertion {
        Insertion::Enlarged => None,
        Insertion::Inscribed | Insertion::Growing => Some(p.mass_kg[k] * (rf / r) * (rf / r) * 1.2),
    };
    let batch = pattern.map(|(c, rf)| NewParticle {
        mass_kg: mass_of(rf),
        // Rigid-body motion of the parent at the fragment's centre.
        v: v + (c - x).perp() * omega,
        omega,
        material: p.material[k],
        parent: p.id[k],
        generation: p.generation[k] + 1,
        ..NewParticle::at(c, rf)
    });
    let contacts = w
        .contacts
        .contacts_of(k)
        .map(|cv| ContactAtBreak {
            other_id: cv.other.map(|o| p.id[o as usize]),
            wall_group: cv.wall_segment.map(|s| w.walls.segments[s as usize].group),
            normal_force_n: cv.normal_n,
            tangential_force_n: cv.tangential_n,
            nx: cv.normal.x,
            ny: cv.normal.y,
        })
        .collect();
    let event = BreakageEvent {
        step: w.step,
        sim_time_s: w.time_s,
        parent_id: p.id[k],
        parent_generation: p.generation[k],
        parent_x_m: x.x,
        parent_y_m: x.y,
        parent_radius_m: r,
        parent_vx_m_s: v.x,
        parent_vy_m_s: v.y,
        parent_omega_rad_s: omega,
        f_max_n: f.f_max_n,
        f_max_nx: f.e_f.x,
        f_max_ny: f.e_f.y,
        anisotropy: f.anisotropy,
        tensile_stress_pa: f.tensile_pa,
        strength_pa: f.strength_pa,
        fragments: pattern.iter().map(|&(c, rf)| Fragment { id: 0, radius_m: rf, x_m: c.x, y_m: c.y }).collect(),
        contacts,
    };
    (event, batch)
}
