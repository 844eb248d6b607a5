"""Per-run figures of the analysis tables for docs/results.md (the study's four runs, sheared
frames only): candidates' mean normal force over all particles', candidate fraction, contact and
force anisotropy, the strong network, force chains, d50 and C_u.

    python3 scripts/analysis_stats.py [RUNS_DIR]
"""
import sys

import polars as pl

runs = sys.argv[1] if len(sys.argv) > 1 else "runs"
print("| run | F̄ cand / F̄ all | candidates | a_c start / max / end | a_f max | major dir. end | strong: contacts, Σf·l share | in chains | chain length (particles) | chain orientation (order) | d50 (mm) | C_u |")
print("|---|---|---|---|---|---|---|---|---|---|---|---|")
for r in ["shear_200kpa_uncrushable", "shear_200kpa_crushable", "shear_400kpa_uncrushable", "shear_400kpa_crushable"]:
    d = f"{runs}/{r}/analysis/"
    sheared = pl.col("shear_strain").is_not_null()
    cf = pl.read_parquet(d + "contact_forces.parquet").filter(sheared)
    fa = pl.read_parquet(d + "fabric.parquet").filter(sheared)
    fc = pl.read_parquet(d + "force_chains.parquet").filter(sheared)
    bi = pl.read_parquet(d + "breakage_index.parquet")
    ratio = cf["mean_normal_force_candidates_n"] / cf["mean_normal_force_n"]
    print(
        f"| {r} | {ratio.mean():.3f} ({ratio.min():.3f}–{ratio.max():.3f}) | {cf['candidate_fraction'].mean():.2f} "
        f"| {fa['contact_anisotropy'][0]:.3f} / {fa['contact_anisotropy'].max():.3f} / {fa['contact_anisotropy'][-1]:.3f} "
        f"| {fa['force_anisotropy'].max():.3f} | {fa['force_direction_deg'][-1]:.0f}° "
        f"| {fa['strong_contact_fraction'].mean():.2f}, {fa['strong_stress_share'].mean():.2f} "
        f"| {fc['chain_particle_fraction'].mean():.3f} | {fc['mean_chain_particles'].mean():.2f} "
        f"| {fc['chain_orientation_deg'].mean():.0f}° ({fc['chain_orientation_order'].mean():.2f}) "
        f"| {bi['d50_m'][0] * 1e3:.2f} → {bi['d50_m'][-1] * 1e3:.2f} | {bi['uniformity'][0]:.2f} → {bi['uniformity'][-1]:.2f} |"
    )
