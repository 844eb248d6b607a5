//! Snapshots of the world as Arrow record batches (the bulk channels) and the macro sample.
//! Pure reads of the world: nothing here changes it.

use std::sync::Arc;

use arrow_array::{
    ArrayRef, BooleanArray, Float64Array, RecordBatch, StringArray, UInt16Array, UInt32Array, UInt64Array,
};
use arrow_schema::ArrowError;

use super::records::MacroSample;
use super::schema::{frame_schema, CONTACTS, PARTICLES, WALLS};
use crate::engine::boundary::WallMotion;
use crate::engine::math::Vec2;
use crate::engine::measure;
use crate::engine::particles::NO_PARENT;
use crate::engine::world::World;
use crate::lab::shear::ShearBox;
use arrow_schema::SchemaRef;
use std::sync::OnceLock;

/// The frame schemas, built once.
fn schema_of(which: usize) -> SchemaRef {
    static S: [OnceLock<SchemaRef>; 3] = [OnceLock::new(), OnceLock::new(), OnceLock::new()];
    S[which].get_or_init(|| frame_schema([PARTICLES, CONTACTS, WALLS][which])).clone()
}

fn u64s(v: Vec<u64>) -> ArrayRef {
    Arc::new(UInt64Array::from(v))
}
fn f64s(v: Vec<f64>) -> ArrayRef {
    Arc::new(Float64Array::from(v))
}

/// Velocities at the logged time: leapfrog keeps them half a step behind the positions, so
/// they are advanced by half a step with the current forces (before the first step they are
/// already the initial velocities).
fn synchronous_velocities(w: &World) -> (Vec<Vec2>, Vec<f64>) {
    let p = &w.particles;
    let half = if w.dt_prev_s == 0.0 || !w.forces_current { 0.0 } else { 0.5 * w.dt_s };
    let v = (0..p.len()).map(|k| p.v[k] + (p.force[k] * p.inv_mass[k] + w.gravity_m_s2) * half).collect();
    let om = (0..p.len())
        .map(|k| p.omega[k] + p.torque[k] * p.inv_inertia[k] * if w.rotation { half } else { 0.0 })
        .collect();
    (v, om)
}

/// `/frame/particles`: one row per particle, in store order.
pub fn particles_batch(w: &World) -> Result<RecordBatch, ArrowError> {
    let p = &w.particles;
    let n = p.len();
    let (v, om) = synchronous_velocities(w);
    let cols: Vec<ArrayRef> = vec![
        u64s(vec![w.step; n]),
        f64s(vec![w.time_s; n]),
        u64s(p.id.clone()),
        Arc::new(UInt64Array::from_iter(p.parent.iter().map(|&q| (q != NO_PARENT).then_some(q)))),
        Arc::new(UInt32Array::from(p.generation.clone())),
        Arc::new(UInt16Array::from(p.material.clone())),
        f64s(p.x.iter().map(|x| x.x).collect()),
        f64s(p.x.iter().map(|x| x.y).collect()),
        f64s(v.iter().map(|x| x.x).collect()),
        f64s(v.iter().map(|x| x.y).collect()),
        f64s(om),
        f64s(p.radius_m.clone()),
        f64s(p.mass_kg.clone()),
        f64s(p.force.iter().map(|x| x.x).collect()),
        f64s(p.force.iter().map(|x| x.y).collect()),
        f64s(p.torque.clone()),
    ];
    RecordBatch::try_new(schema_of(0), cols)
}

/// `/frame/contacts`: every active contact, disc–disc pairs first (in pair order), then walls.
pub fn contacts_batch(w: &World) -> Result<RecordBatch, ArrowError> {
    let (c, p) = (&w.contacts, &w.particles);
    let n = c.record.iter().filter(|r| r.active).count() + c.wrecord.iter().filter(|r| r.active).count();
    let mut id_i = Vec::with_capacity(n);
    let mut id_j = Vec::with_capacity(n);
    let mut is_wall = Vec::with_capacity(n);
    let mut group = Vec::with_capacity(n);
    let (mut fnn, mut ftn, mut nx, mut ny) =
        (Vec::with_capacity(n), Vec::with_capacity(n), Vec::with_capacity(n), Vec::with_capacity(n));
    let (mut cx, mut cy, mut ov, mut sl) =
        (Vec::with_capacity(n), Vec::with_capacity(n), Vec::with_capacity(n), Vec::with_capacity(n));
    let mut push = |i: usize, rec: &crate::engine::contacts::PairRecord| {
        let point = p.x[i] + rec.normal * rec.arm_m(p.radius_m[i]);
        fnn.push(rec.normal_n);
        ftn.push(rec.tangential_n);
        nx.push(rec.normal.x);
        ny.push(rec.normal.y);
        cx.push(point.x);
        cy.push(point.y);
        ov.push(rec.overlap_m);
        sl.push(rec.sliding);
    };
    for (k, rec) in c.record.iter().enumerate() {
        if rec.active {
            id_i.push(c.ids[k].0);
            id_j.push(Some(c.ids[k].1));
            is_wall.push(false);
            group.push(None);
            push(c.i()[k] as usize, rec);
        }
    }
    for (k, rec) in c.wrecord.iter().enumerate() {
        if rec.active {
            id_i.push(c.wids[k]);
            id_j.push(None);
            is_wall.push(true);
            group.push(Some(w.walls.segments[c.wseg[k] as usize].group));
            push(c.wi()[k] as usize, rec);
        }
    }
    let cols: Vec<ArrayRef> = vec![
        u64s(vec![w.step; n]),
        f64s(vec![w.time_s; n]),
        u64s(id_i),
        Arc::new(UInt64Array::from(id_j)),
        Arc::new(BooleanArray::from(is_wall)),
        Arc::new(UInt16Array::from(group)),
        f64s(fnn),
        f64s(ftn),
        f64s(nx),
        f64s(ny),
        f64s(cx),
        f64s(cy),
        f64s(ov),
        Arc::new(BooleanArray::from(sl)),
    ];
    RecordBatch::try_new(schema_of(1), cols)
}

