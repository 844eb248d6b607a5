//! The World: particles, contacts, walls, materials, clock and ledgers — everything a step
//! reads or writes, and nothing about files.

use crate::engine::boundary::Walls;
use crate::engine::contact::ContactLaw;
use crate::engine::contact::LawTable;
use crate::engine::contacts::ContactStore;
use crate::engine::integrate::{implicit_kick, stable_limit, Dashpot, StepLimit};
use crate::engine::math::Vec2;
use crate::engine::neighbor::VerletTracker;
use crate::engine::particles::{NewParticle, Particles};

#[derive(serde::Serialize, serde::Deserialize, Clone, Debug, PartialEq)]
pub struct Material {
    pub name: String,
    pub density_kg_m3: f64,
    pub law: ContactLaw,
}

/// How Δt is chosen: a safety factor on the derived limit, or a fixed value that must pass it.
#[derive(serde::Serialize, serde::Deserialize, Clone, Copy, Debug, PartialEq)]
pub struct TimeStepPolicy {
    pub safety_factor: f64,
    pub fixed_dt_s: Option<f64>,
    /// For stability studies only: accept a fixed Δt or a safety factor beyond the limit
    /// (the instability guard still watches the run).
    pub allow_beyond_limit: bool,
    /// How the dashpots enter the velocity update (and so whether they bound Δt).
    pub dashpot: Dashpot,
    /// Accuracy, not only stability: Δt is at most the shortest binary contact time present
    /// (`integrate::shortest_contact_time_s`) over this many steps; 0 turns the rule off (Δt
    /// from stability alone). Ignored under a fixed Δt.
    #[serde(default)]
    pub steps_per_contact: f64,
}

/// Steps per contact by default: the worst restitution error of a no-tension impact, over the
/// step's phase at first touch, falls as ≈ 0.75 / N under either dashpot scheme (first order:
/// the instant the force lets go is resolved to a step); at 100 steps it is 0.75 % for two
/// D = 10 mm discs of the study's law at 0.5 m/s (tests/time_step.rs), inside 1 %.
pub const DEFAULT_STEPS_PER_CONTACT: f64 = 100.0;

impl Default for TimeStepPolicy {
    fn default() -> Self {
        TimeStepPolicy {
            safety_factor: 0.7,
            fixed_dt_s: None,
            allow_beyond_limit: false,
            dashpot: Dashpot::default(),
            steps_per_contact: DEFAULT_STEPS_PER_CONTACT,
        }
    }
}

impl TimeStepPolicy {
    /// Δt from the stability limit alone (the safety factor on it): for runs whose contacts need
    /// no resolving in time (quasi-static loading, the study) and for tests of the limit itself.
    pub fn stability_only() -> Self {
        TimeStepPolicy { steps_per_contact: 0.0, ..Default::default() }
    }
}

/// What set the current Δt, for the summary and the log.
#[derive(serde::Serialize, serde::Deserialize, Clone, Copy, Debug, Default, PartialEq)]
pub enum TimeStepRule {
    /// The safety factor times the stability limit (`World::limit`).
    #[default]
    Stability,
    /// The shortest contact time present over `time_step.steps_per_contact` steps.
    StepsPerContact { steps: f64, contact_time_s: f64 },
    /// `time_step.fixed_dt_s`.
    Fixed,
}

impl TimeStepRule {
    pub fn name(self) -> &'static str {
        match self {
            TimeStepRule::Stability => "stability",
            TimeStepRule::StepsPerContact { .. } => "steps_per_contact",
            TimeStepRule::Fixed => "fixed",
        }
    }
}

impl std::fmt::Display for TimeStepRule {
    /// What set Δt, in the words a summary uses.
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            TimeStepRule::Stability => f.write_str("the stability limit times the safety factor"),
            TimeStepRule::StepsPerContact { steps, contact_time_s } => {
                write!(f, "the shortest contact ({contact_time_s:.3e} s) resolved in {steps} steps")
            }
            TimeStepRule::Fixed => f.write_str("a fixed value (time_step.fixed_dt_s)"),
        }
    }
}

/// A coordinate resolves displacements only to |x| × 2.2e-16: beyond this many smallest radii
/// from the origin the contact overlaps (≈ 1e-6 of a radius) are lost in round-off, and a grid
/// spanning such a domain is mostly empty cells. Scenes are refused, and runs stopped, beyond it.
pub const DOMAIN_RADII: f64 = 1e6;

