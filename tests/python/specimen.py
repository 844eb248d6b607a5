"""Python check of a saved specimen (CI): `specimen.parquet` loads in polars and pandas with the
columns of the particles table, and its `crushdem.specimen` metadata agrees with the rows (count,
void ratio recomputed from the radii and the box).

    python3 tests/python/specimen.py RUN_DIR/specimen.parquet
"""
import json
import math
import pathlib
import sys

import pandas as pd
import polars as pl
import pyarrow.parquet as pq

path = pathlib.Path(sys.argv[1])
schemas = pathlib.Path(__file__).resolve().parents[2] / "schemas"
# The particles table's columns; a specimen is not a run's table, so no run_id column (its
# provenance is the file's metadata).
want = [f["name"] for f in json.loads((schemas / "parquet" / "particles.json").read_text())["fields"]
        if f["name"] != "run_id"]
df, pdf = pl.read_parquet(path), pd.read_parquet(path)
assert df.columns == want, (df.columns, want)
assert len(pdf) == df.height > 0

meta = json.loads(pq.read_metadata(path).metadata[b"crushdem.specimen"])
report = meta["report"]
assert report["particle_count"] == df.height, (report["particle_count"], df.height)
assert df["id"].n_unique() == df.height
solid = float((math.pi * df["radius_m"] ** 2).sum())
e = (report["box_width_m"] * report["box_height_m"] - solid) / solid
assert abs(e - report["void_ratio"]) < 1e-9, (e, report["void_ratio"])
print(f"specimen ok: {df.height} discs, e0 = {e:.5f}, grading {meta['spec']['grading']['kind']}, "
      f"sampler {meta['spec']['sampler']}, seed {meta['seed']}")
