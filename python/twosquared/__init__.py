"""twosquared: two shapes in, a continuous deformation between them out — the stages of the twosq CLI on numpy arrays.

    import twosquared as tsq
    V0, F0, _ = tsq.read_mesh("cat0.off")
    V1, F1, _ = tsq.read_mesh("cat1.off")
    matches = tsq.match(V0, F0, V1, F1, tsq.describe(V0, F0), tsq.describe(V1, F1))
    motion = tsq.deform(V0, F0, V1, F1, matches)          # ceres_arap
    frames = motion.frames(10)                             # (10, n, 3)

Every plugin the CLI finds is here too (the plugin directory of this installation, then TWOSQ_PLUGIN_PATH):
`plugins()` lists them with their parameters, and each call's help names the parameters of the plugins it runs.
Arrays: vertices (n, 3) and features (n, d) as float32 or float64, faces (m, 3) as int32 or int64, any memory order;
a wrong shape, dtype, a NaN or a face index out of range raises ValueError naming the argument. Errors of the stages
are ConfigError / InputError (ValueError) and RunError / PluginError (RuntimeError) with the CLI's text. Long calls
release the GIL; Ctrl-C stops a stage at its next progress report (a training step, a frame) and raises
KeyboardInterrupt. Progress goes to `progress=` (a callable (task, done, total, status), or False for none), by
default to a tqdm bar when tqdm is installed; the stages' log lines to the logger "twosquared" (INFO).
"""

from __future__ import annotations

import csv
import dataclasses
import json
import logging
import os
import pathlib
import subprocess
import tempfile
from typing import Any, Callable, Dict, List, Mapping, Optional, Sequence, Tuple, Union

import numpy as np

from . import _core
from ._core import ConfigError, Deformation, Error, InputError, Matches, PluginError, RunError

__version__: str = _core.__version__

__all__ = [
    "ConfigError", "Deformation", "Error", "Evaluation", "Grid", "InputError", "Matches", "PluginError", "Run",
    "RunError", "deform", "describe", "export", "grid", "match", "metric", "plugins", "read_mesh", "run", "set_threads",
    "threads", "write_mesh",
]

Progress = Union[None, bool, Callable[[str, int, int, str], Any]]
#: Where the stages' log lines go (INFO), e.g. "functional_map: 4939 of 4999 source vertices matched (…)".
logger = logging.getLogger("twosquared")
PathLike = Union[str, "os.PathLike[str]"]


# ---- Plugins --------------------------------------------------------------------------------------------------

def plugins(kind: Optional[str] = None) -> List[Dict[str, Any]]:
    """Every stage type on the plugin search path (of one `kind`: generator, descriptor, matcher, deformer, exporter,
    metric), as `twosq plugins --json` prints them: name, kind, doc, plugin, version, library and params (name,
    type, doc, required, default, constraint, choices, renamed_from)."""
    types = [json.loads(t) for t in _core.plugins()]
    kinds = ("generator", "descriptor", "matcher", "deformer", "exporter", "metric")
    if kind is not None and kind not in kinds:
        raise ValueError(f"kind: '{kind}' is not a stage kind (accepted: {', '.join(kinds)})")
    return [t for t in types if kind is None or t["kind"] == kind]


def set_threads(n: int) -> None:
    """The worker threads of each stage called from Python (0, the default: all cores, as a graph's run.threads: 0;
    at most 4 × the cores). Graphs run with their own run.threads."""
    _core.set_threads(n)


def threads() -> int:
    """The worker threads a stage called from Python gets (set_threads)."""
    return _core.threads()


def _params(params: Optional[Mapping[str, Any]], kwargs: Dict[str, Any]) -> Dict[str, Any]:
    merged = dict(params or {})
    for key, value in kwargs.items():
        if key in merged:
            raise TypeError(f"parameter '{key}' given both in params= and as a keyword")
        merged[key] = value
    return merged


class _TqdmBar:
    """A tqdm bar per task; a task that starts again (done goes back) gets a new bar."""

    def __init__(self, tqdm: Any) -> None:
        self._tqdm = tqdm
        self._bar: Any = None
        self._task = ""

    def __call__(self, task: str, done: int, total: int, status: str) -> None:
        if self._bar is None or task != self._task or done < self._bar.n:
            self.close()
            self._bar = self._tqdm(total=total, desc=task, leave=False)
            self._task = task
        self._bar.total = total
        self._bar.update(done - self._bar.n)
        if status:
            self._bar.set_postfix_str(status, refresh=False)

    def close(self) -> None:
        if self._bar is not None:
            self._bar.close()
            self._bar = None


