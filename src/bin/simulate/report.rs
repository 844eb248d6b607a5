//! What a run prints when it ends (the summary, the specimen) and the wall-clock facts it keeps
//! beside its log.

use std::path::Path;

use crushdem::engine::measure;
use crushdem::io::scene::Scene;
use crushdem::lab::shear::{describe, measure as measure_shear};
use crushdem::lab::specimen::SpecimenReport;

use crate::{note, say};

pub fn print_specimen(r: &SpecimenReport) {
    say(format!(
        "specimen        {} discs, D {:.3e}–{:.3e} m, {} sampler ({} draws, acceptance {:.4} vs {:.4} expected)",
        r.particle_count, r.d_min_m, r.d_max_m, r.sampler, r.draws, r.acceptance_rate, r.expected_acceptance_rate
    ));
    say(format!(
        "                e₀ {:.5} (target {})   box {:.4} × {:.4} m   {} compaction",
        r.void_ratio, r.target_void_ratio, r.box_width_m, r.box_height_m, r.compaction
    ));
    say(format!(
        "                overlap max {:.3e} mean {:.3e} of a radius   coordination {:.3} (mechanical {:.3}, rattlers {:.1} %)",
        r.max_overlap_ratio,
        r.mean_overlap_ratio,
        r.coordination_number,
        r.mechanical_coordination_number,
        100.0 * r.rattler_fraction
    ));
    say(format!(
        "                σ_xx {:.4e} Pa  σ_yy {:.4e} Pa   UFR {:.3e}   mass PSD vs grading: max |ΔΦ| {:.4}",
        r.stress_xx_pa, r.stress_yy_pa, r.unbalanced_force_ratio, r.mass_psd_deviation
    ));
    let sieve: Vec<String> =
        r.sieve.iter().map(|s| format!("{:.1}mm {:.3}/{:.3}", 1e3 * s.size_m, s.passing, s.target_passing)).collect();
    say(format!("                passing (specimen/target): {}", sieve.join("  ")));
}

/// Wall-clock facts of the run, kept beside (not in) the log so the log stays bit-identical:
/// this process's wall time and the steps it took (a resumed run's from its checkpoint's step,
/// `first_step`), so the rate is this process's.
pub fn write_timing(dir: &Path, scene: &Scene, (wall_s, first_step): (f64, u64)) {
    let w = &scene.world;
    let t = serde_json::json!({
        "wall_s": wall_s,
        "threads": rayon::current_num_threads(),
        "simd": crushdem::engine::simd::path().name(),
        "first_step": first_step,
        "steps": w.step.saturating_sub(first_step),
        "particles": w.particles.len(),
        "particle_steps_per_s": w.step.saturating_sub(first_step) as f64 * w.particles.len() as f64 / wall_s.max(1e-9),
    });
    if let Err(e) = std::fs::write(dir.join("timing.json"), format!("{t:#}\n")) {
        note(format!("warning: cannot write timing.json: {e}"));
    }
}

pub fn summary(
    scene: &Scene,
    (wall_s, first_step): (f64, u64),
    run_dir: &Path,
    logs: &[&str],
    stats: &crushdem::io::log::logger::LogStats,
) {
    let w = &scene.world;
    let e = &w.energy;
    let (have, put_in) = measure::energy_balance(w);
    say(format!("scene           {} ({})", scene.name, scene.file));
    say(format!(
        "particles       {}   contacts {} (+{} wall)   coordination {:.2}",
        w.particles.len(),
        w.contacts.record.iter().filter(|r| r.active).count(),
        w.contacts.wrecord.iter().filter(|r| r.active).count(),
        measure::coordination_number(w)
    ));
    say(format!(
        "steps           {}   simulated {:.4e} s   Δt {:.3e} s from {} (stability limit {:.3e} s, set by {})",
        w.step, w.time_s, w.dt_s, w.dt_rule, w.limit.dt_s, w.limit.mode
    ));
    let resumed = if first_step > 0 { format!("   (this process: from step {first_step})") } else { String::new() };
    say(format!(
        "wall time       {:.2} s   {:.3e} particle-steps/s   {} neighbour rebuilds{resumed}",
        wall_s,
        w.step.saturating_sub(first_step) as f64 * w.particles.len() as f64 / wall_s.max(1e-9),
        w.verlet.rebuilds
    ));
    say(format!(
        "energy (J)      kinetic {:.4e}  stored {:.4e}  dissipated {:.4e} (normal {:.4e}, tangential {:.4e})",
        e.kinetic_j,
        measure::stored_energy(w),
        e.dissipated_normal_j + e.dissipated_tangential_j,
        e.dissipated_normal_j,
        e.dissipated_tangential_j
    ));
    say(format!(
        "                work of gravity {:.4e}  work of walls {:.4e}  balance error {:.3e}",
        e.gravity_work_j,
        e.wall_work_j,
        if put_in.abs() > 0.0 { (have - put_in) / put_in.abs() } else { 0.0 }
    ));
    say(format!(
        "max overlap     {:.3e} of the smaller radius   unbalanced force ratio {:.3e}",
        w.max_overlap_ratio,
        measure::unbalanced_force_ratio(w)
    ));
    for (name, f) in measure::wall_forces(w) {
        say(format!("wall `{name}`      force ({:.4e}, {:.4e}) N", f.x, f.y));
    }
    if let Some(sb) = &scene.shear_box {
        say(format!("simple shear    {}", describe(&measure_shear(w, sb))));
    }
    for n in logs {
        let p = run_dir.join(n);
        let size = std::fs::metadata(&p).map(|m| m.len()).unwrap_or(0);
        say(format!("log             {}  {:.2} MB", p.display(), size as f64 / 1e6));
    }
    say(format!(
        "                {} messages: {} particle / {} contact frames, {} breakage events",
        stats.messages, stats.particle_frames, stats.contact_frames, stats.breakage_events
    ));
}
