"""A run that starts from a saved state, read as a polars user and an MCAP reader would: its
`crushdem.run` record names the state file (path, SHA-256, provenance), its macro series goes
on from the state's step and time with the shear box measured, and it ends unloaded.

    python3 tests/python/state.py RUN_DIR STATE_FILE TARGET_PA
"""
import hashlib
import json
import sys
from pathlib import Path

import polars as pl
from mcap.reader import make_reader

run, state, target = Path(sys.argv[1]), Path(sys.argv[2]), float(sys.argv[3])

with open(run / "run.mcap", "rb") as f:
    meta = {m.name: m.metadata for m in make_reader(f).iter_metadata()}
source = json.loads(meta["crushdem.run"]["state_source"])
assert source["sha256"] == hashlib.sha256(state.read_bytes()).hexdigest(), source
provenance = source["provenance"]
assert provenance["stage"][1] == "shear", provenance

macro = pl.read_parquet(run / "analysis" / "macro.parquet")
first, last = macro.row(0, named=True), macro.row(-1, named=True)
# The counters go on from the state's instant, and the first row is that instant.
assert first["step"] == provenance["step"] and first["sim_time_s"] == provenance["time_s"], (first, provenance)
# The shear box came with the state: γ is measured, and stays where the shear left it.
assert macro["shear_strain"].null_count() == 0
assert abs(last["shear_strain"] - first["shear_strain"]) < 1e-3, (first["shear_strain"], last["shear_strain"])
assert abs(last["vertical_stress_pa"] - target) <= 0.01 * target, last["vertical_stress_pa"]
print(f"state.py: {run} from {state.name} (step {provenance['step']}), σ_y {last['vertical_stress_pa'] / 1e3:.1f} kPa")