/// Thresholds of the instability guard.
#[derive(serde::Serialize, serde::Deserialize, Clone, Copy, Debug, PartialEq)]
pub struct GuardSettings {
    /// Stop when an overlap exceeds this fraction of the smaller radius.
    pub max_overlap_ratio: f64,
    /// Stop when the kinetic energy exceeds this multiple of all energy put in so far.
    pub energy_factor: f64,
    /// Stop when a particle or a wall moves more than this fraction of the smallest radius in
    /// one step: contacts would then be missed (discs pass through walls and each other).
    pub max_step_ratio: f64,
}

impl Default for GuardSettings {
    fn default() -> Self {
        GuardSettings { max_overlap_ratio: 0.5, energy_factor: 2.0, max_step_ratio: 1.0 }
    }
}

/// Running energy account since the start of the run (J).
#[derive(serde::Serialize, serde::Deserialize, Clone, Copy, Debug, Default, PartialEq)]
pub struct EnergyLedger {
    pub initial_kinetic_j: f64,
    pub initial_stored_j: f64,
    pub gravity_work_j: f64,
    pub wall_work_j: f64,
    pub dissipated_normal_j: f64,
    pub dissipated_tangential_j: f64,
    /// Work of radius growth against the contact forces (specimen compaction).
    pub growth_work_j: f64,
    /// Kinetic energy taken out by zeroing velocities (a stage's reset, kinetic damping).
    pub removed_kinetic_j: f64,
    /// Energy the fragment replacements put in: the enlarged fragments overlap (docs/physics.md §4), so
    /// stored (and a little kinetic) energy jumps at each breakage.
    pub breakage_energy_j: f64,
    /// Upper bound of the energy that entered the system: initial energy plus the absolute
    /// value of every step's external work. Kinetic energy above it is numerical.
    pub input_bound_j: f64,
    /// Kinetic energy at the last step.
    pub kinetic_j: f64,
}

/// Why the engine stopped a run.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum EngineError {
    #[error(
        "numerical instability at step {step} (t = {time_s:.6e} s): {quantity} = {value:.4e} exceeds {limit:.4e}, \
         at particle {particle_id}; reduce time_step.safety_factor (Δt = {dt_s:.4e} s, derived limit {limit_dt_s:.4e} s)"
    )]
    Instability {
        step: u64,
        time_s: f64,
        particle_id: u64,
        quantity: &'static str,
        value: f64,
        limit: f64,
        dt_s: f64,
        limit_dt_s: f64,
    },
    #[error(
        "numerical instability at step {step} (t = {time_s:.6e} s): non-finite position or velocity at particle \
         {particle_id}; reduce time_step.safety_factor (Δt = {dt_s:.4e} s, derived limit {limit_dt_s:.4e} s)"
    )]
    NonFinite { step: u64, time_s: f64, particle_id: u64, dt_s: f64, limit_dt_s: f64 },
    #[error("time_step.fixed_dt_s = {fixed_dt_s:e} s exceeds the stable limit {limit_dt_s:.4e} s set by {mode}")]
    TimeStepTooLarge { fixed_dt_s: f64, limit_dt_s: f64, mode: String },
    #[error(
        "after relaxing the breakage at step {step}, particle {particle_id} still overlaps {overlap_ratio:.3} of its \
         radius (the guard allows {limit:.3}): a fragment squeezed under load, not a numerical instability; raise \
         breakage.d_min_break_m (its fragments are 0.18 × the parent's diameter) or guard.max_overlap_ratio"
    )]
    UnrelaxedBreakage { step: u64, particle_id: u64, overlap_ratio: f64, limit: f64 },
    #[error(
        "stage `{stage}` ran out ({limit}) at step {step} (t = {time_s:.6e} s) before its stop criteria held: {state}; \
         the run stops here rather than go on from an unfinished state (raise the stage's time limit, or loosen its criteria)"
    )]
    Unsettled { step: u64, time_s: f64, stage: String, limit: String, state: String },
    #[error(
        "at step {step} (t = {time_s:.6e} s) {what} moved {distance_m:.3e} m in one step of Δt = {dt_s:.3e} s \
         ({speed_m_s:.3e} m/s), more than guard.max_step_ratio = {ratio} of the smallest radius \
         ({min_radius_m:.3e} m): its contacts would be missed and it would pass through walls and discs; check the \
         scene's velocities, gravity_m_s2 and wall motions"
    )]
    Tunnelling {
        step: u64,
        time_s: f64,
        what: String,
        distance_m: f64,
        speed_m_s: f64,
        dt_s: f64,
        ratio: f64,
        min_radius_m: f64,
    },
    #[error(
        "at step {step} (t = {time_s:.6e} s) particle {particle_id} is at ({x_m:.4e}, {y_m:.4e}) m, outside the \
         domain ±{bound_m:.3e} m (10⁶ smallest radii) where positions resolve contacts: it left the scene \
         (no wall held it)"
    )]
    LeftDomain { step: u64, time_s: f64, particle_id: u64, x_m: f64, y_m: f64, bound_m: f64 },
    #[error("output failed at step {step}: {message}")]
    Sink { step: u64, message: String },
    #[error("interrupted at step {step} (t = {time_s:.6e} s)")]
    Interrupted { step: u64, time_s: f64 },
    #[error("cannot resume: {0}")]
    Resume(String),
}

