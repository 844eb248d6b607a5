"""Type stubs of crushdem's Python API (the native module `crushdem._native`)."""
from os import PathLike
from typing import Any, Dict, List, Mapping, Optional, Sequence, Union

import pyarrow

_Path = Union[str, PathLike]

__version__: str

class SceneError(ValueError):
    """A scene that does not load: the message names the key, the value and what was expected."""

class RunError(RuntimeError):
    """A run that stopped on an error; its log is finalised up to there."""

class Scene:
    """A validated scene, ready to run once (a Simulation takes it)."""
    @staticmethod
    def from_file(path: _Path, set: Sequence[str] = ...) -> "Scene":
        """Reads a scene file; `set` holds `key.path=value` overrides, as `simulate --set` takes."""
    @staticmethod
    def from_toml(text: str, base_dir: Optional[_Path] = ..., set: Sequence[str] = ..., name: str = ...) -> "Scene":
        """Parses scene text; relative paths in it start in `base_dir`."""
    @staticmethod
    def from_dict(scene: Mapping[str, Any], base_dir: Optional[_Path] = ..., set: Sequence[str] = ...) -> "Scene":
        """A scene from a dict shaped like the TOML file."""
    @property
    def name(self) -> str: ...
    @property
    def stages(self) -> List[str]: ...
    @property
    def toml(self) -> str:
        """The effective scene text (after the overrides), as the log stores it."""

class Simulation:
    """A scene being run: its world, stages, log and where it is."""
    def __init__(self, scene: Scene, log_dir: Optional[_Path] = ..., force: bool = ..., progress: bool = ...) -> None:
        """Takes `scene`; with `log_dir` the run is logged there as `simulate -o log_dir` logs it."""
    def run_stage(self) -> Dict[str, Any]:
        """Runs the next stage to its end; returns {"stage", "reason", "steps", "time_s"}."""
    def run(self) -> List[Dict[str, Any]]:
        """Runs every stage left, then finishes the log."""
    def step(self, n: int = ...) -> None:
        """Advances `n` steps outside any stage (unlogged Simulations only)."""
    def finish(self) -> None:
        """Ends the run and closes the log (idempotent)."""
    def save_state(self, path: _Path) -> None:
        """Saves the whole physical state for `particles.state`."""
    def save_specimen(self, path: _Path) -> None:
        """Saves the specimen a preparation made, checked against its specification, as `simulate` saves specimen.parquet."""
    def particles(self) -> pyarrow.RecordBatch:
        """Every particle now, with the `/frame/particles` columns."""
    def contacts(self) -> pyarrow.RecordBatch:
        """Every active contact now, with the `/frame/contacts` columns."""
    def walls(self) -> pyarrow.RecordBatch:
        """Every wall group now, with the `/frame/walls` columns."""
    def macro_state(self) -> Dict[str, Any]:
        """The `/series/macro` row for now."""
    @property
    def time_s(self) -> float: ...
    @property
    def step_count(self) -> int: ...
    @property
    def dt_s(self) -> float: ...
    @property
    def stages(self) -> List[str]: ...
    @property
    def stages_done(self) -> int: ...
    @property
    def run_id(self) -> str: ...
    @property
    def log_dir(self) -> Optional[PathLike]: ...
    def __enter__(self) -> "Simulation": ...
    def __exit__(self, *exc: Any) -> bool: ...

def analyze(run: _Path, out_dir: Optional[_Path] = ...) -> Dict[str, PathLike]:
    """Replays a log into the Parquet tables and analysis products, as `analyze RUN` does."""
