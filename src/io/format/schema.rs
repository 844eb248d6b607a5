//! The log and table contracts as data: every channel, HDF5 group and Parquet table is a list
//! of fields (name, type, unit, meaning). Arrow schemas, JSON Schemas and the files under
//! `schemas/` are all generated from these lists, so there is one place to change a column.

use std::collections::HashMap;
use std::sync::Arc;

use arrow_schema::{DataType, Field, Schema, SchemaRef};
use serde_json::{json, Map, Value};

/// Bumped on any change of a field list; `schemas/CHANGELOG.md` says what changed.
pub const SCHEMA_VERSION: u32 = 5;

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum FieldType {
    U64,
    U32,
    U16,
    F64,
    Bool,
    Utf8,
}

impl FieldType {
    pub fn arrow(self) -> DataType {
        match self {
            FieldType::U64 => DataType::UInt64,
            FieldType::U32 => DataType::UInt32,
            FieldType::U16 => DataType::UInt16,
            FieldType::F64 => DataType::Float64,
            FieldType::Bool => DataType::Boolean,
            FieldType::Utf8 => DataType::Utf8,
        }
    }
    pub fn name(self) -> &'static str {
        match self {
            FieldType::U64 => "uint64",
            FieldType::U32 => "uint32",
            FieldType::U16 => "uint16",
            FieldType::F64 => "float64",
            FieldType::Bool => "bool",
            FieldType::Utf8 => "utf8",
        }
    }
    fn json_type(self) -> &'static str {
        match self {
            FieldType::U64 | FieldType::U32 | FieldType::U16 => "integer",
            FieldType::F64 => "number",
            FieldType::Bool => "boolean",
            FieldType::Utf8 => "string",
        }
    }
}

/// One column. `unit` is "1" for dimensionless numbers and "" for labels and counts of things.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FieldSpec {
    pub name: &'static str,
    pub ty: FieldType,
    pub unit: &'static str,
    pub nullable: bool,
    pub doc: &'static str,
}

const fn f(name: &'static str, ty: FieldType, unit: &'static str, doc: &'static str) -> FieldSpec {
    FieldSpec { name, ty, unit, nullable: false, doc }
}
const fn opt(name: &'static str, ty: FieldType, unit: &'static str, doc: &'static str) -> FieldSpec {
    FieldSpec { name, ty, unit, nullable: true, doc }
}

use FieldType::*;

const STEP: FieldSpec = f("step", U64, "", "Integration step counter at which the record was taken.");
const TIME: FieldSpec = f("sim_time_s", F64, "s", "Simulated time at `step`.");

pub const PARTICLES: &[FieldSpec] = &[
    STEP,
    TIME,
    f("id", U64, "", "Particle id; never reused, also across breakage."),
    opt("parent_id", U64, "", "Id of the particle this one is a fragment of; null for an original grain."),
    f("generation", U32, "", "0 for an original grain, parent's generation + 1 for a fragment."),
    f("material", U16, "", "Index into the run metadata's `materials` list."),
    f("x_m", F64, "m", "Centre, x."),
    f("y_m", F64, "m", "Centre, y."),
    f("vx_m_s", F64, "m/s", "Velocity at `sim_time_s` (leapfrog half-step velocity advanced half a step)."),
    f("vy_m_s", F64, "m/s", "Velocity at `sim_time_s`, y."),
    f("omega_rad_s", F64, "rad/s", "Angular velocity at `sim_time_s`, counter-clockwise positive."),
    f("radius_m", F64, "m", "Disc radius."),
    f("mass_kg", F64, "kg", "Mass of the disc of thickness `thickness_m` (run metadata)."),
    f("fx_n", F64, "N", "Resultant contact force, x (gravity excluded)."),
    f("fy_n", F64, "N", "Resultant contact force, y (gravity excluded)."),
    f("torque_n_m", F64, "N m", "Resultant contact torque about the centre, counter-clockwise positive."),
];

pub const CONTACTS: &[FieldSpec] = &[
    STEP,
    TIME,
    f("id_i", U64, "", "Particle id of body i (the smaller id of a disc pair; the disc of a wall contact)."),
    opt("id_j", U64, "", "Particle id of body j; null for a wall contact."),
    f("is_wall", Bool, "", "True for a disc–wall contact."),
    opt("wall_group", U16, "", "Wall group index (see the walls channel) of a wall contact; null otherwise."),
    f("normal_force_n", F64, "N", "Normal force, positive in compression (repulsive)."),
    f("tangential_force_n", F64, "N", "Tangential force on body j along t = (-ny, nx)."),
    f("nx", F64, "1", "Unit normal from body i to body j (or the wall), x."),
    f("ny", F64, "1", "Unit normal, y. Force on j = normal_force_n·n + tangential_force_n·t."),
    f("contact_x_m", F64, "m", "Contact point (middle of the overlap), x."),
    f("contact_y_m", F64, "m", "Contact point, y."),
    f("overlap_m", F64, "m", "Overlap δ ≥ 0."),
    f("sliding", Bool, "", "The tangential force is at the Coulomb limit."),
];

pub const WALLS: &[FieldSpec] = &[
    STEP,
    TIME,
    f("group", U16, "", "Wall group index (order of the scene's wall groups, by name)."),
    f("name", Utf8, "", "Wall group name in the scene."),
    f("motion", Utf8, "", "Motion law now in force: fixed, velocity, free, servo, travel, follow or ring."),
    f("displacement_x_m", F64, "m", "Translation since the start of the run, x (segments translate rigidly)."),
    f("displacement_y_m", F64, "m", "Translation since the start, y."),
    f("velocity_x_m_s", F64, "m/s", "Velocity, x."),
    f("velocity_y_m_s", F64, "m/s", "Velocity, y."),
    f("force_x_n", F64, "N", "Resultant force of the particles on the group, x."),
    f("force_y_n", F64, "N", "Resultant force of the particles on the group, y."),
    f("contact_count", U32, "", "Active disc–wall contacts on the group."),
];