#[derive(serde::Serialize, serde::Deserialize, Clone, Debug)]
pub struct World {
    pub particles: Particles,
    pub walls: Walls,
    pub contacts: ContactStore,
    pub materials: Vec<Material>,
    pub laws: LawTable,
    pub gravity_m_s2: Vec2,
    pub time_step: TimeStepPolicy,
    pub guard: GuardSettings,
    pub verlet: VerletTracker,
    /// The smallest radius present at the last neighbour rebuild (the guard's length scale).
    pub min_radius_m: f64,
    pub dt_s: f64,
    /// Δt of the previous step: the kick spans the mean of the two when Δt changes. Zero
    /// before the first step, so the first kick is the half step `v(Δt/2) = v(0) + a Δt/2`.
    pub dt_prev_s: f64,
    pub limit: StepLimit,
    /// What set `dt_s` (stability, steps per contact, or a fixed value).
    #[serde(default)]
    pub dt_rule: TimeStepRule,
    pub time_s: f64,
    pub step: u64,
    pub energy: EnergyLedger,
    /// Rotational degrees of freedom are integrated (off when no law has friction and nothing spins).
    pub rotation: bool,
    /// Forces in `particles.force` belong to the current positions.
    pub forces_current: bool,
    /// The last force evaluation's overlap maximum, for the guard and reports.
    pub max_overlap_ratio: f64,
    pub max_overlap_particle: u64,
    /// Radii growing during a compaction stage.
    pub growth: Option<RadiusGrowth>,
    /// Zero all velocities at every kinetic-energy peak (see `StageActions::kinetic_damping`).
    pub kinetic_damping: bool,
    /// The crushing model, if the scene has one, and whether the current stage lets discs break.
    pub breakage: Option<crate::engine::criterion::BreakageSettings>,
    pub breakage_on: bool,
}

/// Radius growth: `r = r₀ · factor^min(1, t/T)`, evaluated from the start radii at every step
/// so the end radii carry no accumulated rounding. Either every disc grows at fixed density (a
/// specimen's compaction), or a few grow at fixed mass (fragments inserted inscribed in their
/// parent, growing into their mass-conserving size while the packing relaxes).
#[derive(serde::Serialize, serde::Deserialize, Clone, Debug, PartialEq)]
pub struct RadiusGrowth {
    pub factor: f64,
    pub duration_s: f64,
    pub elapsed_s: f64,
    /// Radii at the start, by particle index, or by entry of `members` when it is set (nothing is
    /// added or removed while growing).
    pub start_radius_m: Vec<f64>,
    /// The indices of the discs that grow, at fixed mass; `None`: every disc, at fixed density.
    pub members: Option<Vec<usize>>,
    /// This step's radius increments by particle index (kept to avoid an allocation per step).
    dr_m: Vec<f64>,
}

impl RadiusGrowth {
    pub fn start(p: &Particles, factor: f64, duration_s: f64) -> Self {
        RadiusGrowth {
            factor,
            duration_s,
            elapsed_s: 0.0,
            start_radius_m: p.radius_m.clone(),
            members: None,
            dr_m: vec![0.0; p.len()],
        }
    }

    /// The discs at `members` grow by `factor` over `duration_s`, each keeping its mass.
    pub fn of_members(p: &Particles, members: Vec<usize>, factor: f64, duration_s: f64) -> Self {
        RadiusGrowth {
            factor,
            duration_s,
            elapsed_s: 0.0,
            start_radius_m: members.iter().map(|&k| p.radius_m[k]).collect(),
            members: Some(members),
            dr_m: vec![0.0; p.len()],
        }
    }

    /// The growth has reached its end radii.
    pub fn finished(&self) -> bool {
        self.elapsed_s >= self.duration_s
    }

