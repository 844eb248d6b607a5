"""Compares the quasi-static runs of scripts/quasi_static.sh: for τ/σ_y and ε_v against γ, the
change from halving the shear speed (per seed, RMS over γ of the paired difference) against the
seed-to-seed scatter (RMS over γ of the standard deviation across seeds at each speed). Prints a
Markdown table.

    python3 scripts/quasi_static_compare.py [RUNS_DIR]
"""
import sys
from pathlib import Path

import numpy as np
import polars as pl

runs = Path(sys.argv[1] if len(sys.argv) > 1 else "runs/quasi_static")
grid = np.linspace(0.01, 0.20, 96)
curves = {}  # (seed, speed) -> {column: values on the grid}
for d in sorted(runs.glob("seed*_v*")):
    seed, speed = d.name.split("_v")
    m = pl.read_parquet(d / "analysis" / "macro.parquet").filter(pl.col("stage") == "shear")
    g = m["shear_strain"].to_numpy()
    curves[(seed, float(speed))] = {
        c: np.interp(grid, g, m[c].to_numpy()) for c in ("stress_ratio", "volumetric_strain", "inertial_number")
    }
    curves[(seed, float(speed))]["max_I"] = m["inertial_number"].max()
speeds = sorted({s for _, s in curves})
seeds = sorted({k for k, _ in curves})
fast, slow = speeds[-1], speeds[0]
rms = lambda a: float(np.sqrt(np.mean(np.square(a))))
print(f"{len(seeds)} seeds, speeds {fast} and {slow} m/s, γ from {grid[0]} to {grid[-1]}\n")
print("| quantity | paired change from halving the speed (RMS, mean over seeds) | seed-to-seed scatter σ (RMS), full / half speed | paired change / σ | change of the seed-mean curve (RMS) | its standard error σ√(2/n) |")
print("|---|---|---|---|---|---|")
for col, label in (("stress_ratio", "τ/σ_y"), ("volumetric_strain", "ε_v")):
    change = np.mean([rms(curves[(s, fast)][col] - curves[(s, slow)][col]) for s in seeds])
    scatter = {v: rms(np.std([curves[(s, v)][col] for s in seeds], axis=0, ddof=1)) for v in (fast, slow)}
    mean_change = rms(np.mean([curves[(s, fast)][col] for s in seeds], axis=0)
                      - np.mean([curves[(s, slow)][col] for s in seeds], axis=0))
    se = scatter[fast] * np.sqrt(2 / len(seeds))
    print(f"| {label} | {change:.4f} | {scatter[fast]:.4f} / {scatter[slow]:.4f} | {change / scatter[fast]:.2f} "
          f"| {mean_change:.4f} | {se:.4f} |")
print()
print(f"largest inertial number while shearing: {max(c['max_I'] for (s, v), c in curves.items() if v == fast):.2e} "
      f"(full speed), {max(c['max_I'] for (s, v), c in curves.items() if v == slow):.2e} (half)")
