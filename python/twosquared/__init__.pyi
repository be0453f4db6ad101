# Type stubs of the twosquared package (the API in __init__.py).
import logging
import os
import pathlib
from typing import Any, Callable, Dict, Iterator, List, Mapping, Optional, Sequence, Tuple, Union

import numpy as np
import numpy.typing as npt

from ._core import ConfigError as ConfigError
from ._core import Deformation as Deformation
from ._core import Error as Error
from ._core import InputError as InputError
from ._core import Matches as Matches
from ._core import PluginError as PluginError
from ._core import RunError as RunError

__version__: str
logger: logging.Logger

Progress = Union[None, bool, Callable[[str, int, int, str], Any]]
PathLike = Union[str, os.PathLike[str]]
Mesh = Tuple[npt.NDArray[np.float64], npt.NDArray[np.int32], Dict[str, Any]]

def set_threads(n: int) -> None: ...
def threads() -> int: ...
def plugins(kind: Optional[str] = None) -> List[Dict[str, Any]]: ...
def describe(V: npt.ArrayLike, F: npt.ArrayLike, plugin: str = "shot", *, params: Optional[Mapping[str, Any]] = None,
             seed: int = 0, progress: Progress = None, **kwargs: Any) -> npt.NDArray[np.float32]: ...
def match(V0: npt.ArrayLike, F0: npt.ArrayLike, V1: npt.ArrayLike, F1: npt.ArrayLike,
          features0: Optional[npt.ArrayLike] = None, features1: Optional[npt.ArrayLike] = None,
          plugin: str = "functional_map", *, params: Optional[Mapping[str, Any]] = None, seed: int = 0,
          progress: Progress = None, **kwargs: Any) -> Matches: ...
def deform(V0: npt.ArrayLike, F0: npt.ArrayLike, V1: npt.ArrayLike, F1: npt.ArrayLike,
           matches: Union[Matches, npt.ArrayLike], plugin: str = "ceres_arap", *,
           params: Optional[Mapping[str, Any]] = None, seed: int = 0, progress: Progress = None,
           out: Optional[PathLike] = None, **kwargs: Any) -> Deformation: ...

class Evaluation:
    summary: Dict[str, float]
    times: npt.NDArray[np.float64]
    per_frame: Dict[str, npt.NDArray[np.float64]]
    def __init__(self, summary: Dict[str, float], times: npt.NDArray[np.float64],
                 per_frame: Dict[str, npt.NDArray[np.float64]]) -> None: ...
    def __getitem__(self, name: str) -> float: ...

def metric(plugin: str, *, deformation: Optional[Deformation] = None, V0: Optional[npt.ArrayLike] = None,
           F0: Optional[npt.ArrayLike] = None, V1: Optional[npt.ArrayLike] = None, F1: Optional[npt.ArrayLike] = None,
           matches: Union[None, Matches, npt.ArrayLike] = None, params: Optional[Mapping[str, Any]] = None,
           seed: int = 0, progress: Progress = None, **kwargs: Any) -> Evaluation: ...
def export(deformation: Deformation, out: PathLike, plugin: str = "gltf", *, V: Optional[npt.ArrayLike] = None,
           F: Optional[npt.ArrayLike] = None, params: Optional[Mapping[str, Any]] = None, seed: int = 0,
           progress: Progress = None, **kwargs: Any) -> List[pathlib.Path]: ...
def read_mesh(path: PathLike) -> Mesh: ...
def write_mesh(path: PathLike, V: npt.ArrayLike, F: npt.ArrayLike, *, normals: Optional[npt.ArrayLike] = None,
               uvs: Optional[npt.ArrayLike] = None, colours: Optional[npt.ArrayLike] = None,
               binary: bool = True) -> None: ...

class Run:
    dir: pathlib.Path
    nodes: Dict[str, Dict[str, Any]]
    report: Optional[Dict[str, Any]]
    outputs: Mapping[str, Any]
    def __init__(self, directory: PathLike, report: Optional[Dict[str, Any]] = None) -> None: ...
    @property
    def metrics(self) -> Dict[str, Any]: ...
    @property
    def files(self) -> Dict[str, List[pathlib.Path]]: ...
    @property
    def wall_seconds(self) -> Optional[float]: ...

def run(graph: Union[PathLike, Mapping[str, Any]], out: Optional[PathLike] = None,
        overrides: Union[None, Sequence[str], Mapping[str, Any]] = None, *, resume: bool = False,
        overwrite: bool = False, cache: Optional[PathLike] = None, progress: Progress = None) -> Run: ...

class Grid:
    dir: pathlib.Path
    def __init__(self, directory: PathLike) -> None: ...
    @property
    def results(self) -> List[Dict[str, str]]: ...
    @property
    def runs(self) -> Dict[str, Run]: ...

def grid(grid_file: PathLike, out: Optional[PathLike] = None, *, jobs: int = 1, backend: str = "local",
         cache: Optional[PathLike] = None, retry_failed: bool = False, overwrite: bool = False,
         echo: bool = False) -> Grid: ...