pub const MACRO: &[FieldSpec] = &[
    STEP,
    TIME,
    f("stage_index", U32, "", "Index of the stage running."),
    f("stage", Utf8, "", "Name of the stage running."),
    f("dt_s", F64, "s", "Time step in force."),
    f("dt_limit_s", F64, "s", "Stable-step estimate the time step was derived from."),
    f(
        "dt_rule",
        Utf8,
        "",
        "What set dt_s: stability (the safety factor times dt_limit_s), steps_per_contact (the shortest contact time present over time_step.steps_per_contact steps) or fixed.",
    ),
    f("particle_count", U64, "", "Particles in the world."),
    f("contact_count", U64, "", "Active disc–disc contacts."),
    f("wall_contact_count", U64, "", "Active disc–wall contacts."),
    f("coordination_number", F64, "1", "Mean contacts per particle, 2·disc contacts + wall contacts over particles."),
    f("kinetic_energy_j", F64, "J", "Translational + rotational kinetic energy (half-step velocities)."),
    f("stored_energy_j", F64, "J", "Elastic energy in the contact springs."),
    f("dissipated_normal_j", F64, "J", "Cumulative work of the normal dashpots."),
    f("dissipated_tangential_j", F64, "J", "Cumulative friction and tangential dashpot work."),
    f("gravity_work_j", F64, "J", "Cumulative work of gravity."),
    f("wall_work_j", F64, "J", "Cumulative work of the walls on the particles."),
    f("energy_balance_error", F64, "1", "(kinetic + stored + dissipated − initial − work in) / work in."),
    f(
        "unbalanced_force_ratio",
        F64,
        "1",
        "Mean net force over mean contact force; NaN (null in the MCAP log's JSON) while a net force has no \
         contact force to compare with (before the first contact), 0 when no particle feels any force.",
    ),
    f("max_overlap_ratio", F64, "1", "Largest overlap over the smaller radius."),
    f("neighbor_rebuilds", U64, "", "Verlet-list rebuilds so far."),
    opt(
        "shear_strain",
        F64,
        "1",
        "Simple shear: γ = Δx_top / H since shearing started; null before it or without a shear box.",
    ),
    opt("volumetric_strain", F64, "1", "Simple shear: ε_v = −Δy_top / H since shearing started, contraction positive."),
    opt(
        "shear_stress_top_pa",
        F64,
        "Pa",
        "Simple shear: τ, the particles' horizontal force on the top ring and cap over the width.",
    ),
    opt(
        "shear_stress_plane_pa",
        F64,
        "Pa",
        "Simple shear: τ from the contacts crossing the plane at the bottom of the top ring.",
    ),
    opt("vertical_stress_pa", F64, "Pa", "Simple shear: σ_y, the particles' vertical force on the cap over the width."),
    opt("stress_ratio", F64, "1", "Simple shear: τ (top ring) / σ_y."),
    opt(
        "zone_stress_xx_pa",
        F64,
        "Pa",
        "Simple shear: Love–Weber σ_xx of the particles in the shear zone, compression positive.",
    ),
    opt("zone_stress_yy_pa", F64, "Pa", "Simple shear: Love–Weber σ_yy of the shear zone."),
    opt("zone_stress_xy_pa", F64, "Pa", "Simple shear: Love–Weber σ_xy (symmetric part) of the shear zone."),
    opt(
        "relative_breakage",
        F64,
        "1",
        "Simple shear: Hardin's B_r of the particles now against those the run started with.",
    ),
    opt("d50_m", F64, "m", "Simple shear: mass-median diameter now."),
    opt("inertial_number", F64, "1", "Simple shear: I = γ̇ d₅₀ √(ρ / σ_y), γ̇ from the top ring's drive speed."),
    opt(
        "void_ratio",
        F64,
        "1",
        "Simple shear: the specimen's void ratio e = (A − Σπr²) / Σπr², A = width × floor-to-cap height.",
    ),
    opt(
        "relaxation_volumetric_strain",
        F64,
        "1",
        "Simple shear: the volume change of every relaxation after a breakage so far, over H (contraction positive; \
         from the run's start, so it includes consolidation's): the part of the volume change that is not the loading's.",
    ),
];

pub const STAGES: &[FieldSpec] = &[
    STEP,
    TIME,
    f("index", U32, "", "Stage index in the scene."),
    f("name", Utf8, "", "Stage name."),
    f("event", Utf8, "", "`started` or `ended`."),
    opt("reason", Utf8, "", "Why the stage ended: max_steps, max_time or settled; null when started."),
    opt("stage_steps", U64, "", "Steps the stage took; null when started."),
    opt("stage_time_s", F64, "s", "Simulated time the stage took; null when started."),
];

/// Breakage event, top-level fields (the JSON message adds `fragments` and `contacts` lists).
pub const BREAKAGE: &[FieldSpec] = &[
    STEP,
    TIME,
    f("parent_id", U64, "", "Id of the particle that broke."),
    f("parent_generation", U32, "", "Its generation."),
    f("parent_x_m", F64, "m", "Its centre, x."),
    f("parent_y_m", F64, "m", "Its centre, y."),
    f("parent_radius_m", F64, "m", "Its radius."),
    f("parent_vx_m_s", F64, "m/s", "Its velocity, x."),
    f("parent_vy_m_s", F64, "m/s", "Its velocity, y."),
    f("parent_omega_rad_s", F64, "rad/s", "Its angular velocity."),
    f("f_max_n", F64, "N", "Largest normal contact force on it."),
    f("f_max_nx", F64, "1", "Direction of that contact (unit normal from the parent), x."),
    f("f_max_ny", F64, "1", "Direction of that contact, y."),
    f("anisotropy", F64, "1", "Contact-force anisotropy A_f (docs/physics.md §4)."),
    f("tensile_stress_pa", F64, "Pa", "σ_t = F_max / (π r t)."),
    f("strength_pa", F64, "Pa", "The parent's strength σ_max(r) it was tested against."),
];

pub const BREAKAGE_FRAGMENT: &[FieldSpec] = &[
    f("id", U64, "", "Fragment id."),
    f("radius_m", F64, "m", "Fragment radius."),
    f("x_m", F64, "m", "Fragment centre, x."),
    f("y_m", F64, "m", "Fragment centre, y."),
];

pub const BREAKAGE_CONTACT: &[FieldSpec] = &[
    opt("other_id", U64, "", "Particle id of the other body; null for a wall."),
    opt("wall_group", U16, "", "Wall group of a wall contact; null otherwise."),
    f("normal_force_n", F64, "N", "Normal force, positive in compression."),
    f("tangential_force_n", F64, "N", "Tangential force on the other body along t = (-ny, nx)."),
    f("nx", F64, "1", "Unit normal from the parent to the other body, x."),
    f("ny", F64, "1", "Unit normal, y."),
];

const EVENT: FieldSpec = f("event", U64, "", "Breakage event number in log order, from 0.");

/// Flat Parquet table of breakage events: one row per event.
pub fn breakage_events_table() -> Vec<FieldSpec> {
    let mut v = vec![EVENT];
    v.extend_from_slice(BREAKAGE);
    v.push(f("fragment_count", U32, "", "Fragments the parent was replaced by."));
    v.push(f("contact_count", U32, "", "Contacts the parent had when it broke."));
    v
}

/// One row per fragment, keyed by event and parent.
pub fn breakage_fragments_table() -> Vec<FieldSpec> {
    let mut v = vec![EVENT, STEP, TIME, f("parent_id", U64, "", "Id of the particle that broke.")];
    v.extend_from_slice(BREAKAGE_FRAGMENT);
    v
}

