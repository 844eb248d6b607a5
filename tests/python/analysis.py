"""A run's analysis tables, read as a pandas/polars user would: one row per frame where they
should be, joinable on `step`, consistent with the channel tables, units in the field metadata,
and the figures written.

    python3 tests/python/analysis.py RUN_DIR      (after `analyze RUN_DIR --plots`)
"""
import sys
from pathlib import Path

import pandas as pd
import polars as pl
import pyarrow.parquet as pq

run = Path(sys.argv[1])
a = run / "analysis"
particles = pl.read_parquet(a / "particles.parquet")
frames = particles.group_by("step").agg(pl.len().alias("n")).sort("step")

index = pl.read_parquet(a / "breakage_index.parquet").sort("step")
assert index["step"].to_list() == frames["step"].to_list()
assert (index["particle_count"] == frames["n"].cast(pl.UInt64)).all()
assert index["relative_breakage"].abs().max() < 1e-12, "an uncrushable run has B_r = 0"

# The exact curve reaches 1 in every frame; sieves never decrease within a frame.
psd = pl.read_parquet(a / "psd.parquet")
ends = psd.group_by("step").agg(pl.col("mass_passing").max())
assert ((ends["mass_passing"] - 1.0).abs() < 1e-12).all()
sieves = pl.read_parquet(a / "psd_sieves.parquet")
steps_ok = sieves.group_by("step").agg((pl.col("mass_passing").diff().drop_nulls() >= 0).all().alias("ok"))
assert steps_ok["ok"].all()

# Per-frame tables join on the run, step and time; fabric traces are 1; chains have at least three
# particles.
forces = pl.read_parquet(a / "contact_forces.parquet")
fabric = pl.read_parquet(a / "fabric.parquet")
chains = pl.read_parquet(a / "force_chains.parquet")
key = ["run_id", "step", "sim_time_s"]
joined = forces.join(fabric.drop("shear_strain"), on=key).join(chains.drop("shear_strain"), on=key)
assert joined.height == forces.height == frames.height
assert ((joined["fabric_xx"] + joined["fabric_yy"] - 1.0).abs() < 1e-12).all()
per_chain = pl.read_parquet(a / "chains.parquet")
assert per_chain.height > 0 and (per_chain["particle_count"] >= 3).all()
states = pl.read_parquet(a / "particle_states.parquet")
assert states.height == particles.height
members = states.filter(pl.col("chain").is_not_null()).group_by("step").agg(pl.len().alias("m")).sort("step")
check = members.join(chains.select("step", "particles_in_chains"), on="step")  # one run: step alone
assert (check["m"].cast(pl.UInt64) == check["particles_in_chains"]).all()
assert ((states["candidate"]) == (states["anisotropy"] > 0.33)).all()
rose = pl.read_parquet(a / "rose.parquet")
assert rose.height > 0 and rose["particle_id"].n_unique() == 1

# pandas and pyarrow read the same; units are in the field metadata.
df = pd.read_parquet(a / "contact_forces.parquet")
assert len(df) == forces.height and df["mean_normal_force_n"].gt(0).all()
field = pq.read_schema(a / "fabric.parquet").field("contact_direction_deg")
assert field.metadata[b"unit"] == b"deg", field.metadata

figs = a / "figures"
for name in ["stress_ratio", "normal_force", "anisotropy", "force_chains", "psd"]:
    assert (figs / f"{name}.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n", name
    assert (figs / f"{name}.svg").read_text().lstrip().startswith("<svg"), name
assert list(figs.glob("snapshot_gamma_*.png")) and list(figs.glob("rose_*.png"))
print(
    f"analysis tables ok: {frames.height} frames, {per_chain.height} chains, "
    f"mean a_c {fabric['contact_anisotropy'].mean():.3f}, candidates {forces['candidate_fraction'].mean():.2f}"
)
