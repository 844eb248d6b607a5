"""The Python package against the CLI it wraps (run after `pip install ./python`):

- a scene run from Python with a log directory writes the log `simulate` writes — every
  message (topic, time, bytes) and the `crushdem.run` record — and `crushdem.analyze` replays it
  into the tables `analyze` writes;
- the state is read as Arrow (polars and pandas, no copy), stage by stage;
- a bad scene raises SceneError with the CLI's message; dicts load as the TOML they mirror;
- a saved state starts another scene that goes on bit for bit;
- Ctrl-C stops a run at the next step with KeyboardInterrupt and leaves a finished log.

    python3 tests/python/bindings.py SIMULATE_BINARY SCRATCH_DIR
"""
import json
import os
import shutil
import subprocess
import sys
import tomllib
from pathlib import Path

import pandas as pd
import polars as pl
from mcap.reader import make_reader

import crushdem

simulate, scratch = Path(sys.argv[1]), Path(sys.argv[2])
shutil.rmtree(scratch, ignore_errors=True)
scratch.mkdir(parents=True)
root = Path(__file__).resolve().parents[2]
scene_file = root / "examples" / "deposition.toml"
sets = ["stages.0.max_time_s=0.05", "output.particles.interval_steps=500"]


def log(run):
    with open(run / "run.mcap", "rb") as f:
        r = make_reader(f)
        messages = [(c.topic, m.log_time, m.data) for _, c, m in r.iter_messages()]
    with open(run / "run.mcap", "rb") as f:
        meta = {m.name: dict(m.metadata) for m in make_reader(f).iter_metadata()}
    return messages, meta


# The same run from the CLI and from Python: the same log.
cli = scratch / "cli"
args = [str(simulate), str(scene_file), "-o", str(cli), "--force", "--quiet"]
for s in sets:
    args += ["--set", s]
subprocess.run(args, check=True, capture_output=True)
scene = crushdem.Scene.from_file(str(scene_file), set=sets)
assert scene.stages == ["deposit"], scene.stages
api = scratch / "api"
with crushdem.Simulation(scene, log_dir=api, force=True) as sim:
    outcome = sim.run_stage()
    assert outcome["stage"] == "deposit" and outcome["steps"] > 0, outcome
    discs = pl.from_arrow(sim.particles())
    contacts = sim.contacts().to_pandas()
    walls = pl.from_arrow(sim.walls())
    state = sim.macro_state()
    steps, run_id = sim.step_count, sim.run_id
(m_cli, meta_cli), (m_api, meta_api) = log(cli), log(api)
assert len(m_api) == len(m_cli) > 10, (len(m_api), len(m_cli))
for a, b in zip(m_cli, m_api):
    assert a == b, f"message {a[0]} at {a[1]} differs"
# The same record (a build from an uncommitted tree marks its revision "-dirty").
clean = lambda r: {**r, "git_revision": r["git_revision"].removesuffix("-dirty")}
assert clean(meta_api["crushdem.run"]) == clean(meta_cli["crushdem.run"])
assert json.loads(meta_api["crushdem.run_end"]["final_step"]) == steps
assert meta_api["crushdem.run"]["run_id"] == run_id

# The state as Arrow, the same as the log's last frame.
assert discs.height == 580 and {"id", "x_m", "y_m", "radius_m"} <= set(discs.columns), discs.columns
assert isinstance(contacts, pd.DataFrame) and len(contacts) > 0 and "normal_force_n" in contacts.columns, contacts.columns
assert walls.height == 1 and state["step"] == steps, state

# The analysis of the Python-written log is the CLI's analysis of its own.
tables = crushdem.analyze(api)
assert {"particles", "macro", "psd", "breakage_index"} <= set(tables), sorted(tables)
subprocess.run([str(simulate.parent / "analyze"), str(cli)], check=True, capture_output=True)
for name in ["particles", "contacts", "macro", "psd"]:
    a = pl.read_parquet(cli / "analysis" / f"{name}.parquet")
    b = pl.read_parquet(tables[name])
    assert a.equals(b), name

# A bad scene: the CLI's message, as SceneError.
bad = scratch / "bad.toml"
bad.write_text(scene_file.read_text().replace("friction = 0.5", "friction = -0.5"))
cli_err = subprocess.run([str(simulate), str(bad), "-o", str(scratch / "bad")], capture_output=True, text=True).stderr
try:
    crushdem.Scene.from_file(str(bad))
    raise AssertionError("a negative friction loaded")
except crushdem.SceneError as e:
    assert str(e) and str(e) in cli_err, (str(e), cli_err)
    assert "materials.grain.friction" in str(e), str(e)

# A dict is the TOML it mirrors.
d = tomllib.loads(scene_file.read_text())
d["stages"][0]["max_time_s"] = 0.01
sim = crushdem.Simulation(crushdem.Scene.from_dict(d, base_dir=root / "examples"))
sim.run()
assert abs(sim.time_s - 0.01) < 2 * sim.dt_s, sim.time_s
try:
    crushdem.Scene.from_dict({"format_version": 1, "seed": object()})
    raise AssertionError("an object loaded")
except crushdem.SceneError as e:
    assert "seed" in str(e), str(e)

# Stage by stage, a state saved between: the scene from it goes on as the one run.
two = scene_file.read_text().replace(
    '[[stages]]\nname = "deposit"\nmax_time_s = 1.5',
    '[[stages]]\nname = "fall"\nmax_time_s = 0.1\n\n[[stages]]\nname = "deposit"\nmax_time_s = 0.05',
)
whole = crushdem.Simulation(crushdem.Scene.from_toml(two))
whole.run_stage()
whole.save_state(scratch / "fall.state")
whole.run_stage()
rest = tomllib.loads(two)
for k in ["materials", "walls"]:
    rest.pop(k)
rest["particles"] = {"state": str(scratch / "fall.state")}
rest["stages"] = rest["stages"][1:]
rest = crushdem.Simulation(crushdem.Scene.from_dict(rest))
rest.run()
assert rest.step_count == whole.step_count
assert pl.from_arrow(rest.particles()).equals(pl.from_arrow(whole.particles()))
assert pl.from_arrow(rest.contacts()).equals(pl.from_arrow(whole.contacts()))

# Ctrl-C: KeyboardInterrupt at the next step, and a finished log that says so.
long = crushdem.Scene.from_file(str(scene_file), set=["stages.0.max_time_s=100.0", "stages.0.stop_when={}"])
cut = scratch / "interrupted"
sim = crushdem.Simulation(long, log_dir=cut)
# A real SIGINT from another process, as a terminal's Ctrl-C sends it (the run holds the GIL, so
# no Python thread of this process could raise it meanwhile).
subprocess.Popen(["sh", "-c", f"sleep 1; kill -INT {os.getpid()}"])
try:
    sim.run()
    raise AssertionError("the run was not interrupted")
except KeyboardInterrupt:
    pass
_, meta = log(cut)
end = meta["crushdem.run_end"]
assert end["status"] == "interrupted" and int(end["final_step"]) == sim.step_count > 0, end
print(f"bindings.py: {len(m_api)} messages as simulate's, {len(tables)} tables, interrupted at step {sim.step_count}")