/// One row per contact of the parent at the moment of breaking.
pub fn breakage_contacts_table() -> Vec<FieldSpec> {
    let mut v = vec![EVENT, STEP, TIME, f("parent_id", U64, "", "Id of the particle that broke.")];
    v.extend_from_slice(BREAKAGE_CONTACT);
    v
}

// Analysis tables: written by `analyze` from a log (not part of the log itself). One row per
// particles frame unless said otherwise; `shear_strain` is the macro sample's at the frame's
// step, null outside shearing.

const GAMMA: FieldSpec = opt("shear_strain", F64, "1", "γ at the frame (simple shear); null before shearing.");

/// The exact mass PSD of a frame: one row per particle, ascending diameter.
pub const ANALYSIS_PSD: &[FieldSpec] = &[
    STEP,
    TIME,
    GAMMA,
    f("diameter_m", F64, "m", "Particle diameter."),
    f("mass_passing", F64, "1", "Mass fraction of the frame's particles with diameter ≤ this one."),
];

/// The mass PSD of a frame on the fixed sieve series 2^(k/4) mm, k = −16…28.
pub const ANALYSIS_PSD_SIEVES: &[FieldSpec] = &[
    STEP,
    TIME,
    GAMMA,
    f("sieve_m", F64, "m", "Sieve size 2^(k/4) mm."),
    f("mass_passing", F64, "1", "Mass fraction with diameter ≤ sieve_m."),
];

/// Hardin's breakage measures and the grading's characteristic sizes per frame (docs/physics.md §6).
pub const ANALYSIS_BREAKAGE_INDEX: &[FieldSpec] = &[
    STEP,
    TIME,
    GAMMA,
    f("particle_count", U64, "", "Particles in the frame."),
    f("fragment_count", U64, "", "Particles of generation ≥ 1."),
    f("total_mass_kg", F64, "kg", "Total mass (conserved by breakage)."),
    f("breakage_potential", F64, "1", "Hardin B_p = Σ m max(0, log10(D / 0.074 mm)) / Σ m."),
    f("total_breakage", F64, "1", "B_t = B_p(first frame) − B_p."),
    f("relative_breakage", F64, "1", "B_r = B_t / B_p(first frame)."),
    f("d10_m", F64, "m", "Diameter with 10 % of the mass finer (interpolated in the exact curve)."),
    f("d50_m", F64, "m", "Mass-median diameter."),
    f("d60_m", F64, "m", "Diameter with 60 % of the mass finer."),
    f("uniformity", F64, "1", "C_u = d60 / d10."),
];

/// Contact forces per frame: all particles and the breakage candidates (A_f above the threshold).
pub const ANALYSIS_CONTACT_FORCES: &[FieldSpec] = &[
    STEP,
    TIME,
    GAMMA,
    f("contact_count", U64, "", "Disc–disc contacts."),
    f("wall_contact_count", U64, "", "Disc–wall contacts."),
    f("anisotropy_threshold", F64, "1", "A_f threshold of a candidate (the run's breakage setting)."),
    f("candidate_count", U64, "", "Particles with A_f above the threshold."),
    f("candidate_fraction", F64, "1", "candidate_count over the particles with a contact."),
    f(
        "mean_normal_force_n",
        F64,
        "N",
        "Mean normal force over the contacts of all particles (each contact once per particle it touches).",
    ),
    f("mean_normal_force_candidates_n", F64, "N", "The same over the candidates' contacts; NaN without candidates."),
    f("mean_normal_force_others_n", F64, "N", "The same over the other particles' contacts."),
    f("max_normal_force_n", F64, "N", "Largest normal force."),
    f("mean_anisotropy", F64, "1", "Mean A_f of the particles with a contact."),
];

/// Per particle per frame: the breakage criterion's inputs recomputed from the logged contacts.
pub const ANALYSIS_PARTICLE_STATES: &[FieldSpec] = &[
    STEP,
    TIME,
    f("id", U64, "", "Particle id."),
    f("generation", U32, "", "0 for an original grain."),
    f("contact_count", U32, "", "Contacts, walls included."),
    f("anisotropy", F64, "1", "A_f over the 18 fixed 20° bins (docs/physics.md §4)."),
    f("f_max_n", F64, "N", "Largest normal contact force."),
    f("tensile_stress_pa", F64, "Pa", "σ_t = F_max / (π r t)."),
    f("major_stress_pa", F64, "Pa", "Major principal stress of the particle (Love), compression positive."),
    f("major_direction_deg", F64, "deg", "Its direction in [0, 180)."),
    f("candidate", Bool, "", "A_f above the threshold."),
    opt("chain", U32, "", "Force chain the particle belongs to (index within the frame); null if none."),
];

/// Fabric and the strong/weak networks per frame (Satake 1982; Rothenburg & Bathurst 1989;
/// Radjai et al. 1998). Anisotropies are a = 2(λ1 − λ2)/(λ1 + λ2) of the tensor named.
pub const ANALYSIS_FABRIC: &[FieldSpec] = &[
    STEP,
    TIME,
    GAMMA,
    f("fabric_xx", F64, "1", "Contact-normal fabric F = ⟨n ⊗ n⟩ over disc–disc contacts, xx."),
    f("fabric_yy", F64, "1", "F, yy."),
    f("fabric_xy", F64, "1", "F, xy."),
    f("contact_anisotropy", F64, "1", "a_c of F."),
    f("contact_direction_deg", F64, "deg", "Major direction of F in [0, 180)."),
    f("force_anisotropy", F64, "1", "a of the force-weighted fabric Σ f_n n ⊗ n / Σ f_n."),
    f("force_direction_deg", F64, "deg", "Its major direction."),
    f("strong_contact_fraction", F64, "1", "Contacts with f_n above the mean (the strong network)."),
    f("strong_stress_share", F64, "1", "Share of Σ f_n l (the mean-stress sum) the strong network carries."),
    f("strong_anisotropy", F64, "1", "a_c of the strong contacts."),
    f("strong_direction_deg", F64, "deg", "Their major direction."),
    f("weak_anisotropy", F64, "1", "a_c of the weak contacts."),
    f("weak_direction_deg", F64, "deg", "Their major direction."),
    f("coordination_number", F64, "1", "2 × disc–disc contacts / particles."),
];

