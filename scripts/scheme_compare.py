"""The study's four runs under two numerical schemes (e.g. the explicit and the semi-implicit
dashpot, same specimen): peak τ/σ_y and where, the largest contraction, ε_v and B_r at the end,
breakages, steps and wall time of each, and the RMS difference of the τ/σ_y, ε_v and B_r curves
over γ. Run `analyze` on every run first.

    python3 scripts/scheme_compare.py RUNS_A RUNS_B [LABEL_A LABEL_B]
"""
import json
import sys
from pathlib import Path

import numpy as np
import polars as pl

a, b = Path(sys.argv[1]), Path(sys.argv[2])
la, lb = (sys.argv[3], sys.argv[4]) if len(sys.argv) > 4 else (a.name, b.name)
grid = np.linspace(0.005, 0.35, 346)


def run(d):
    m = pl.read_parquet(d / "analysis" / "macro.parquet").filter(pl.col("stage") == "shear")
    g = m["shear_strain"].to_numpy()
    ev = pl.read_parquet(d / "analysis" / "breakage_events.parquet")
    timing = json.loads((d / "timing.json").read_text())
    meta = pl.read_parquet(d / "analysis" / "run.parquet")
    curves = {c: np.interp(grid, g, m[c].to_numpy()) for c in ("stress_ratio", "volumetric_strain", "relative_breakage")}
    k = int(np.argmax(curves["stress_ratio"]))
    return {
        "peak": (curves["stress_ratio"][k], grid[k]),
        "contraction": (m["volumetric_strain"].max(), g[int(m["volumetric_strain"].arg_max())]),
        "end": (m["volumetric_strain"][-1], m["relative_breakage"][-1]),
        "breakages": ev.height,
        "steps": int(meta["final_step"][0]),
        "wall": timing.get("wall_s", timing.get("wall_time_s", float("nan"))),
        "curves": curves,
    }


rms = lambda x: float(np.sqrt(np.mean(np.square(x))))
print(f"| run | scheme | peak τ/σ_y (at γ) | largest contraction ε_v (at γ) | ε_v at γ = 0.35 | B_r at γ = 0.35 | breakages | steps | wall time (s) |")
print("|---|---|---|---|---|---|---|---|---|")
diffs = []
for s in (200, 400):
    for c in ("crushable", "uncrushable"):
        name = f"shear_{s}kpa_{c}"
        ra, rb = run(a / name), run(b / name)
        for label, r in ((la, ra), (lb, rb)):
            print(
                f"| {s} kPa {c} | {label} | {r['peak'][0]:.3f} ({r['peak'][1]:.3f}) | {r['contraction'][0]:.4f} "
                f"({r['contraction'][1]:.3f}) | {r['end'][0]:.4f} | {r['end'][1]:.4f} | {r['breakages']} | {r['steps']} | {r['wall']:.0f} |"
            )
        diffs.append((name, *(rms(ra["curves"][q] - rb["curves"][q]) for q in ("stress_ratio", "volumetric_strain", "relative_breakage"))))
print()
print(f"| run | RMS over γ of {la} − {lb}: τ/σ_y | ε_v | B_r |")
print("|---|---|---|---|")
for name, t, e, br in diffs:
    print(f"| {name} | {t:.4f} | {e:.4f} | {br:.4f} |")