def _progress(progress: Progress) -> Tuple[Optional[Callable[..., Any]], Callable[[], None]]:
    """The callback for the C++ side and what closes it afterwards."""
    if progress is False:
        return None, lambda: None
    if progress is None or progress is True:
        try:
            from tqdm.auto import tqdm
        except ImportError:
            return None, lambda: None
        bar = _TqdmBar(tqdm)
        return bar, bar.close
    if not callable(progress):
        raise ValueError(f"progress: expected a callable (task, done, total, status), True, False or None, "
                         f"got {type(progress).__name__}")
    return progress, lambda: None


def _call(function: Callable[..., Any], progress: Progress, *args: Any) -> Any:
    callback, close = _progress(progress)
    try:
        return function(*args, callback)
    finally:
        close()


def _logged(lines: Sequence[str]) -> None:
    for line in lines:
        logger.info(line)


# ---- Stages ---------------------------------------------------------------------------------------------------

def describe(V: Any, F: Any, plugin: str = "shot", *, params: Optional[Mapping[str, Any]] = None, seed: int = 0,
             progress: Progress = None, **kwargs: Any) -> np.ndarray:
    """Per-vertex features of the mesh (V, F): an (n, d) float32 array."""
    features, lines = _call(_core.describe, progress, V, F, plugin, _params(params, kwargs), seed)
    _logged(lines)
    return features


def match(V0: Any, F0: Any, V1: Any, F1: Any, features0: Any = None, features1: Any = None,
          plugin: str = "functional_map", *, params: Optional[Mapping[str, Any]] = None, seed: int = 0,
          progress: Progress = None, **kwargs: Any) -> Matches:
    """Matches from mesh 0 to mesh 1: `.target` (n0,) int64, the matched vertex of mesh 1 or -1 for none,
    `.confidence` (n0,) float32; `.pairs` and `.pair_confidence` as the matcher returned them. Matchers that need
    features (functional_map, nearest_neighbour) take one (n, d) array per mesh (describe())."""
    matches = _call(_core.match, progress, V0, F0, V1, F1, features0, features1, plugin, _params(params, kwargs), seed)
    _logged(matches.log)
    return matches


def _matches(matches: Any, n1: int) -> Matches:
    if isinstance(matches, Matches):
        return matches
    return Matches(matches, None, n1)


def deform(V0: Any, F0: Any, V1: Any, F1: Any, matches: Any, plugin: str = "ceres_arap", *,
           params: Optional[Mapping[str, Any]] = None, seed: int = 0, progress: Progress = None,
           out: Optional[PathLike] = None, **kwargs: Any) -> Deformation:
    """A continuous deformation of mesh 0 onto mesh 1 driven by `matches` (a Matches, or an (n0,) int array of
    target vertices with -1 for none): `.at(t)` -> (n0, 3), `.frames(k)` -> (k, n0, 3), `.positions(points, t)` for
    any points given on mesh 0. `out`: a folder for what the deformer keeps (velocity_mlp's field.pt)."""
    n1 = int(np.shape(V1)[0]) if np.ndim(V1) == 2 else -1
    deformation = _call(_core.deform, progress, V0, F0, V1, F1, _matches(matches, n1), plugin, _params(params, kwargs),
                        seed, _out_dir(out))
    _logged(deformation.log)
    return deformation


def _out_dir(out: Optional[PathLike]) -> str:
    return "" if out is None else os.fspath(out)


@dataclasses.dataclass
class Evaluation:
    """A metric's figures: `summary` (name -> value), and series over the frames at `times` in `per_frame`."""

    summary: Dict[str, float]
    times: np.ndarray
    per_frame: Dict[str, np.ndarray]

    def __getitem__(self, name: str) -> float:
        return self.summary[name]


def metric(plugin: str, *, deformation: Optional[Deformation] = None, V0: Any = None, F0: Any = None,
           V1: Any = None, F1: Any = None, matches: Any = None, params: Optional[Mapping[str, Any]] = None,
           seed: int = 0, progress: Progress = None, **kwargs: Any) -> Evaluation:
    """Evaluates a metric (vertex_error, chamfer, hausdorff, area_deviation, correspondence_error, …) on what it
    needs: a deformation (which also brings its meshes and matches), or the meshes and matches themselves."""
    m = None
    if matches is not None:
        m = _matches(matches, int(np.shape(V1)[0]) if V1 is not None else -1)
    summary, times, per_frame, lines = _call(_core.metric, progress, plugin, _params(params, kwargs), deformation, V0,
                                             F0, V1, F1, m, seed)
    _logged(lines)
    return Evaluation(dict(summary), times, dict(per_frame))


def export(deformation: Deformation, out: PathLike, plugin: str = "gltf", *, V: Any = None, F: Any = None,
           params: Optional[Mapping[str, Any]] = None, seed: int = 0, progress: Progress = None,
           **kwargs: Any) -> List[pathlib.Path]:
    """Writes the deformation's frames with an exporter (gltf: animation.glb; ply_sequence, obj_sequence, preview)
    into the folder `out`; moves (V, F) instead of the deformation's source mesh when given. Returns the files."""
    files, lines = _call(_core.export, progress, deformation, os.fspath(out), plugin, _params(params, kwargs), V, F,
                         seed)
    _logged(lines)
    return [pathlib.Path(f) for f in files]