/// Force chains per frame (Peters et al. 2005): summary.
pub const ANALYSIS_FORCE_CHAINS: &[FieldSpec] = &[
    STEP,
    TIME,
    GAMMA,
    f("chain_angle_deg", F64, "deg", "Alignment tolerance α of the method."),
    f("stressed_particle_count", U64, "", "Particles with major principal stress above the mean."),
    f("chain_count", U64, "", "Chains of ≥ 3 particles."),
    f("particles_in_chains", U64, "", "Particles in a chain."),
    f("chain_particle_fraction", F64, "1", "particles_in_chains over all particles."),
    f("mean_chain_particles", F64, "1", "Mean particles per chain; NaN without chains."),
    f("max_chain_particles", U64, "", "Longest chain in particles."),
    f("mean_chain_length_m", F64, "m", "Mean summed branch length of a chain."),
    f("chain_orientation_deg", F64, "deg", "Mean axial orientation of the chains in [0, 180)."),
    f("chain_orientation_order", F64, "1", "|⟨exp(2iθ)⟩| of the chain orientations: 1 all parallel, 0 isotropic."),
];

/// One row per force chain per frame.
pub const ANALYSIS_CHAINS: &[FieldSpec] = &[
    STEP,
    TIME,
    GAMMA,
    f("chain", U32, "", "Chain index within the frame (ordered by the smallest member id)."),
    f("particle_count", U32, "", "Members."),
    f("length_m", F64, "m", "Summed branch lengths of the chain's links."),
    f("orientation_deg", F64, "deg", "Principal axis of the members' centres in [0, 180)."),
    f("mean_major_stress_pa", F64, "Pa", "Mean major principal stress of the members."),
    f("first_id", U64, "", "Smallest member id."),
];

/// The contacts of chosen particles in every frame: the data of a contact-force rose.
pub const ANALYSIS_ROSE: &[FieldSpec] = &[
    STEP,
    TIME,
    GAMMA,
    f("particle_id", U64, "", "The chosen particle."),
    opt("other_id", U64, "", "The other particle; null for a wall."),
    opt("wall_group", U16, "", "Wall group of a wall contact."),
    f("angle_deg", F64, "deg", "Direction centre → contact in [0, 360)."),
    f("normal_force_n", F64, "N", "Normal force."),
    f("tangential_force_n", F64, "N", "Tangential force on the other body."),
];

/// Every breakage event with A_f, F_max and σ_t recomputed from its logged contacts.
pub const ANALYSIS_BREAKAGE_CHECK: &[FieldSpec] = &[
    EVENT,
    STEP,
    TIME,
    f("parent_id", U64, "", "Id of the particle that broke."),
    f("anisotropy_logged", F64, "1", "A_f the engine computed."),
    f("anisotropy_recomputed", F64, "1", "A_f from the event's contact list."),
    f("f_max_logged_n", F64, "N", "F_max the engine found."),
    f("f_max_recomputed_n", F64, "N", "Largest normal force in the contact list."),
    f("tensile_stress_pa", F64, "Pa", "σ_t logged."),
    f("strength_pa", F64, "Pa", "Strength it was tested against."),
    f("consistent", Bool, "", "Recomputed A_f and F_max equal the logged ones (to 1e-12 relative)."),
];

/// `analyze events`: one particle's breakage criterion over the frames before it broke, and at
/// the breaking step itself (from the event record).
pub const ANALYSIS_EVENT_HISTORY: &[FieldSpec] = &[
    STEP,
    TIME,
    GAMMA,
    f("particle_id", U64, "", "The particle that broke."),
    f("contact_count", U32, "", "Its contacts, walls included."),
    f("anisotropy", F64, "1", "A_f recomputed from the logged contacts."),
    f("f_max_n", F64, "N", "Largest normal contact force."),
    f("tensile_stress_pa", F64, "Pa", "σ_t = F_max / (π r t)."),
    f("strength_pa", F64, "Pa", "σ_max(r) it is tested against (from the event)."),
    f("at_break", Bool, "", "True for the row taken from the breakage event (the breaking state)."),
];

/// The analysis tables: (name, fields), in the order `analyze` reports them; `event_history`
/// is `analyze events`'s.
pub fn analysis_tables() -> Vec<(&'static str, &'static [FieldSpec])> {
    vec![
        ("breakage_index", ANALYSIS_BREAKAGE_INDEX),
        ("psd", ANALYSIS_PSD),
        ("psd_sieves", ANALYSIS_PSD_SIEVES),
        ("contact_forces", ANALYSIS_CONTACT_FORCES),
        ("particle_states", ANALYSIS_PARTICLE_STATES),
        ("fabric", ANALYSIS_FABRIC),
        ("force_chains", ANALYSIS_FORCE_CHAINS),
        ("chains", ANALYSIS_CHAINS),
        ("rose", ANALYSIS_ROSE),
        ("breakage_check", ANALYSIS_BREAKAGE_CHECK),
        ("event_history", ANALYSIS_EVENT_HISTORY),
    ]
}

/// The first column of every Parquet table (`table_fields` puts it there; the log's channels
/// do not have it): which run a row is of, so the rows of many runs read at once stay apart.
pub const RUN_ID: FieldSpec = f(
    "run_id",
    Utf8,
    "",
    "The run: first 16 hex digits of the SHA-256 of the effective scene text, seed included (the log's `crushdem.run` \
     run_id). The same in every row of every table of one run; empty for a log without its run record.",
);

/// The run table: one row of run metadata (what `crushdem.run` and `crushdem.run_end` hold),
/// after `run_id`.
pub const RUN: &[FieldSpec] = &[
    f("scene_name", Utf8, "", "Scene `name`."),
    f("scene_file", Utf8, "", "Scene path as given to simulate."),
    f("scene_sha256", Utf8, "", "SHA-256 of the effective scene text."),
    f("scene_toml", Utf8, "", "The effective scene text (file after --set overrides)."),
    f("seed", U64, "", "Random seed."),
    f("crate_version", Utf8, "", "crushdem version that wrote the log."),
    f("git_revision", Utf8, "", "Source revision, `unknown` when not built from git."),
    f("schema_version", U32, "", "Log schema version."),
    f("features", Utf8, "", "Cargo features of the writer, comma separated."),
    f(
        "dashpot",
        Utf8,
        "",
        "How the dashpots entered the velocity update: explicit (docs/physics.md §3 as written) or semi_implicit; empty in logs \
         older than the field.",
    ),
    f(
        "thickness_m",
        F64,
        "m",
        "Disc thickness (the engine's constant, as `crushdem.run` records it): a disc's mass is ρ π r² thickness_m, \
         forces and stiffnesses are those of a disc this thick, a stress is a force over length × thickness_m. NaN \
         for a log without it.",
    ),
    f("threads", U32, "", "Worker threads of the run (results do not depend on it)."),
    f("status", Utf8, "", "completed, failed or interrupted; truncated or damaged when the log lacks its end record."),
    f("final_step", U64, "", "Last step in the log."),
    f("final_sim_time_s", F64, "s", "Simulated time at the last step in the log."),
    f("message", Utf8, "", "Why the run stopped (error text for a failed run)."),
];

