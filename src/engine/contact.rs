//! Contact laws as pure kernels (LAMMPS GRANULAR style): geometry and rates in, forces and
//! the new tangential history out. No state lives here; the store in `contacts` owns it.
//!
//! Sign conventions (docs/physics.md §3): body 1 is `i`, body 2 is `j`, `n` points from i to j and
//! `t = ẑ × n`. `normal_n > 0` is repulsive; the force on j is `normal_n·n + tangential_n·t`
//! and on i its negative; the torque on each disc is `−R·tangential_n`.

/// How dashpot coefficients are obtained.
#[derive(serde::Serialize, serde::Deserialize, Clone, Copy, Debug, PartialEq)]
pub enum Damping {
    /// One constant coefficient for every contact (the study: η = 2√(k m̄)).
    Constant { normal_n_s_m: f64, tangential_n_s_m: f64 },
    /// A damping ratio per contact: η = 2β√(k m*), with m* the pair's reduced mass.
    Ratio { normal: f64, tangential: f64 },
}

/// The linear spring–dashpot law with Coulomb friction between two materials.
#[derive(serde::Serialize, serde::Deserialize, Clone, Copy, Debug, PartialEq)]
pub struct ContactLaw {
    pub normal_stiffness_n_m: f64,
    pub tangential_stiffness_n_m: f64,
    pub damping: Damping,
    pub friction: f64,
    /// Allow a tensile (attractive) normal force while the discs overlap.
    pub allow_tension: bool,
}

/// The law's coefficients resolved for one contact.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct KernelParams {
    pub kn: f64,
    pub ks: f64,
    pub eta_n: f64,
    pub eta_s: f64,
    pub mu: f64,
    pub allow_tension: bool,
}

impl ContactLaw {
    /// Coefficients for a contact whose reduced mass is `reduced_mass_kg` (a wall: the disc mass).
    #[inline(always)]
    pub fn resolve(&self, reduced_mass_kg: f64) -> KernelParams {
        self.resolve_with(|| reduced_mass_kg)
    }

    /// `resolve` with the reduced mass computed only if the damping model needs it (the hot
    /// loop's constant dashpots do not: no division per pair).
    #[inline(always)]
    pub fn resolve_with(&self, reduced_mass_kg: impl FnOnce() -> f64) -> KernelParams {
        let (eta_n, eta_s) = match self.damping {
            Damping::Constant { normal_n_s_m, tangential_n_s_m } => (normal_n_s_m, tangential_n_s_m),
            Damping::Ratio { normal, tangential } => {
                let m = reduced_mass_kg();
                (
                    2.0 * normal * (self.normal_stiffness_n_m * m).sqrt(),
                    2.0 * tangential * (self.tangential_stiffness_n_m * m).sqrt(),
                )
            }
        };
        KernelParams {
            kn: self.normal_stiffness_n_m,
            ks: self.tangential_stiffness_n_m,
            eta_n,
            eta_s,
            mu: self.friction,
            allow_tension: self.allow_tension,
        }
    }

    /// Mixing rule between two materials: arithmetic means of stiffness and damping, the
    /// smaller friction, tension only if both allow it. Identical materials give their own law.
    pub fn mix(a: &ContactLaw, b: &ContactLaw) -> ContactLaw {
        if a == b {
            return *a;
        }
        let damping = match (a.damping, b.damping) {
            (
                Damping::Constant { normal_n_s_m: an, tangential_n_s_m: at },
                Damping::Constant { normal_n_s_m: bn, tangential_n_s_m: bt },
            ) => Damping::Constant { normal_n_s_m: 0.5 * (an + bn), tangential_n_s_m: 0.5 * (at + bt) },
            (Damping::Ratio { normal: an, tangential: at }, Damping::Ratio { normal: bn, tangential: bt }) => {
                Damping::Ratio { normal: 0.5 * (an + bn), tangential: 0.5 * (at + bt) }
            }
            // Mixed models: the first body's model wins (documented in the scene reference).
            (d, _) => d,
        };
        ContactLaw {
            normal_stiffness_n_m: 0.5 * (a.normal_stiffness_n_m + b.normal_stiffness_n_m),
            tangential_stiffness_n_m: 0.5 * (a.tangential_stiffness_n_m + b.tangential_stiffness_n_m),
            damping,
            friction: a.friction.min(b.friction),
            allow_tension: a.allow_tension && b.allow_tension,
        }
    }
}

