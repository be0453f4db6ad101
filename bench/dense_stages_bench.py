"""The stages after the matcher on dense meshes: the example bull pair (6.2k vertices, one connectivity, so the
identity is the truth) midpoint-subdivided to ~25k and ~99k vertices; each stage in a fresh process: wall seconds,
peak resident memory, output size.

    PYTHONPATH=build/python /usr/bin/python3 bench/dense_stages_bench.py [STAGES]   (default: every stage below)
"""
import json
import pathlib
import resource
import shutil
import subprocess
import sys
import tempfile
import time

import numpy as np

STAGES = ["shot", "ceres_arap", "velocity_mlp", "gltf", "ply_sequence", "preview"]

if len(sys.argv) > 1 and sys.argv[1] == "--one":
    import twosquared as tsq
    level, stage, out = int(sys.argv[2]), sys.argv[3], pathlib.Path(sys.argv[4])
    data = pathlib.Path(sys.argv[5])
    V0, F0, _ = tsq.read_mesh(data / "bull_s0.off")
    V1, F1, _ = tsq.read_mesh(data / "bull_s1.off")
    def subdivide(V, F):
        e = np.sort(np.concatenate([F[:, [0, 1]], F[:, [1, 2]], F[:, [2, 0]]]), axis=1)
        uniq, inv = np.unique(e, axis=0, return_inverse=True)
        mid = len(V) + inv.reshape(3, -1).T
        V2 = np.vstack([V, 0.5 * (V[uniq[:, 0]] + V[uniq[:, 1]])])
        a, b, c = F.T; ab, bc, ca = mid.T
        return V2, np.vstack([np.c_[a, ab, ca], np.c_[ab, b, bc], np.c_[ca, bc, c], np.c_[ab, bc, ca]])
    F0 = F0.astype(np.int64); F1 = F1.astype(np.int64)
    for _ in range(level):
        V0, F0 = subdivide(V0, F0); V1, F1 = subdivide(V1, F1)
    ident = np.arange(len(V0))
    t0 = time.perf_counter()
    size = 0
    if stage == "shot":
        tsq.describe(V0, F0, "shot", progress=False)
    elif stage in ("ceres_arap", "velocity_mlp", "linear_interpolation"):
        d = tsq.deform(V0, F0, V1, F1, ident, plugin=stage, progress=False, out=out)
        d.frames(10)
    else:
        d = tsq.deform(V0, F0, V1, F1, ident, plugin="linear_interpolation", progress=False)
        t0 = time.perf_counter()
        params = {"gltf": {"frames": 30}, "ply_sequence": {"frames": 10}, "preview": {"frames": 6}}[stage]
        files = tsq.export(d, out, stage, progress=False, **params)
        size = sum(f.stat().st_size for f in files)
    seconds = time.perf_counter() - t0
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    print(json.dumps({"vertices": len(V0), "seconds": seconds, "peak_mib": peak, "bytes": size}))
    sys.exit(0)

data = pathlib.Path(__file__).resolve().parent.parent / "examples" / "data"
stages = sys.argv[1].split(",") if len(sys.argv) > 1 else STAGES
for s in stages:
    if s not in STAGES:
        sys.exit(f"dense_stages_bench: unknown stage '{s}' (accepted: {', '.join(STAGES)})")
for level in (0, 1, 2):
    for stage in stages:
        out = pathlib.Path(tempfile.mkdtemp(prefix="twosq-dense-"))
        r = subprocess.run([sys.executable, __file__, "--one", str(level), stage, str(out), str(data)],
                           capture_output=True, text=True)
        shutil.rmtree(out, ignore_errors=True)
        if r.returncode:
            last = r.stderr.strip().splitlines()[-1] if r.stderr.strip() else f"exit {r.returncode}"
            print(f"level {level} {stage}: failed: {last}", flush=True)
            continue
        d = json.loads(r.stdout.strip().splitlines()[-1])
        print(f"{d['vertices']:7d} vertices  {stage:14s} {d['seconds']:8.2f} s  peak {d['peak_mib']:7.0f} MiB"
              + (f"  output {d['bytes'] / 1e6:.1f} MB" if d["bytes"] else ""), flush=True)