/// The materials table: one row per material of the run, in index order (after `run_id`). The
/// log's `crushdem.run` record names the materials and their densities; the contact law is
/// the logged scene text's `[materials.NAME]` and `contact.allow_tension`.
pub const MATERIALS: &[FieldSpec] = &[
    f(
        "material",
        U16,
        "",
        "Material index: the `material` column of the particles table (and a wall group's `material` in the log's \
         `walls` record). Materials are numbered in the order of their names.",
    ),
    f("name", Utf8, "", "Material name (the scene's `[materials.NAME]`)."),
    f("density_kg_m3", F64, "kg/m^3", "Density ρ: a grain's mass is ρ π r² thickness_m (run table)."),
    f("normal_stiffness_n_m", F64, "N/m", "Normal contact stiffness k_n (of a disc of thickness_m)."),
    f("tangential_stiffness_n_m", F64, "N/m", "Tangential contact stiffness k_s."),
    f("friction", F64, "1", "Coulomb friction coefficient μ."),
    f(
        "damping_model",
        Utf8,
        "",
        "`constant` (one dashpot coefficient for every contact) or `ratio` (η = 2β√(k m*) per contact, m* the pair's \
         reduced mass).",
    ),
    opt("damping_normal_n_s_m", F64, "N s/m", "Constant model: the normal dashpot coefficient η_n; null for `ratio`."),
    opt(
        "damping_tangential_n_s_m",
        F64,
        "N s/m",
        "Constant model: the tangential dashpot coefficient η_s; null for `ratio`.",
    ),
    opt("damping_ratio_normal", F64, "1", "Ratio model: the normal damping ratio β_n; null for `constant`."),
    opt("damping_ratio_tangential", F64, "1", "Ratio model: the tangential damping ratio β_s; null for `constant`."),
    f(
        "allow_tension",
        Bool,
        "",
        "The scene's `contact.allow_tension` (the same for every material): a normal force may pull while discs overlap.",
    ),
];

/// Arrow schema of a field list, with `unit` and `description` as field metadata.
pub fn arrow_schema(fields: &[FieldSpec]) -> SchemaRef {
    Arc::new(Schema::new(
        fields
            .iter()
            .map(|s| {
                let mut md = HashMap::new();
                if !s.unit.is_empty() {
                    md.insert("unit".to_string(), s.unit.to_string());
                }
                md.insert("description".to_string(), s.doc.to_string());
                Field::new(s.name, s.ty.arrow(), s.nullable).with_metadata(md)
            })
            .collect::<Vec<_>>(),
    ))
}

/// The schema bulk frames carry in the log: units only (the descriptions are in the channel's
/// schema record and in the tables), so each message's own schema stays small.
pub fn frame_schema(fields: &[FieldSpec]) -> SchemaRef {
    Arc::new(Schema::new(
        fields
            .iter()
            .map(|s| {
                let md = if s.unit.is_empty() {
                    HashMap::new()
                } else {
                    HashMap::from([("unit".to_string(), s.unit.to_string())])
                };
                Field::new(s.name, s.ty.arrow(), s.nullable).with_metadata(md)
            })
            .collect::<Vec<_>>(),
    ))
}

fn json_properties(fields: &[FieldSpec]) -> (Map<String, Value>, Vec<Value>) {
    let mut props = Map::new();
    let mut required = Vec::new();
    for s in fields {
        let ty = if s.nullable { json!([s.ty.json_type(), "null"]) } else { json!(s.ty.json_type()) };
        let mut p = json!({ "type": ty, "description": s.doc });
        if !s.unit.is_empty() {
            p["x-unit"] = json!(s.unit);
        }
        props.insert(s.name.to_string(), p);
        required.push(json!(s.name));
    }
    (props, required)
}

/// JSON Schema (draft 2020-12) of a flat JSON channel, with `x-unit` on each property.
pub fn json_schema(title: &str, fields: &[FieldSpec]) -> Value {
    let (props, required) = json_properties(fields);
    json!({
        "$schema": "https://json-schema.org/draft/2020-12/schema",
        "title": title,
        "x-schema-version": SCHEMA_VERSION,
        "type": "object",
        "properties": props,
        "required": required,
        "additionalProperties": false,
    })
}

/// JSON Schema of the breakage channel: the flat fields plus the two lists.
pub fn breakage_json_schema() -> Value {
    let mut s = json_schema("crushdem.breakage", BREAKAGE);
    for (name, fields, doc) in [
        ("fragments", BREAKAGE_FRAGMENT, "The fragments that replaced the parent."),
        ("contacts", BREAKAGE_CONTACT, "The parent's contacts at the moment of breaking."),
    ] {
        let (props, required) = json_properties(fields);
        s["properties"][name] = json!({
            "type": "array",
            "description": doc,
            "items": { "type": "object", "properties": props, "required": required, "additionalProperties": false },
        });
        s["required"].as_array_mut().expect("required is an array").push(json!(name));
    }
    s
}

/// The field list as the `schemas/` files and the Arrow channels' MCAP schema records carry it.
pub fn field_table_json(title: &str, encoding: &str, fields: &[FieldSpec]) -> Value {
    json!({
        "title": title,
        "schema_version": SCHEMA_VERSION,
        "encoding": encoding,
        "fields": fields.iter().map(|s| json!({
            "name": s.name,
            "type": s.ty.name(),
            "unit": s.unit,
            "nullable": s.nullable,
            "description": s.doc,
        })).collect::<Vec<_>>(),
    })
}

/// Field list of an Arrow schema read back from a file, in the `field_table_json` shape.
pub fn fields_of_arrow(schema: &Schema) -> Vec<Value> {
    schema
        .fields()
        .iter()
        .map(|fl| {
            let ty = match fl.data_type() {
                DataType::UInt64 => "uint64",
                DataType::UInt32 => "uint32",
                DataType::UInt16 => "uint16",
                DataType::Float64 => "float64",
                DataType::Boolean => "bool",
                DataType::Utf8 => "utf8",
                _ => "other",
            };
            let md = fl.metadata();
            json!({
                "name": fl.name(),
                "type": ty,
                "unit": md.get("unit").cloned().unwrap_or_default(),
                "nullable": fl.is_nullable(),
                "description": md.get("description").cloned().unwrap_or_default(),
            })
        })
        .collect()
}

// ------------------------------------------------------------------ HDF5 layout

use super::Channel;

/// HDF5 group of a channel (the last part of its topic; breakage holds three tables).
pub fn hdf5_group(c: Channel) -> &'static str {
    match c {
        Channel::Particles => "particles",
        Channel::Contacts => "contacts",
        Channel::Walls => "walls",
        Channel::Macro => "macro",
        Channel::Stage => "stages",
        Channel::Breakage => "breakage",
        Channel::Scene => "foxglove",
    }
}

