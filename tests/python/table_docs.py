"""The examples of the table pages (docs/tables/*.md, generated from src/io/format/schema.rs),
run as they stand against real runs, and what they compute checked: the metadata one-liners of
pyarrow, polars and pandas agree with the run table, the rows of many runs stay apart by run_id,
one frame is one step, the contacts ↔ particles join finds both bodies of every contact at its
step (the branch vector agrees with the logged normal and overlap), and a grain's mass follows
from the materials table and the disc thickness.

    python3 tests/python/table_docs.py RUN_DIR [RUN_DIR ...]   (each after `analyze RUN_DIR`)

The examples read `runs/RUN/analysis/...` and `runs/*/analysis/...`: they run in a scratch
directory whose `runs/RUN` is the first RUN_DIR and whose `runs/*` are all of them.
"""
import json
import math
import os
import re
import sys
import tempfile
from pathlib import Path

import polars as pl

docs = Path(__file__).resolve().parents[2] / "docs" / "tables"
runs = [Path(r).resolve() for r in sys.argv[1:]]
assert runs, __doc__
scratch = Path(tempfile.mkdtemp(prefix="crushdem-table-docs-"))
(scratch / "runs").mkdir()
names = ["RUN"] + [f"{k}_{r.name}" for k, r in enumerate(runs[1:], 1)]
for name, r in zip(names, runs):
    assert (r / "analysis" / "run.parquet").is_file(), f"{r}: run `analyze` first"
    (scratch / "runs" / name).symlink_to(r)
os.chdir(scratch)
ids = {name: pl.read_parquet(f"runs/{name}/analysis/run.parquet")["run_id"].item() for name in names}
assert len(set(ids.values())) == len(runs), f"give runs of different scenes or seeds: {ids}"
run_id = ids["RUN"]
a = "runs/RUN/analysis/"

BLOCK = re.compile(r"^```python\n(.*?)^```", re.S | re.M)


def examples(page):
    return BLOCK.findall((docs / page).read_text())


def run(code, where):
    ns = {"__name__": "__doc_example__"}
    try:
        exec(compile(code, where, "exec"), ns)
    except Exception as e:  # noqa: BLE001 (any failure of an example is the finding)
        sys.exit(f"{where}: the example fails: {e!r}\n{code}")
    return ns


def close(x, y, rel=1e-9, abs_=0.0):
    return abs(x - y) <= max(rel * max(abs(x), abs(y)), abs_)


# Every table page: its generic example reads one run and many, with the run id in every row.
pages = sorted(p.name for p in docs.glob("*.md") if p.name != "README.md")
assert len(pages) >= 21, pages
for page in pages:
    table = page[:-3]
    code = examples(page)[0]
    path = re.search(r'pl\.read_parquet\("(runs/RUN/[^"]+)"\)', code).group(1)
    if not Path(path).is_file():
        # `analyze events` writes event_history; an analysis table with no row has no file.
        print(f"{table:20s} (no {path} in this run: not run)")
        continue
    ns = run(code, f"docs/tables/{page}")
    df, many, pdf = ns["df"], ns["many"], ns["pdf"]
    assert df.columns[0] == "run_id" and (df["run_id"] == run_id).all(), table
    assert len(pdf) == df.height and list(pdf.columns) == df.columns, table
    have = [n for n in names if Path(path.replace("/RUN/", f"/{n}/")).is_file()]
    per_run = many.group_by("run_id").len()
    for n in have:
        rows = pl.read_parquet(path.replace("/RUN/", f"/{n}/")).height
        got = per_run.filter(pl.col("run_id") == ids[n])["len"].sum()
        assert got == rows, (table, n, got, rows)
    assert many.height == per_run["len"].sum() and set(per_run["run_id"]) <= {ids[n] for n in have}, table
    print(f"{table:20s} example ok ({df.height} rows here, {many.height} in {len(have)} runs)")

# The index: the run's metadata in the three libraries, and many runs at once.
meta_code, many_code = examples("README.md")
ns = run(meta_code, "docs/tables/README.md (metadata)")
assert ns["run_id"] == ns["same"] == ns["also"] == run_id, (ns["run_id"], ns["same"], ns["also"], run_id)
materials = pl.read_parquet(a + "materials.parquet")
assert [m["name"] for m in ns["materials"]] == materials["name"].to_list()
assert [m["density_kg_m3"] for m in ns["materials"]] == materials["density_kg_m3"].to_list()
ns = run(many_code, "docs/tables/README.md (many runs)")
with_macro = [n for n in names if Path(f"runs/{n}/analysis/macro.parquet").is_file()]
assert sorted(ns["last"]["run_id"].to_list()) == sorted(ids[n] for n in with_macro)
assert ns["last"]["scene_name"].null_count() == 0, "every run_id names its run"
assert ns["by_file"]["path"].n_unique() == len(with_macro)
print(f"metadata and many-runs examples ok ({len(with_macro)} runs)")

# particles: one frame is one step, every particle once; the per-frame counts add up.
ns = run(examples("particles.md")[1], "docs/tables/particles.md (examples)")
frame, per_frame = ns["frame"], ns["per_frame"]
particles = pl.read_parquet(a + "particles.parquet")
assert frame["step"].unique().to_list() == [ns["last"]] and frame["id"].n_unique() == frame.height
assert per_frame.filter(pl.col("step") == ns["last"])["particles"].item() == frame.height
assert per_frame["particles"].sum() == particles.height and per_frame.height == particles["step"].n_unique()
print(f"particles examples ok (last frame: {frame.height} particles at step {ns['last']})")

# contacts: both bodies of every disc–disc contact of the frame, at that step; the branch vector
# is along the logged normal and its length is r_i + r_j − overlap. The wall contacts find their
# disc and wall group.
ns = run(examples("contacts.md")[1], "docs/tables/contacts.md (examples)")
pairs, on_walls, step = ns["pairs"], ns["on_walls"], ns["step"]
contacts = pl.read_parquet(a + "contacts.parquet").filter(pl.col("step") == step)
assert pairs.height == contacts.filter(~pl.col("is_wall")).height > 0, (pairs.height, step)
assert on_walls.height == contacts.filter(pl.col("is_wall")).height, (on_walls.height, step)
scale = pairs["radius_i_m"].min()
for c in pairs.iter_rows(named=True):
    d = math.hypot(c["branch_x_m"], c["branch_y_m"])
    assert close(c["radius_i_m"] + c["radius_j_m"] - d, c["overlap_m"], 1e-6, 1e-9 * scale), c
    assert close(c["branch_x_m"] / d, c["nx"], 1e-6, 1e-9) and close(c["branch_y_m"] / d, c["ny"], 1e-6, 1e-9), c
print(f"contacts examples ok ({pairs.height} disc–disc and {on_walls.height} wall contacts at step {step})")

# materials: every particle finds its material; a grain's mass is ρ π r² thickness.
ns = run(examples("materials.md")[1], "docs/tables/materials.md (examples)")
joined = ns["particles"]
assert joined.height == particles.height and joined["material_name"].null_count() == 0
grains = joined.filter(pl.col("generation") == 0)
assert grains.height > 0
assert ((grains["disc_mass_kg"] / grains["mass_kg"] - 1).abs() < 1e-12).all()
print(f"materials examples ok ({materials.height} materials, thickness {ns['thickness_m']} m)")
print("table docs ok:", json.dumps(ids))