    /// Advances the growth by `dt_s`; returns the work done against the elastic part of the
    /// current normal forces, first order: Σ k_n δ (Δr_i + Δr_j). (The dashpots see only the
    /// particles' velocities, not the growth rate, so their work stays in their own account.)
    pub fn advance(
        &mut self,
        particles: &mut Particles,
        materials: &[Material],
        (laws, walls): (&LawTable, &Walls),
        c: &ContactStore,
        dt_s: f64,
    ) -> f64 {
        let count_changed = match &self.members {
            None => self.start_radius_m.len() != particles.len(),
            Some(_) => self.dr_m.len() != particles.len(),
        };
        if self.finished() || count_changed {
            return 0.0;
        }
        // Within half a step of the end counts as the end (a stage of that duration stops there).
        self.elapsed_s += dt_s;
        if self.elapsed_s > self.duration_s - 0.5 * dt_s {
            self.elapsed_s = self.duration_s;
        }
        let s = self.factor.powf(self.elapsed_s / self.duration_s);
        let dr = &mut self.dr_m;
        match &self.members {
            None => {
                for (k, d) in dr.iter_mut().enumerate() {
                    let r = self.start_radius_m[k] * s;
                    *d = r - particles.radius_m[k];
                    let rho = materials[particles.material[k] as usize].density_kg_m3;
                    particles.set_radius(k, r, rho);
                }
            }
            Some(members) => {
                for (&k, &r0) in members.iter().zip(&self.start_radius_m) {
                    let r = r0 * s;
                    dr[k] = r - particles.radius_m[k];
                    particles.set_radius_keep_mass(k, r);
                }
            }
        }
        let mut work = 0.0;
        let mat = &particles.material;
        for (k, rec) in c.record.iter().enumerate() {
            if rec.active {
                let (a, b) = (c.i()[k] as usize, c.j()[k] as usize);
                let kn = laws.pair(mat[a], mat[b]).normal_stiffness_n_m;
                work += kn * rec.overlap_m * (dr[a] + dr[b]);
            }
        }
        for (k, rec) in c.wrecord.iter().enumerate() {
            if rec.active {
                let a = c.wi()[k] as usize;
                let wall = walls.groups[walls.segments[c.wseg[k] as usize].group as usize].material;
                work += laws.wall(mat[a], wall).normal_stiffness_n_m * rec.overlap_m * dr[a];
            }
        }
        work
    }
}

impl World {
    pub fn new(materials: Vec<Material>, skin_m: f64) -> Self {
        let mut w = World {
            particles: Particles::default(),
            walls: Walls::default(),
            contacts: ContactStore::default(),
            laws: LawTable { n_materials: 0, laws: Vec::new() },
            materials,
            gravity_m_s2: Vec2::ZERO,
            time_step: TimeStepPolicy::default(),
            guard: GuardSettings::default(),
            verlet: VerletTracker::new(skin_m),
            min_radius_m: f64::INFINITY,
            dt_s: 0.0,
            dt_prev_s: 0.0,
            limit: StepLimit { dt_s: f64::INFINITY, mode: crate::engine::integrate::LimitingMode::None },
            dt_rule: TimeStepRule::Stability,
            time_s: 0.0,
            step: 0,
            energy: EnergyLedger::default(),
            rotation: true,
            forces_current: false,
            max_overlap_ratio: 0.0,
            max_overlap_particle: 0,
            growth: None,
            kinetic_damping: false,
            breakage: None,
            breakage_on: false,
        };
        w.refresh_laws();
        w
    }

    /// Rebuilds the material-pair law table (after materials or friction change).
    pub fn refresh_laws(&mut self) {
        let n = self.materials.len();
        let mut laws = Vec::with_capacity(n * n);
        for a in &self.materials {
            for b in &self.materials {
                laws.push(ContactLaw::mix(&a.law, &b.law));
            }
        }
        self.laws = LawTable { n_materials: n, laws };
        self.forces_current = false;
    }

    pub fn add_particle(&mut self, p: NewParticle) -> u64 {
        let rho = self.materials[p.material as usize].density_kg_m3;
        self.verlet.invalidate();
        self.forces_current = false;
        self.particles.push(p, rho)
    }

    /// Removes a particle by index; its contacts and history go with the next rebuild.
    pub fn remove_particle(&mut self, index: usize) {
        self.particles.swap_remove(index);
        self.verlet.invalidate();
        self.forces_current = false;
    }