/// The tables a channel's HDF5 group holds: (path inside the file, fields).
pub fn hdf5_tables(c: Channel) -> Vec<(String, Vec<FieldSpec>)> {
    let g = hdf5_group(c);
    match c {
        Channel::Particles => vec![(g.into(), PARTICLES.to_vec())],
        Channel::Contacts => vec![(g.into(), CONTACTS.to_vec())],
        Channel::Walls => vec![(g.into(), WALLS.to_vec())],
        Channel::Macro => vec![(g.into(), MACRO.to_vec())],
        Channel::Stage => vec![(g.into(), STAGES.to_vec())],
        Channel::Breakage => vec![
            ("breakage/events".into(), breakage_events_table()),
            ("breakage/fragments".into(), breakage_fragments_table()),
            ("breakage/contacts".into(), breakage_contacts_table()),
        ],
        // A drawing for Foxglove, not data: the HDF5 log leaves it out.
        Channel::Scene => vec![],
    }
}

/// Columns of the `frame_index` group of the bulk channels' HDF5 groups.
pub const HDF5_FRAME_INDEX: &[FieldSpec] = &[
    f("step", U64, "", "Step of the frame."),
    f("sim_time_s", F64, "s", "Simulated time of the frame."),
    f("row_offset", U64, "", "First row of the frame in the group's columns."),
    f("row_count", U64, "", "Rows of the frame."),
];

/// How HDF5, which has no nulls, stores a null of each type.
pub fn hdf5_null(ty: FieldType) -> &'static str {
    match ty {
        FieldType::U64 => "18446744073709551615 (u64 max)",
        FieldType::U32 => "4294967295 (u32 max)",
        FieldType::U16 => "65535 (u16 max)",
        FieldType::F64 => "NaN",
        FieldType::Bool => "0",
        FieldType::Utf8 => "empty string",
    }
}

fn hdf5_type(ty: FieldType) -> &'static str {
    match ty {
        FieldType::U64 => "uint64",
        FieldType::U32 => "uint32",
        FieldType::U16 => "uint16",
        FieldType::F64 => "float64",
        FieldType::Bool => "uint8 (0 or 1)",
        FieldType::Utf8 => "variable-length UTF-8 string",
    }
}

fn hdf5_table_json(path: &str, fields: &[FieldSpec]) -> Value {
    json!({
        "path": format!("/{path}"),
        "columns": fields.iter().map(|s| json!({
            "name": s.name,
            "type": hdf5_type(s.ty),
            "unit": s.unit,
            "null": if s.nullable { json!(hdf5_null(s.ty)) } else { Value::Null },
            "description": s.doc,
        })).collect::<Vec<_>>(),
    })
}

/// The JSON Schema of a small channel.
pub fn json_channel_schema(c: Channel) -> Value {
    match c {
        Channel::Macro => json_schema("crushdem.macro", MACRO),
        Channel::Stage => json_schema("crushdem.stage", STAGES),
        Channel::Breakage => breakage_json_schema(),
        Channel::Scene => serde_json::from_str(super::foxglove::SCENE_UPDATE_SCHEMA).expect("shipped schema is JSON"),
        _ => Value::Null,
    }
}

/// The field list of a bulk channel.
pub fn bulk_fields(c: Channel) -> Option<&'static [FieldSpec]> {
    match c {
        Channel::Particles => Some(PARTICLES),
        Channel::Contacts => Some(CONTACTS),
        Channel::Walls => Some(WALLS),
        _ => None,
    }
}

/// The tables and their field lists: `run_id`, then the table's own columns (`table_columns`).
pub fn table_fields(name: &str) -> Option<Vec<FieldSpec>> {
    let own = table_columns(name)?;
    Some(std::iter::once(RUN_ID).chain(own).collect())
}

/// A table's own columns, without the leading `run_id` the table writer adds to every row. The
/// channel tables have the fields of their logged schema.
pub fn table_columns(name: &str) -> Option<Vec<FieldSpec>> {
    Some(match name {
        "particles" => PARTICLES.to_vec(),
        "contacts" => CONTACTS.to_vec(),
        "walls" => WALLS.to_vec(),
        "macro" => MACRO.to_vec(),
        "stages" => STAGES.to_vec(),
        "breakage_events" => breakage_events_table(),
        "breakage_fragments" => breakage_fragments_table(),
        "breakage_contacts" => breakage_contacts_table(),
        "run" => RUN.to_vec(),
        "materials" => MATERIALS.to_vec(),
        _ => return analysis_tables().into_iter().find(|(n, _)| *n == name).map(|(_, f)| f.to_vec()),
    })
}

/// Every table name, in the order `analyze` reports them.
pub const TABLES: &[&str] = &[
    "run",
    "materials",
    "stages",
    "macro",
    "particles",
    "contacts",
    "walls",
    "breakage_events",
    "breakage_fragments",
    "breakage_contacts",
];

/// Every file of `schemas/` as the code defines it: (path under `schemas/`, contents).
pub fn contract_files() -> Vec<(String, String)> {
    let pretty = |v: &Value| serde_json::to_string_pretty(v).expect("json") + "\n";
    let mut out = Vec::new();
    let channels = [
        Channel::Particles,
        Channel::Contacts,
        Channel::Walls,
        Channel::Macro,
        Channel::Stage,
        Channel::Breakage,
        Channel::Scene,
    ];
    for c in channels {
        let t = c.topic();
        let file = format!("mcap/{}.json", t.trim_start_matches('/').replace('/', "."));
        let v = match bulk_fields(c) {
            Some(fields) => {
                field_table_json(&format!("crushdem{}", t.replace('/', ".")), super::ARROW_ENCODING, fields)
            }
            None => json_channel_schema(c),
        };
        out.push((file, pretty(&v)));
        if c == Channel::Scene {
            continue;
        }
        let mut tables: Vec<Value> = hdf5_tables(c).iter().map(|(p, f)| hdf5_table_json(p, f)).collect();
        if matches!(c, Channel::Particles | Channel::Contacts | Channel::Walls) {
            tables.push(hdf5_table_json(&format!("{}/frame_index", hdf5_group(c)), HDF5_FRAME_INDEX));
        }
        let v = json!({ "group": format!("/{}", hdf5_group(c)), "schema_version": SCHEMA_VERSION, "tables": tables });
        out.push((format!("hdf5/{}.json", hdf5_group(c)), pretty(&v)));
    }
    for name in TABLES {
        let fields = table_fields(name).expect("known table");
        out.push((format!("parquet/{name}.json"), pretty(&field_table_json(name, "parquet", &fields))));
    }
    for (name, _) in analysis_tables() {
        let fields = table_fields(name).expect("known table");
        out.push((format!("parquet/analysis/{name}.json"), pretty(&field_table_json(name, "parquet", &fields))));
    }
    out
}

