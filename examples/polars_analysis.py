"""A small polars analysis of a run, straight from the Parquet tables `analyze` writes.

    cargo run --release --bin simulate -- -o runs/deposition --force
    cargo run --release --bin analyze -- runs/deposition
    python3 examples/polars_analysis.py runs/deposition
"""
import sys

import polars as pl

run = sys.argv[1] if len(sys.argv) > 1 else "runs/deposition"
t = f"{run}/analysis"

info = pl.read_parquet(f"{t}/run.parquet")
print(f"run {info['run_id'][0]}  scene {info['scene_name'][0]}  seed {info['seed'][0]}  status {info['status'][0]}")

# The materials and their contact laws; discs are thickness_m thick.
materials = pl.read_parquet(f"{t}/materials.parquet")
print(f"discs {info['thickness_m'][0]} m thick")
print(materials.select("material", "name", "density_kg_m3", "normal_stiffness_n_m", "friction", "damping_model"))

# Energy history from the macro series.
macro = pl.read_parquet(f"{t}/macro.parquet")
print(macro.select("sim_time_s", "kinetic_energy_j", "coordination_number", "unbalanced_force_ratio").tail(5))

# Per frame: mean contact normal force and the share of sliding contacts (disc–disc only).
contacts = pl.scan_parquet(f"{t}/contacts.parquet").filter(~pl.col("is_wall"))
per_frame = (
    contacts.group_by("step")
    .agg(
        pl.col("sim_time_s").first(),
        pl.len().alias("contacts"),
        pl.col("normal_force_n").mean().alias("mean_normal_force_n"),
        pl.col("sliding").mean().alias("sliding_fraction"),
    )
    .sort("step")
    .collect()
)
print(per_frame.tail(5))

# Final packing: solid area fraction of the bed below the highest disc top, and the mass of each
# material in it (particles.material is materials.material; tables join on run_id too).
p = pl.read_parquet(f"{t}/particles.parquet")
last = p.filter(pl.col("step") == p["step"].max())
area = (3.141592653589793 * last["radius_m"] ** 2).sum()
top = (last["y_m"] + last["radius_m"]).max()
walls = pl.read_parquet(f"{t}/walls.parquet")
print(f"{last.height} discs, solid area {area:.4e} m², bed height {top:.4f} m, wall rows {walls.height}")
by_material = (
    last.join(materials.select("run_id", "material", "name"), on=["run_id", "material"])
    .group_by("name")
    .agg(pl.len().alias("discs"), pl.col("mass_kg").sum())
    .sort("name")
)
print(by_material)
