"""crushdem from Python: load a scene, run it stage by stage, read its state as Arrow, save a
state another scene starts from, and log the run exactly as ``simulate`` does.

    import crushdem, polars as pl
    scene = crushdem.Scene.from_file("examples/deposition.toml", set=["stages.0.max_time_s=0.2"])
    with crushdem.Simulation(scene, log_dir="runs/deposition_py", force=True) as sim:
        sim.run_stage()
        discs = pl.from_arrow(sim.particles())
    crushdem.analyze("runs/deposition_py")

See ``docs/python.md`` for the whole API and how YADE, PFC2D and LAMMPS idioms map onto it.
"""
from ._native import RunError, Scene, SceneError, Simulation, __version__, analyze

__all__ = ["Scene", "Simulation", "analyze", "SceneError", "RunError", "__version__"]