/// What each Parquet table holds, one line, and what one row is.
pub fn table_summary(name: &str) -> (&'static str, &'static str) {
    match name {
        "run" => ("The run: scene, seed, versions, disc thickness, how it ended.", "the run"),
        "materials" => ("The run's materials: density and contact law.", "a material"),
        "stages" => ("Stage starts and ends, with why each ended.", "a stage event"),
        "macro" => ("The macro series: time step, energies, contacts, and the simple-shear measurements.", "a sample"),
        "particles" => ("Every particle of every particles frame.", "a particle at a frame"),
        "contacts" => ("Every active contact of every contacts frame.", "a contact at a frame"),
        "walls" => ("Every wall group of every walls frame: motion, displacement, force.", "a wall group at a frame"),
        "breakage_events" => ("Every breakage: the parent, why it broke.", "a breakage event"),
        "breakage_fragments" => ("The fragments of every breakage.", "a fragment"),
        "breakage_contacts" => ("The parent's contacts at the moment it broke.", "a contact of a breaking parent"),
        "breakage_index" => ("Hardin's B_p, B_t, B_r and the characteristic sizes per frame.", "a frame"),
        "psd" => ("The exact mass PSD of every frame.", "a particle at a frame (ascending size)"),
        "psd_sieves" => ("The mass PSD on the sieve series 2^(k/4) mm.", "a sieve at a frame"),
        "contact_forces" => ("Mean normal contact force of all particles and of the breakage candidates.", "a frame"),
        "particle_states" => {
            ("A_f, F_max, σ_t, principal stress, candidate flag and chain of every particle.", "a particle at a frame")
        }
        "fabric" => ("Contact and force fabric, strong and weak networks.", "a frame"),
        "force_chains" => ("Force-chain statistics (Peters et al. 2005).", "a frame"),
        "chains" => ("Every force chain.", "a chain at a frame"),
        "rose" => ("The contacts of the rose particles.", "a contact of a rose particle at a frame"),
        "breakage_check" => {
            ("Every breakage event's A_f and F_max recomputed from its contact list.", "a breakage event")
        }
        "event_history" => {
            ("`analyze events`: one particle's breakage criterion before it broke.", "a frame (and the break)")
        }
        _ => ("", ""),
    }
}

/// The key-value metadata of every Parquet table, in the Parquet footer and in the Arrow schema
/// the file embeds: (key, meaning). The Arrow schema adds `PANDAS_ATTRS`, the same keys as one
/// JSON object, which pandas reads into `DataFrame.attrs`.
pub const TABLE_METADATA: &[(&str, &str)] = &[
    ("crushdem.run_id", "the run id, as in the `run_id` column"),
    ("crushdem.scene_sha256", "SHA-256 of the effective scene text"),
    ("crushdem.scene_name", "the scene's `name`"),
    ("crushdem.seed", "the random seed"),
    ("crushdem.crate_version", "crushdem version that wrote the log"),
    ("crushdem.schema_version", "the log's schema version (`schemas/CHANGELOG.md`)"),
    ("crushdem.writer_version", "crushdem version that wrote the table (`analyze`)"),
    ("crushdem.thickness_m", "disc thickness in m (also the run table's `thickness_m`)"),
    (
        "crushdem.materials",
        "JSON list, in index order, one object per material with the materials table's columns except `run_id`: \
         what the particles' `material` indexes",
    ),
];

/// Polars examples of a table page, run as they stand by `tests/python/table_docs.py`.
fn table_examples(name: &str) -> Option<&'static str> {
    Some(match name {
        "particles" => {
            r#"import polars as pl

particles = pl.scan_parquet("runs/RUN/analysis/particles.parquet")
# One frame: filter on step (here the last one logged).
last = particles.select(pl.col("step").max()).collect().item()
frame = particles.filter(pl.col("step") == last).collect()
# Frame by frame: how many particles, and their mean radius.
per_frame = (
    particles.group_by("step").agg(pl.len().alias("particles"), pl.col("radius_m").mean()).sort("step").collect()
)
"#
        }
        "contacts" => {
            r#"import polars as pl

a = "runs/RUN/analysis/"
particles = pl.scan_parquet(a + "particles.parquet")
contacts = pl.scan_parquet(a + "contacts.parquet")


def body(side):  # the particles' columns, named as body i or j of a contact
    return particles.select(
        "run_id",
        "step",
        pl.col("id").alias(f"id_{side}"),
        pl.col("x_m").alias(f"x_{side}_m"),
        pl.col("y_m").alias(f"y_{side}_m"),
        pl.col("radius_m").alias(f"radius_{side}_m"),
    )


# One frame (filter on step); its disc–disc contacts with both bodies at the same step:
# contacts.id_i and id_j are particles.id. A step that only one of the two channels logged
# joins nothing (each channel logs at its own interval).
step = contacts.select(pl.col("step").max()).collect().item()
pairs = (
    contacts.filter(pl.col("step") == step, ~pl.col("is_wall"))
    .join(body("i"), on=["run_id", "step", "id_i"])
    .join(body("j"), on=["run_id", "step", "id_j"])
    .with_columns(branch_x_m=pl.col("x_j_m") - pl.col("x_i_m"), branch_y_m=pl.col("y_j_m") - pl.col("y_i_m"))
    .collect()
)
# Its wall contacts: body i is the disc, wall_group is the walls table's group at that step.
walls = pl.scan_parquet(a + "walls.parquet").select("run_id", "step", pl.col("group").alias("wall_group"), "name")
on_walls = (
    contacts.filter(pl.col("step") == step, pl.col("is_wall"))
    .join(body("i"), on=["run_id", "step", "id_i"])
    .join(walls, on=["run_id", "step", "wall_group"])
    .collect()
)
"#
        }
        "materials" => {
            r#"import math

import polars as pl

a = "runs/RUN/analysis/"
materials = pl.scan_parquet(a + "materials.parquet")
thickness_m = pl.read_parquet(a + "run.parquet")["thickness_m"].item()
# Every particle with its material (particles.material is materials.material), and the mass of
# a grain from its density and the disc thickness (generation 0; a fragment carries its share of
# its parent's mass instead, see mass_kg).
particles = (
    pl.scan_parquet(a + "particles.parquet")
    .join(
        materials.select("run_id", "material", pl.col("name").alias("material_name"), "density_kg_m3"),
        on=["run_id", "material"],
    )
    .with_columns(disc_mass_kg=pl.col("density_kg_m3") * math.pi * pl.col("radius_m") ** 2 * thickness_m)
    .collect()
)
"#
        }
        _ => return None,
    })
}

