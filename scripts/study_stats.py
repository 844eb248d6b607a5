"""Numbers for docs/results.md from the study runs' tables (run scripts/study_figures.sh first):
how well τ from the top ring and across its plane agree, how σ_y held, where the crushing happened
(contraction vs dilation), and the wall time of each run.

    python3 scripts/study_stats.py [RUNS_DIR]
"""
import json
import sys
from pathlib import Path

import polars as pl

runs = Path(sys.argv[1] if len(sys.argv) > 1 else "runs")
print("| run | mean |τ_top − τ_plane| / mean τ (γ ≥ 2 %) | σ_y mean / target, 1st–99th percentile | B_r at shear start | B_r gained while contracting / dilating | γ at max contraction | steps | Δt start → end (s) | wall time (s) |")
print("|---|---|---|---|---|---|---|---|---|---|")
for s in (200, 400):
    for c in ("crushable", "uncrushable"):
        name = f"shear_{s}kpa_{c}"
        d = runs / name
        m = pl.read_parquet(d / "analysis" / "macro.parquet")
        sh = m.filter(pl.col("stage") == "shear")
        late = sh.filter(pl.col("shear_strain") >= 0.02)
        agree = (late["shear_stress_top_pa"] - late["shear_stress_plane_pa"]).abs().mean() / late["shear_stress_top_pa"].mean()
        sig = sh["vertical_stress_pa"] / (s * 1e3)
        i_max = sh["volumetric_strain"].arg_max()
        g_max = sh["shear_strain"][i_max]
        br = sh["relative_breakage"]
        br0, br_peak, br_end = br[0], br[i_max], br[-1]
        timing = json.loads((d / "timing.json").read_text())
        wall = timing.get("wall_s", timing.get("wall_time_s", float("nan")))
        print(f"| {name} | {agree:.4f} | {sig.mean():.4f}, {sig.quantile(0.01):.3f}–{sig.quantile(0.99):.3f} | {br0:.4f} "
              f"| {br_peak - br0:.4f} / {br_end - br_peak:.4f} | {g_max:.3f} | {m['step'][-1]} "
              f"| {m['dt_s'][0]:.3e} → {m['dt_s'][-1]:.3e} | {wall:.0f} |")