def read_mesh(path: PathLike) -> Tuple[np.ndarray, np.ndarray, Dict[str, Any]]:
    """Reads OFF, OBJ, PLY, STL (polygons fan-triangulated): V (n, 3) float64, F (m, 3) int32 and the extras the
    file has (normals, uvs, colours, texture (h, w, c) uint8, name)."""
    return _core.read_mesh(os.fspath(path))


def write_mesh(path: PathLike, V: Any, F: Any, *, normals: Any = None, uvs: Any = None, colours: Any = None,
               binary: bool = True) -> None:
    """Writes PLY or OBJ (by extension) atomically; PLY binary unless binary=False."""
    _core.write_mesh(os.fspath(path), V, F, normals, uvs, colours, binary)


# ---- Runs and grids -------------------------------------------------------------------------------------------

class Run:
    """A run directory: `.outputs[node]` as arrays (a generator's (V, F, extras), a descriptor's features, a matcher's
    Matches, a sequence exporter's frames (k, n, 3), a metric's Evaluation; other exporters' files), `.files[node]`,
    `.metrics` (metrics.json), `.nodes` (id -> kind, plugin, inputs)."""

    def __init__(self, directory: PathLike, report: Optional[Dict[str, Any]] = None) -> None:
        self.dir = pathlib.Path(directory)
        self.nodes: Dict[str, Dict[str, Any]] = _core.graph_nodes(os.fspath(self.dir / "config.yaml"))
        self.report = report
        self.outputs = _Outputs(self)

    def __repr__(self) -> str:
        return f"twosquared.Run('{self.dir}', nodes={list(self.nodes)})"

    @property
    def metrics(self) -> Dict[str, Any]:
        with open(self.dir / "metrics.json", encoding="utf-8") as f:
            return json.load(f)

    @property
    def files(self) -> Dict[str, List[pathlib.Path]]:
        return {node: self._files(node) for node in self.nodes if (self.dir / node).is_dir()}

    def _files(self, node: str) -> List[pathlib.Path]:
        """The files a node wrote into its folder (its hidden completion marker left out)."""
        folder = self.dir / node
        if not folder.is_dir():
            return []
        return sorted(p for p in folder.iterdir() if p.is_file() and not p.name.startswith("."))

    @property
    def wall_seconds(self) -> Optional[float]:
        return None if self.report is None else self.report["wall_seconds"]


class _Outputs(Mapping[str, Any]):
    def __init__(self, run: Run) -> None:
        self._run = run
        self._sizes: Dict[str, int] = {}

    def __iter__(self):  # type: ignore[override]
        return iter(n for n, d in self._run.nodes.items() if d["kind"] != "deformer")

    def __len__(self) -> int:
        return sum(1 for _ in self)

    def _size(self, node: str) -> int:
        if node not in self._sizes:
            self._sizes[node] = int(read_mesh(self._run.dir / node / "mesh.ply")[0].shape[0])
        return self._sizes[node]

    def __getitem__(self, node: str) -> Any:
        if node not in self._run.nodes:
            raise KeyError(f"no node '{node}' in {self._run.dir} (nodes: {', '.join(self._run.nodes)})")
        d = self._run.nodes[node]
        folder = self._run.dir / node
        kind = d["kind"]
        if kind == "generator":
            return read_mesh(folder / "mesh.ply")
        if kind == "descriptor":
            return np.load(folder / "features.npy")
        if kind == "matcher":
            source, target = d["inputs"].get("source"), d["inputs"].get("target")
            return _core.read_correspondences(os.fspath(folder / "correspondences.csv"), self._size(source),
                                              self._size(target))
        if kind == "metric":
            with open(folder / "evaluation.json", encoding="utf-8") as f:
                e = json.load(f)
            return Evaluation(e.get("summary", {}), np.asarray(e.get("times", []), dtype=np.float64),
                              {k: np.asarray(v, dtype=np.float64) for k, v in e.get("per_frame", {}).items()})
        if kind == "deformer":
            raise KeyError(f"node '{node}' is a deformer: a run keeps no file of it (its frames are an exporter's "
                           f"output; twosquared.deform gives the deformation itself)")
        files = self._run._files(node)
        frames = [p for p in files if p.suffix in (".ply", ".obj") and p.stem.startswith("frame_")]
        if frames and len(frames) == len([p for p in files if p.suffix in (".ply", ".obj")]):
            return np.stack([read_mesh(p)[0] for p in frames])
        return files


