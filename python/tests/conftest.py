"""Shared fixtures of the twosquared tests: small meshes with known answers and the twosq CLI of the same build."""
import os
import pathlib
import subprocess

import numpy as np
import pytest

import twosquared as tsq

SOURCE = pathlib.Path(os.environ.get("TWOSQ_SOURCE_DIR", pathlib.Path(__file__).resolve().parents[2]))
EXAMPLES = SOURCE / "examples" / "data"


def icosphere(subdivisions: int = 2):
    """A unit icosphere (12 · 4^k vertices before merging, every vertex on the sphere)."""
    t = (1 + 5 ** 0.5) / 2
    V = [(-1, t, 0), (1, t, 0), (-1, -t, 0), (1, -t, 0), (0, -1, t), (0, 1, t), (0, -1, -t), (0, 1, -t),
         (t, 0, -1), (t, 0, 1), (-t, 0, -1), (-t, 0, 1)]
    F = [(0, 11, 5), (0, 5, 1), (0, 1, 7), (0, 7, 10), (0, 10, 11), (1, 5, 9), (5, 11, 4), (11, 10, 2), (10, 7, 6),
         (7, 1, 8), (3, 9, 4), (3, 4, 2), (3, 2, 6), (3, 6, 8), (3, 8, 9), (4, 9, 5), (2, 4, 11), (6, 2, 10),
         (8, 6, 7), (9, 8, 1)]
    V = [np.array(v, dtype=float) / np.linalg.norm(v) for v in V]
    for _ in range(subdivisions):
        mid = {}
        out = []

        def midpoint(a, b):
            key = (min(a, b), max(a, b))
            if key not in mid:
                m = V[a] + V[b]
                V.append(m / np.linalg.norm(m))
                mid[key] = len(V) - 1
            return mid[key]

        for a, b, c in F:
            ab, bc, ca = midpoint(a, b), midpoint(b, c), midpoint(c, a)
            out += [(a, ab, ca), (b, bc, ab), (c, ca, bc), (ab, bc, ca)]
        F = out
    return np.array(V), np.array(F, dtype=np.int64)


@pytest.fixture(scope="session")
def sphere():
    return icosphere(2)


@pytest.fixture(scope="session")
def bull():
    V0, F0, _ = tsq.read_mesh(EXAMPLES / "bull_s0.off")
    V1, F1, _ = tsq.read_mesh(EXAMPLES / "bull_s1.off")
    return V0, F0, V1, F1


def twosq(*args: str, check: bool = True) -> subprocess.CompletedProcess:
    """The twosq CLI of this build."""
    return subprocess.run([tsq._core.twosq_executable(), *args], capture_output=True, text=True, check=check)
