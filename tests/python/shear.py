"""A simple-shear run's tables, read as a pandas/polars user would: the shear columns of
`macro` are present, null before shearing, and tell a consistent story.

    python3 tests/python/shear.py RUN_DIR
"""
import sys
from pathlib import Path

import pandas as pd
import polars as pl

run = Path(sys.argv[1])
macro = pl.read_parquet(run / "analysis" / "macro.parquet")
shear = macro.filter(pl.col("stage") == "shear")
before = macro.filter(pl.col("stage") == "consolidate")
assert shear.height > 10, shear.height

# Strains count from the start of shearing: null before it, set during it.
assert before["shear_strain"].null_count() == before.height
assert shear["shear_strain"].null_count() == 0
gamma_end = shear["shear_strain"][-1]
assert abs(gamma_end - 0.05) < 1e-3, gamma_end

# τ from the top ring and from the plane below it agree on average (quasi-static).
late = shear.filter(pl.col("shear_strain") >= 0.01)
top, plane = late["shear_stress_top_pa"].mean(), late["shear_stress_plane_pa"].mean()
assert abs(top - plane) <= 0.01 * top, (top, plane)
ratio = late["stress_ratio"]
assert ((ratio - late["shear_stress_top_pa"] / late["vertical_stress_pa"]).abs() < 1e-9).all()
assert (late["inertial_number"] <= 1e-3).all()

# pandas reads the same table, nulls as NaN.
df = pd.read_parquet(run / "analysis" / "macro.parquet")
assert df["shear_strain"].isna().sum() == before.height + (macro.height - before.height - shear.height)
walls = pl.read_parquet(run / "analysis" / "walls.parquet")
rings = walls.filter(pl.col("motion") == "ring")["name"].unique().sort().to_list()
assert rings == [f"ring_{i}" for i in range(1, 6)], rings
print(f"shear tables ok: γ = {gamma_end:.4f}, τ/σ_y = {ratio[-1]:.3f}, {len(rings)} rings")