/// Kinematics of one contact at the current step.
#[derive(Clone, Copy, Debug)]
pub struct KernelInput {
    pub overlap_m: f64,
    /// dδ/dt = −(v_j − v_i)·n, from the lagged (half-step) velocities.
    pub overlap_rate_m_s: f64,
    /// Slip rate v_t = (v_j − v_i)·t − (ω_i R_i + ω_j R_j).
    pub slip_m_s: f64,
    /// Tangential spring force carried from the previous step, along the current `t`.
    pub spring_n: f64,
    pub dt_s: f64,
}

#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct KernelOutput {
    pub normal_n: f64,
    pub tangential_n: f64,
    /// New tangential spring force (the history to keep).
    pub spring_n: f64,
    pub sliding: bool,
    /// Non-elastic part of the normal force (dashpot, or the no-tension clip), N. The energy
    /// it removes is booked by the caller with the mid-step rate (see `contacts`).
    pub damping_n: f64,
    /// Change of the tangential spring's stored energy this step (J). The work of the
    /// tangential force is booked by the caller with the mid-step slip rate (see `contacts`):
    /// dissipation = −work − this.
    pub spring_energy_change_j: f64,
    /// ∂F_n/∂δ̇ and −∂F_t/∂v_t: the dashpots actually acting (zero when the normal force is
    /// clipped or the contact slides). The semi-implicit update treats these implicitly.
    pub eta_n_eff: f64,
    pub eta_s_eff: f64,
}

/// Linear spring–dashpot normal force, incremental tangential spring with Coulomb sliding.
///
/// Dissipation is left to the caller, who books it with mid-step rates (second order in Δt):
/// normal from `damping_n`, tangential from the force's work less `spring_energy_change_j`.
#[inline(always)]
pub fn linear_spring_dashpot(inp: &KernelInput, p: &KernelParams) -> KernelOutput {
    let delta = inp.overlap_m;
    let elastic_n = p.kn * delta;
    let mut normal = elastic_n + p.eta_n * inp.overlap_rate_m_s;
    let mut eta_n_eff = p.eta_n;
    if !p.allow_tension && normal < 0.0 {
        normal = 0.0;
        eta_n_eff = 0.0;
    }
    let damping_n = normal - elastic_n;

    if p.mu == 0.0 {
        return KernelOutput { normal_n: normal, damping_n, eta_n_eff, ..Default::default() };
    }

    let (v_t, s0) = (inp.slip_m_s, inp.spring_n);
    let trial = s0 - p.ks * v_t * inp.dt_s;
    let limit = p.mu * elastic_n;
    // An evaluation without a step (a run's start, a stage that changes the laws, the
    // re-evaluation after a breakage) gives the spring no increment, so the spring test alone
    // would call a sliding contact stuck and add the full dashpot to it (hundreds of times
    // μF_n for a disc sliding on a floor). There the cap holds for spring and dashpot together,
    // as LAMMPS's: over the cap the contact slides at ±μk_nδ, the side its total force pushes.
    if inp.dt_s == 0.0 {
        let total = trial - p.eta_s * v_t;
        if total.abs() > limit {
            let s = limit.copysign(total);
            return KernelOutput {
                normal_n: normal,
                tangential_n: s,
                spring_n: s,
                sliding: true,
                damping_n,
                spring_energy_change_j: (s * s - s0 * s0) / (2.0 * p.ks),
                eta_n_eff,
                eta_s_eff: 0.0,
            };
        }
    }
    // The spring's energy change (s² − s0²)/2k_s: while it sticks s − s0 = −k_s v_t Δt, so
    // the change is −v_t Δt (s + s0)/2 with no division (the hot loop's most expensive op).
    let (spring, tangential, sliding, eta_s_eff, spring_energy_change_j) = if trial.abs() > limit {
        let s = limit.copysign(trial);
        (s, s, true, 0.0, (s * s - s0 * s0) / (2.0 * p.ks))
    } else {
        (trial, trial - p.eta_s * v_t, false, p.eta_s, -0.5 * v_t * inp.dt_s * (trial + s0))
    };
    KernelOutput {
        normal_n: normal,
        tangential_n: tangential,
        spring_n: spring,
        sliding,
        damping_n,
        spring_energy_change_j,
        eta_n_eff,
        eta_s_eff,
    }
}