    /// Re-derives the stable limit and Δt from the current particles, laws and (when the
    /// Verlet list is current) candidate contacts. Called after particles, materials or
    /// friction change and after every neighbour rebuild.
    ///
    /// Δt is the safety factor times the limit, or the shortest contact time present over
    /// `time_step.steps_per_contact` steps where that is shorter (`dt_rule` says which); it is
    /// lowered at once when the wanted value falls, and raised only when the wanted value
    /// exceeds it by 10 %, so it does not flicker with every rebuild.
    pub fn refresh_time_step(&mut self) -> Result<(), EngineError> {
        let wall_materials: Vec<u16> = {
            let mut m: Vec<u16> = self.walls.groups.iter().map(|g| g.material).collect();
            m.sort_unstable();
            m.dedup();
            m
        };
        let dashpot = self.time_step.dashpot;
        self.limit = stable_limit(&self.particles, &self.laws, &wall_materials, dashpot);
        if self.verlet.valid {
            let (dt, id) = self.contacts.coordination_limit(&self.particles, &self.walls, &self.laws, dashpot);
            if dt < self.limit.dt_s {
                self.limit = StepLimit {
                    dt_s: dt,
                    mode: crate::engine::integrate::LimitingMode::Coordination { particle_id: id },
                };
            }
        }
        self.rotation = self.laws.any_friction() || self.particles.omega.iter().any(|&w| w != 0.0);
        let (wanted, rule) = match self.time_step.fixed_dt_s {
            Some(dt) if dt > self.limit.dt_s && !self.time_step.allow_beyond_limit => {
                return Err(EngineError::TimeStepTooLarge {
                    fixed_dt_s: dt,
                    limit_dt_s: self.limit.dt_s,
                    mode: self.limit.mode.to_string(),
                })
            }
            Some(dt) => (dt, TimeStepRule::Fixed),
            None => {
                let stable = if self.limit.dt_s.is_finite() {
                    self.time_step.safety_factor * self.limit.dt_s
                } else {
                    // No contact can ever form (one disc, no walls): any step is stable.
                    1e-3
                };
                let n = self.time_step.steps_per_contact;
                let t_c = match n > 0.0 {
                    true => {
                        crate::engine::integrate::shortest_contact_time_s(&self.particles, &self.laws, &wall_materials)
                    }
                    false => f64::INFINITY,
                };
                match n > 0.0 && t_c / n < stable {
                    true => (t_c / n, TimeStepRule::StepsPerContact { steps: n, contact_time_s: t_c }),
                    false => (stable, TimeStepRule::Stability),
                }
            }
        };
        let fixed = self.time_step.fixed_dt_s.is_some();
        if fixed || self.dt_s == 0.0 || wanted < self.dt_s || wanted > 1.1 * self.dt_s {
            self.dt_s = wanted;
            self.dt_rule = rule;
        }
        Ok(())
    }

    /// Brings the half-step velocities to the current time with the current forces and makes
    /// the next kick a half step. Done before particles are replaced: fragments take the
    /// parent's motion *at* the breaking instant, and their (large) new forces must not be
    /// applied over the half step before it — that would launch them.
    #[allow(clippy::needless_range_loop)] // one index into several per-particle arrays
    pub fn synchronize_velocities(&mut self) {
        if self.dt_prev_s == 0.0 || !self.forces_current {
            return;
        }
        let half = 0.5 * self.dt_prev_s;
        let p = &mut self.particles;
        let damping = &self.contacts.self_damping;
        let implicit = self.time_step.dashpot == Dashpot::SemiImplicit && damping.len() == p.len();
        for k in 0..p.len() {
            if implicit {
                let (m, g) = (p.mass_kg[k], self.gravity_m_s2);
                let q = (p.v[k], p.omega[k]);
                let inertia = 1.0 / p.inv_inertia[k];
                let load = (p.force[k] + g * m, p.torque[k]);
                let (dv, dw, en, et) = implicit_kick(&damping[k], (m, inertia), load, q, half, self.rotation);
                p.v[k] += dv;
                p.omega[k] += dw;
                self.energy.dissipated_normal_j += en;
                self.energy.dissipated_tangential_j += et;
                continue;
            }
            p.v[k] += (p.force[k] * p.inv_mass[k] + self.gravity_m_s2) * half;
            if self.rotation {
                p.omega[k] += p.torque[k] * p.inv_inertia[k] * half;
            }
        }
        self.dt_prev_s = 0.0;
    }

    /// Stops every particle; the kinetic energy goes to the ledger's `removed_kinetic_j`.
    pub fn zero_velocities(&mut self) {
        self.energy.removed_kinetic_j += self.particles.kinetic_energy_j();
        self.particles.v.iter_mut().for_each(|v| *v = Vec2::ZERO);
        self.particles.omega.iter_mut().for_each(|o| *o = 0.0);
        self.energy.kinetic_j = 0.0;
    }

    /// Sets the friction of every material (a stage's preparation friction).
    pub fn set_friction(&mut self, friction: f64) {
        for m in &mut self.materials {
            m.law.friction = friction;
        }
        self.refresh_laws();
    }
}
