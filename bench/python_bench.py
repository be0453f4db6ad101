"""What the Python path adds to a match: the same 5k-vertex pair (FAUST tr_reg_000 -> tr_reg_001, shot + shot +
functional_map) through `twosq run` and through the twosquared module, alternated in one process, `--repeats` times.

Printed per repeat and as medians: the CLI's three node times (metrics.json) and its whole process; a fresh python3
process doing the same (import, read_mesh ×2, describe ×2 and match on the arrays): its stage calls, timed around
them after the two plugin libraries are loaded (the CLI loads them while it builds the graph, before the nodes' clocks
start), and the whole process; the ratios module / CLI of each. Each repeat is a fresh process on both sides (a
process that matched the pair once keeps its Laplace–Beltrami bases cached).

    PYTHONPATH=build/python /usr/bin/python3 bench/python_bench.py [--data DIR] [--repeats N]
"""
import argparse
import json
import os
import pathlib
import statistics
import subprocess
import sys
import tempfile
import time

import numpy as np

import twosquared as tsq

parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
parser.add_argument("--data", default=os.environ.get("TWOSQ_DATA", ""), help="the evaluation data ($TWOSQ_DATA)")
parser.add_argument("--repeats", type=int, default=3)
parser.add_argument("--source", default="FAUST_r5k_subjects0-4/tr_reg_000.off")
parser.add_argument("--target", default="FAUST_r5k_subjects0-4/tr_reg_001.off")
args = parser.parse_args()
if not args.data:
    sys.exit("python_bench: set TWOSQ_DATA or pass --data DIR")
if not 1 <= args.repeats <= 100:
    sys.exit(f"python_bench: --repeats {args.repeats} is outside [1, 100]")
source, target = pathlib.Path(args.data) / args.source, pathlib.Path(args.data) / args.target

graph = {
    "run": {"seed": 0, "threads": 0},
    "nodes": {
        "source": {"stage": "generator", "plugin": "mesh_file", "params": {"path": str(source)}},
        "target": {"stage": "generator", "plugin": "mesh_file", "params": {"path": str(target)}},
        "f0": {"stage": "descriptor", "plugin": "shot", "inputs": {"mesh": "source"}},
        "f1": {"stage": "descriptor", "plugin": "shot", "inputs": {"mesh": "target"}},
        "match": {"stage": "matcher", "plugin": "functional_map",
                  "inputs": {"source": "source", "target": "target", "source_features": "f0", "target_features": "f1"}},
    },
}
script = f"""
import time
t0 = time.perf_counter()
import twosquared as tsq
V0, F0, _ = tsq.read_mesh({str(source)!r}); V1, F1, _ = tsq.read_mesh({str(target)!r})
tsq._core.load_types(["shot", "functional_map"])  # the plugin libraries, loaded before the CLI's node clocks start too
t1 = time.perf_counter()
f0 = tsq.describe(V0, F0, progress=False)
f1 = tsq.describe(V1, F1, progress=False)
m = tsq.match(V0, F0, V1, F1, f0, f1, progress=False)
t2 = time.perf_counter()
m.target.tofile({{out!r}})
print(t2 - t1, t2 - t0)
"""

work = pathlib.Path(tempfile.mkdtemp(prefix="twosq-python-bench-"))
graph_file = work / "graph.yaml"
graph_file.write_text(json.dumps(graph))
V0, F0, _ = tsq.read_mesh(source)
V1, F1, _ = tsq.read_mesh(target)
print(f"pair {args.source} ({len(V0)} vertices) -> {args.target} ({len(V1)} vertices), "
      f"{tsq.threads()} threads (all cores), {args.repeats} repeats")
rows = []
reference = None
for r in range(args.repeats):
    out = work / f"cli{r}"
    t0 = time.perf_counter()
    subprocess.run([tsq._core.twosq_executable(), "run", str(graph_file), "--out", str(out)], check=True,
                   stdout=subprocess.DEVNULL)
    cli_process = time.perf_counter() - t0
    nodes = json.loads((out / "metrics.json").read_text())["nodes"]
    cli_stages = sum(nodes[n]["wall_seconds"] for n in ("f0", "f1", "match"))

    t0 = time.perf_counter()
    done = subprocess.run([sys.executable, "-c", script.format(out=str(work / f"py{r}.bin"))], check=True,
                          capture_output=True, text=True)
    py_process = time.perf_counter() - t0
    py_stages, py_inside = (float(x) for x in done.stdout.split())
    target = np.fromfile(work / f"py{r}.bin", dtype=np.int64)

    cli_target = tsq.Run(out).outputs["match"].target
    same = bool((cli_target == target).all())
    reference = same if reference is None else reference and same
    rows.append((cli_stages, py_stages, cli_process, py_process))
    print(f"  repeat {r}: stages CLI {cli_stages:.3f} s, module {py_stages:.3f} s ({py_stages / cli_stages:.3f}); "
          f"process CLI {cli_process:.3f} s, python3 {py_process:.3f} s ({py_process / cli_process:.3f}); "
          f"same matches: {same}")

med = [statistics.median(c) for c in zip(*rows)]
print(f"median: stages CLI {med[0]:.3f} s, module {med[1]:.3f} s, ratio {med[1] / med[0]:.3f}; "
      f"process CLI {med[2]:.3f} s, python3 {med[3]:.3f} s, ratio {med[3] / med[2]:.3f}; "
      f"matches equal in every repeat: {reference}")