/// Elastic energy stored in one contact (J).
#[inline]
pub fn stored_energy_j(p: &KernelParams, overlap_m: f64, spring_n: f64) -> f64 {
    let tangential = if p.ks > 0.0 { spring_n * spring_n / (2.0 * p.ks) } else { 0.0 };
    0.5 * p.kn * overlap_m * overlap_m + tangential
}

/// Material tables the force loop needs, resolved once per stage.
#[derive(serde::Serialize, serde::Deserialize, Clone, Debug)]
pub struct LawTable {
    pub n_materials: usize,
    /// `n × n` particle–particle laws, then `n × n_wall_materials` particle–wall laws.
    pub laws: Vec<ContactLaw>,
}

impl LawTable {
    #[inline(always)]
    pub fn pair(&self, a: u16, b: u16) -> &ContactLaw {
        &self.laws[a as usize * self.n_materials + b as usize]
    }
    /// Walls use the same material list as particles.
    #[inline(always)]
    pub fn wall(&self, a: u16, wall_material: u16) -> &ContactLaw {
        self.pair(a, wall_material)
    }
    pub fn any_friction(&self) -> bool {
        self.laws.iter().any(|l| l.friction > 0.0)
    }
    /// The particle–particle law's coefficients when they do not depend on the pair: one law
    /// for every material pair, with constant dashpots.
    pub fn uniform(&self) -> Option<KernelParams> {
        let pairs = self.laws.get(..self.n_materials * self.n_materials)?;
        let first = pairs.first()?;
        let constant = matches!(first.damping, Damping::Constant { .. });
        (constant && pairs.iter().all(|l| l == first)).then(|| first.resolve(f64::NAN))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn params() -> KernelParams {
        KernelParams { kn: 1e6, ks: 4e5, eta_n: 10.0, eta_s: 5.0, mu: 0.5, allow_tension: false }
    }

    fn input(overlap: f64, rate: f64, slip: f64, spring: f64) -> KernelInput {
        KernelInput { overlap_m: overlap, overlap_rate_m_s: rate, slip_m_s: slip, spring_n: spring, dt_s: 1e-5 }
    }

    #[test]
    fn normal_force_is_spring_plus_dashpot_and_clipped() {
        let p = params();
        let out = linear_spring_dashpot(&input(1e-4, 2.0, 0.0, 0.0), &p);
        assert_eq!(out.normal_n, 1e6 * 1e-4 + 10.0 * 2.0);
        // Fast separation would pull: clipped to zero, and the clip dissipates.
        let out = linear_spring_dashpot(&input(1e-4, -20.0, 0.0, 0.0), &p);
        assert_eq!(out.normal_n, 0.0);
        assert_eq!(out.damping_n, -1e6 * 1e-4);
        let tension = KernelParams { allow_tension: true, ..p };
        assert!(linear_spring_dashpot(&input(1e-4, -20.0, 0.0, 0.0), &tension).normal_n < 0.0);
    }

    #[test]
    fn tangential_spring_sticks_then_slides_at_coulomb_limit() {
        let p = params();
        // Small slip: the spring opposes it, dashpot added.
        let out = linear_spring_dashpot(&input(1e-4, 0.0, 0.01, 0.0), &p);
        let spring = -4e5 * 0.01 * 1e-5;
        assert!(!out.sliding);
        assert_eq!(out.spring_n, spring);
        assert_eq!(out.tangential_n, spring - 5.0 * 0.01);
        // Large carried history: capped at μ k_n δ, no dashpot while sliding.
        let out = linear_spring_dashpot(&input(1e-4, 0.0, 0.01, -80.0), &p);
        assert!(out.sliding);
        assert_eq!(out.tangential_n, -0.5 * 1e6 * 1e-4);
        // The spring gave up energy (from 80 N to the 50 N cap): dissipated, with the slip's work.
        assert!(out.spring_energy_change_j < 0.0);
    }

    #[test]
    fn an_evaluation_without_a_step_keeps_the_coulomb_cap() {
        let p = params();
        let at_rest = |slip: f64, spring: f64| KernelInput { dt_s: 0.0, ..input(1e-4, 0.0, slip, spring) };
        let cap = 0.5 * 1e6 * 1e-4;
        // A disc sliding with no history yet (a run's start): the dashpot alone, 5 N·s/m × 30 m/s =
        // 3 μk_nδ, is capped, against the slip.
        let out = linear_spring_dashpot(&at_rest(30.0, 0.0), &p);
        assert!(out.sliding);
        assert_eq!((out.tangential_n, out.spring_n, out.eta_s_eff), (-cap, -cap, 0.0));
        // A contact that was sliding (its spring at the cap) and still slips: it stays at the cap
        // instead of gaining the dashpot on top.
        let out = linear_spring_dashpot(&at_rest(0.01, -cap), &p);
        assert!(out.sliding);
        assert_eq!(out.tangential_n, -cap);
        // Below the cap, spring and dashpot as ever; the spring takes no increment.
        let out = linear_spring_dashpot(&at_rest(0.01, -10.0), &p);
        assert!(!out.sliding);
        assert_eq!((out.spring_n, out.tangential_n), (-10.0, -10.0 - 5.0 * 0.01));
    }

    #[test]
    fn frictionless_has_no_tangential_force() {
        let p = KernelParams { mu: 0.0, ..params() };
        let out = linear_spring_dashpot(&input(1e-4, 0.0, 3.0, 0.0), &p);
        assert_eq!((out.tangential_n, out.spring_n), (0.0, 0.0));
    }

    #[test]
    fn ratio_damping_uses_reduced_mass() {
        let law = ContactLaw {
            normal_stiffness_n_m: 1e6,
            tangential_stiffness_n_m: 4e5,
            damping: Damping::Ratio { normal: 0.3, tangential: 0.1 },
            friction: 0.5,
            allow_tension: false,
        };
        let p = law.resolve(2.0);
        assert!((p.eta_n - 2.0 * 0.3 * (1e6f64 * 2.0).sqrt()).abs() < 1e-9);
        assert!((p.eta_s - 2.0 * 0.1 * (4e5f64 * 2.0).sqrt()).abs() < 1e-9);
    }

    fn law(friction: f64, damping: Damping) -> ContactLaw {
        ContactLaw { normal_stiffness_n_m: 1e6, tangential_stiffness_n_m: 4e5, damping, friction, allow_tension: false }
    }

    #[test]
    fn a_law_is_uniform_only_when_no_pair_can_differ() {
        let constant = Damping::Constant { normal_n_s_m: 10.0, tangential_n_s_m: 5.0 };
        let table = |laws: Vec<ContactLaw>| LawTable { n_materials: (laws.len() as f64).sqrt() as usize, laws };
        let one = law(0.5, constant);
        assert_eq!(table(vec![one]).uniform(), Some(one.resolve(1.0)));
        // Two materials with the same law: still one law.
        assert_eq!(table(vec![one; 4]).uniform(), Some(one.resolve(1.0)));
        // A second law, or dashpots that scale with the pair's reduced mass: per pair.
        assert_eq!(table(vec![one, law(0.3, constant), law(0.3, constant), one]).uniform(), None);
        assert_eq!(table(vec![law(0.5, Damping::Ratio { normal: 0.3, tangential: 0.1 })]).uniform(), None);
        assert_eq!(table(vec![]).uniform(), None);
    }
}