def run(graph: Union[PathLike, Mapping[str, Any]], out: Optional[PathLike] = None,
        overrides: Union[None, Sequence[str], Mapping[str, Any]] = None, *, resume: bool = False,
        overwrite: bool = False, cache: Optional[PathLike] = None, progress: Progress = None) -> Run:
    """Runs a graph (a YAML file, or the same tree as a dict, whose relative paths are relative to the working
    directory) as `twosq run` does, into `out` (a new temporary folder when None). `overrides`: ["key.path=value", …] or {"key.path": value}. resume / overwrite: as the CLI's
    --resume / --overwrite; cache: a node cache folder."""
    if resume and overwrite:
        raise ValueError("resume and overwrite exclude each other")
    if out is None:
        out = tempfile.mkdtemp(prefix="twosq-run-")
    if isinstance(overrides, Mapping):
        overrides = [f"{k}={_yaml_value(v)}" for k, v in overrides.items()]
    existing = "resume" if resume else "overwrite" if overwrite else "refuse"
    graph_arg = dict(graph) if isinstance(graph, Mapping) else os.fspath(graph)
    report = _call(_core.run, progress, graph_arg, os.fspath(out), list(overrides or []), existing,
                   "" if cache is None else os.fspath(cache))
    return Run(out, report)


def _yaml_value(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(_yaml_value(v) for v in value) + "]"
    if isinstance(value, os.PathLike):
        return json.dumps(os.fspath(value))
    if isinstance(value, str):
        return json.dumps(value)
    return repr(value)


class Grid:
    """A grid directory: `.results` (the rows of results.csv: cell, case, the swept values, status, error, figures),
    `.runs` (run id "cell" or "cell/case" -> Run, for the runs that succeeded)."""

    def __init__(self, directory: PathLike) -> None:
        self.dir = pathlib.Path(directory)

    def __repr__(self) -> str:
        return f"twosquared.Grid('{self.dir}')"

    @property
    def results(self) -> List[Dict[str, str]]:
        with open(self.dir / "results.csv", encoding="utf-8", newline="") as f:
            return list(csv.DictReader(f))

    @property
    def runs(self) -> Dict[str, Run]:
        out = {}
        for row in self.results:
            run_id = row["cell"] + ("/" + row["case"] if row["case"] else "")
            folder = self.dir / "cells" / run_id
            if row["status"] == "ok" and (folder / "config.yaml").is_file():
                out[run_id] = Run(folder)
        return out


def grid(grid_file: PathLike, out: Optional[PathLike] = None, *, jobs: int = 1, backend: str = "local",
         cache: Optional[PathLike] = None, retry_failed: bool = False, overwrite: bool = False,
         echo: bool = False) -> Grid:
    """Runs a grid file as `twosq grid` does (each run a process of its own, `jobs` at a time, or a Slurm job array
    with backend='slurm'), into `out` (default: runs/<grid name>). A grid that cannot run raises ConfigError with the
    CLI's message; runs that fail are rows of .results. echo: the CLI's output on stdout as it goes."""
    command = [_core.twosq_executable(), "grid", os.fspath(grid_file), "--jobs", str(jobs), "--backend", backend]
    if out is not None:
        command += ["--out", os.fspath(out)]
    command += ["--cache", os.fspath(cache)] if cache is not None else ["--no-cache"]
    if retry_failed:
        command.append("--retry-failed")
    if overwrite:
        command.append("--overwrite")
    done = subprocess.run(command, stdout=None if echo else subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                          check=False)
    if done.returncode == 2:
        raise ConfigError(done.stderr.strip())
    if done.returncode not in (0, 1):
        raise RunError(f"twosq grid exited with {done.returncode}: {done.stderr.strip()}")
    where = out if out is not None else pathlib.Path("runs") / pathlib.Path(grid_file).stem
    return Grid(where)


def _document() -> None:
    """Appends the parameters of every plugin a call can run to its docstring (help(twosquared.match))."""
    try:
        types = plugins()
    except Exception as e:  # noqa: BLE001 - the module stays importable; the docstrings say why
        types, problem = [], str(e)
    else:
        problem = ""
    for function, kind in ((describe, "descriptor"), (match, "matcher"), (deform, "deformer"), (metric, "metric"),
                           (export, "exporter")):
        lines = [function.__doc__ or "", "", f"The {kind} plugins and their parameters (keywords, or params=):"]
        if problem:
            lines.append(f"  (the plugins could not be listed: {problem})")
        for t in (t for t in types if t["kind"] == kind):
            lines.append(f"\n  {t['name']} — {t['doc']} ({t['plugin']} {t['version']})")
            for p in t["params"]:
                default = "required" if p["required"] else f"default {p['default']}"
                constraint = f", {p['constraint']}" if p.get("constraint") else ""
                lines.append(f"    {p['name']} ({p['type']}, {default}{constraint}): {p['doc']}")
        function.__doc__ = "\n".join(lines)


_document()