pub fn motion_name(m: &WallMotion) -> &'static str {
    match m {
        WallMotion::Fixed => "fixed",
        WallMotion::Velocity { .. } => "velocity",
        WallMotion::Free { .. } => "free",
        WallMotion::Servo { .. } => "servo",
        WallMotion::Travel { .. } => "travel",
        WallMotion::Follow { .. } => "follow",
        WallMotion::Ring { .. } => "ring",
    }
}

/// `/frame/walls`: one row per wall group.
pub fn walls_batch(w: &World) -> Result<RecordBatch, ArrowError> {
    let g = &w.walls.groups;
    let n = g.len();
    let cols: Vec<ArrayRef> = vec![
        u64s(vec![w.step; n]),
        f64s(vec![w.time_s; n]),
        Arc::new(UInt16Array::from_iter_values(0..n as u16)),
        Arc::new(StringArray::from_iter_values(g.iter().map(|x| x.name.as_str()))),
        Arc::new(StringArray::from_iter_values(g.iter().map(|x| motion_name(&x.motion)))),
        f64s(g.iter().map(|x| x.displacement_m.x).collect()),
        f64s(g.iter().map(|x| x.displacement_m.y).collect()),
        f64s(g.iter().map(|x| x.velocity_m_s.x).collect()),
        f64s(g.iter().map(|x| x.velocity_m_s.y).collect()),
        f64s(g.iter().map(|x| x.force_n.x).collect()),
        f64s(g.iter().map(|x| x.force_n.y).collect()),
        Arc::new(UInt32Array::from_iter_values(g.iter().map(|x| x.contact_count))),
    ];
    RecordBatch::try_new(schema_of(2), cols)
}

/// `/series/macro` at the current step; the shear columns are those of `shear_box` (null without).
pub fn macro_sample(w: &World, shear_box: Option<&ShearBox>, stage_index: u32, stage: &str) -> MacroSample {
    let e = &w.energy;
    let stored_j = measure::stored_energy(w);
    let (have, put_in) = measure::energy_balance_of(w, e.kinetic_j, stored_j);
    let s = shear_box.map(|sb| crate::lab::shear::measure(w, sb));
    let of = |f: fn(&crate::lab::shear::ShearState) -> f64| s.as_ref().map(f).filter(|v| v.is_finite());
    MacroSample {
        step: w.step,
        sim_time_s: w.time_s,
        stage_index,
        stage: stage.to_string(),
        dt_s: w.dt_s,
        dt_limit_s: w.limit.dt_s,
        dt_rule: w.dt_rule.name().to_string(),
        particle_count: w.particles.len() as u64,
        contact_count: w.contacts.record.iter().filter(|r| r.active).count() as u64,
        wall_contact_count: w.contacts.wrecord.iter().filter(|r| r.active).count() as u64,
        coordination_number: measure::coordination_number(w),
        kinetic_energy_j: e.kinetic_j,
        stored_energy_j: stored_j,
        dissipated_normal_j: e.dissipated_normal_j,
        dissipated_tangential_j: e.dissipated_tangential_j,
        gravity_work_j: e.gravity_work_j,
        wall_work_j: e.wall_work_j,
        energy_balance_error: if put_in.abs() > 0.0 { (have - put_in) / put_in.abs() } else { 0.0 },
        unbalanced_force_ratio: measure::unbalanced_force_ratio(w),
        max_overlap_ratio: w.max_overlap_ratio,
        neighbor_rebuilds: w.verlet.rebuilds,
        shear_strain: s.and_then(|s| s.shear_strain),
        volumetric_strain: s.and_then(|s| s.volumetric_strain),
        shear_stress_top_pa: of(|s| s.shear_stress_top_pa),
        shear_stress_plane_pa: of(|s| s.shear_stress_plane_pa),
        vertical_stress_pa: of(|s| s.vertical_stress_pa),
        stress_ratio: of(|s| s.shear_stress_top_pa / s.vertical_stress_pa),
        zone_stress_xx_pa: of(|s| s.zone_stress_xx_pa),
        zone_stress_yy_pa: of(|s| s.zone_stress_yy_pa),
        zone_stress_xy_pa: of(|s| s.zone_stress_xy_pa),
        relative_breakage: of(|s| s.relative_breakage),
        d50_m: of(|s| s.d50_m),
        inertial_number: of(|s| s.inertial_number),
        void_ratio: of(|s| s.void_ratio),
        relaxation_volumetric_strain: of(|s| s.relaxation_volumetric_strain),
    }
}