/// The index page's examples: the run's metadata in pyarrow, polars and pandas, and many runs.
const METADATA_EXAMPLE: &str = r#"import json

import pandas as pd
import polars as pl
import pyarrow.parquet as pq

path = "runs/RUN/analysis/particles.parquet"
run_id = pq.read_schema(path).metadata[b"crushdem.run_id"].decode()  # pyarrow; or pq.read_table(path).schema.metadata
same = pl.read_parquet_metadata(path)["crushdem.run_id"]  # polars
also = pd.read_parquet(path).attrs["crushdem.run_id"]  # pandas: DataFrame.attrs
materials = json.loads(pl.read_parquet_metadata(path)["crushdem.materials"])
"#;

const MANY_RUNS_EXAMPLE: &str = r#"import polars as pl

macro = pl.scan_parquet("runs/*/analysis/macro.parquet")  # every run's samples, told apart by run_id
runs = pl.scan_parquet("runs/*/analysis/run.parquet").select("run_id", "scene_name", "seed", "status")
last = (
    macro.group_by("run_id")
    .agg(pl.col("step").max().alias("last_sample_step"), pl.col("kinetic_energy_j").sort_by("step").last())
    .join(runs, on="run_id")
    .collect()
)
# The other way, without the column: the file each row came from.
by_file = pl.scan_parquet("runs/*/analysis/macro.parquet", include_file_paths="path").collect()
"#;

/// Every table page of `docs/tables/` as the code defines it: (file name, Markdown).
pub fn table_pages() -> Vec<(String, String)> {
    let mut all: Vec<(String, Vec<FieldSpec>, bool)> =
        TABLES.iter().map(|n| (n.to_string(), table_fields(n).expect("known table"), false)).collect();
    all.extend(
        analysis_tables().into_iter().map(|(n, _)| (n.to_string(), table_fields(n).expect("known table"), true)),
    );
    let mut index = String::from(
        "# Parquet tables\n\nGenerated from `src/io/format/schema.rs` (`CRUSHDEM_BLESS_SCHEMAS=1 cargo test --release --test \
         schemas` regenerates; a test keeps them equal to the code, and `tests/python/table_docs.py` runs their examples \
         on real runs). `analyze RUN_DIR` writes all of them into `RUN_DIR/analysis/`; units are in the column names and \
         in each column's field metadata (`unit`).\n\n\
         | table | one row is | holds |\n|---|---|---|\n",
    );
    let mut pages = Vec::new();
    for (name, fields, derived) in &all {
        let (what, row) = table_summary(name);
        index.push_str(&format!("| [{name}]({name}.md) | {row} | {what} |\n"));
        let mut p = format!("# `{name}.parquet`\n\n{what} One row is {row}.\n\n");
        p.push_str(if *derived {
            "Computed by `analyze` from the log (not in the log itself); methods in [../analysis.md](../analysis.md).\n\n"
        } else if name == "run" {
            "From the log's metadata records (`crushdem.run`, `crushdem.environment`, `crushdem.run_end`; see \
             [../../schemas/README.md](../../schemas/README.md)), by `analyze`.\n\n"
        } else if name == "materials" {
            "From the log's `crushdem.run` record (its `materials` list and the effective scene text; see \
             [../../schemas/README.md](../../schemas/README.md)), by `analyze`.\n\n"
        } else {
            "A channel of the log, flattened by `analyze` (see [../../schemas/README.md](../../schemas/README.md)).\n\n"
        });
        p.push_str("| column | type | unit | null | meaning |\n|---|---|---|---|---|\n");
        for s in fields {
            let unit = if s.unit.is_empty() { "" } else { s.unit };
            let null = if s.nullable { "yes" } else { "" };
            p.push_str(&format!(
                "| `{}` | {} | {unit} | {null} | {} |\n",
                s.name,
                s.ty.name(),
                s.doc.replace('|', "\\|")
            ));
        }
        let keys: Vec<&str> = ["run_id", "event", "step", "sim_time_s", "id", "material"]
            .into_iter()
            .filter(|k| fields.iter().any(|s| s.name == *k))
            .collect();
        let dir = if name == "event_history" { "analysis/event_K" } else { "analysis" };
        p.push_str(&format!(
            "\n```python\nimport pandas as pd\nimport polars as pl\n\n\
             df = pl.read_parquet(\"runs/RUN/{dir}/{name}.parquet\")\n\
             many = pl.scan_parquet(\"runs/*/{dir}/{name}.parquet\").collect()  # several runs, told apart by run_id\n\
             pdf = pd.read_parquet(\"runs/RUN/{dir}/{name}.parquet\")  # nulls as NaN / <NA>\n```\n"
        ));
        p.push_str(&format!(
            "\nJoin with the other tables of the run on {} (see [README.md](README.md#the-run-in-every-table)).\n",
            keys.iter().map(|k| format!("`{k}`")).collect::<Vec<_>>().join(", ")
        ));
        if let Some(code) = table_examples(name) {
            p.push_str(&format!("\n## Examples\n\n```python\n{code}```\n"));
        }
        pages.push((format!("{name}.md"), p));
    }
    index.push_str(
        "\n## The run in every table\n\n\
         Every table's first column is `run_id`, the run's id (the first 16 hex digits of the SHA-256 of the effective \
         scene text, seed included: two runs of one scene text and seed have one id, and bit for bit one log). It is \
         the same in every row of a run's tables, so the rows of many runs read at once stay apart, and a run's tables \
         join on it and `step` (and `id`, `event`, … as each page says). A join on `step` alone works within one run \
         but keeps both `run_id` columns (polars names the copy `run_id_right`, and a second such join fails): join on \
         both.\n\n\
         Every file also carries the run as key-value metadata, in the Parquet footer (where polars and DuckDB's \
         `parquet_kv_metadata` read it) and in the Arrow schema the file embeds (where pyarrow reads it, and pandas, \
         which puts it in `DataFrame.attrs`):\n\n| key | value |\n|---|---|\n",
    );
    for (k, v) in TABLE_METADATA {
        index.push_str(&format!("| `{k}` | {v} |\n"));
    }
    index.push_str(&format!(
        "\n```python\n{METADATA_EXAMPLE}```\n\n\
         The materials and the disc thickness are also tables: [materials](materials.md) (one row per material) \
         and the [run](run.md) table's `thickness_m`.\n\n\
         ## Many runs\n\n\
         A glob reads the same table of many runs at once; `run_id` tells their rows apart, and the run table \
         says which run each id is. Polars' `include_file_paths` is the other way: a column naming the file each row \
         came from.\n\n```python\n{MANY_RUNS_EXAMPLE}```\n"
    ));
    pages.push(("README.md".into(), index));
    pages
}
