"""The sweep's Hive-partitioned dataset, read in one call by polars and by DuckDB: one partition per
row of the parameter table, partition columns carrying the table's values, rows equal to each
run's own tables, and self-describing run folders.

    python3 tests/python/pipeline.py RESULTS_DIR SWEEP_TABLE
"""
import csv
import json
import sys
from pathlib import Path

import tomllib

import duckdb
import polars as pl

results, table = Path(sys.argv[1]), Path(sys.argv[2])
rows = list(csv.DictReader(open(table, newline=""), delimiter="\t"))
keys = [k for k in rows[0] if k not in ("run", "scene", "specimen_scene", "seed")]
dataset = results / "sweep" / "dataset"

macro = pl.scan_parquet(dataset / "macro" / "**" / "*.parquet", hive_partitioning=True).collect()
for col in ["seed", *keys]:
    assert col in macro.columns, (col, macro.columns)
groups = macro.group_by(["seed", *keys]).agg(pl.len().alias("n"))
assert groups.height == len(rows), groups

con = duckdb.connect()
glob = str(dataset / "macro" / "**" / "*.parquet")
n_duck = con.execute(f"select count(*) from read_parquet('{glob}', hive_partitioning = true)").fetchone()[0]
assert n_duck == macro.height, (n_duck, macro.height)
parts = con.execute(
    f"select count(distinct (seed, \"{keys[0]}\")) from read_parquet('{glob}', hive_partitioning = true)"
).fetchone()[0]
assert parts == len({(r["seed"], r[keys[0]]) for r in rows}), parts

for r in rows:
    run = results / "sweep" / "runs" / r["run"]
    params = json.loads((run / "params.json").read_text())
    assert params["row"] == r and params["seed"] == int(r["seed"]), params
    own = pl.read_parquet(run / "analysis" / "macro.parquet")
    sel = macro.filter(pl.col("seed") == int(r["seed"]))
    for k in keys:
        sel = sel.filter(pl.col(k).cast(pl.Float64) == float(r[k]))
    assert sel.height == own.height, (r["run"], sel.height, own.height)
    assert (sel.sort("step")["kinetic_energy_j"] == own.sort("step")["kinetic_energy_j"]).all()
    # The log's own record of the run agrees with the table row.
    runrow = pl.read_parquet(run / "analysis" / "run.parquet")
    assert runrow["seed"][0] == int(r["seed"]) and runrow["status"][0] == "completed", runrow
    # The effective scene text in the log holds every overridden key with the table's value.
    scene = tomllib.loads(runrow["scene_toml"][0])
    for k in keys:
        node = scene
        for part in k.split("."):
            node = node[part]
        assert float(node) == float(r[k]), (r["run"], k, node)

index = pl.scan_parquet(dataset / "breakage_index" / "**" / "*.parquet", hive_partitioning=True).collect()
print(f"pipeline dataset ok: {len(rows)} runs, {macro.height} macro rows, {index.height} breakage_index rows, "
      f"partitions {['seed', *keys]}")
