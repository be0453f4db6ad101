"""The whole classical.yaml and twosquared.yaml graphs on dense meshes: the example bull pair (6.2k vertices, one
connectivity, so vertex i <-> i is the truth) midpoint-subdivided to ~25k and ~99k vertices, each graph run by
`twosq run` in a fresh process per size. Printed per graph and size: each stage's seconds (metrics.json), the whole
run's wall seconds, the largest node peak memory, the match's error and coverage; then the exponent of t ∝ n^p fitted
(least squares on the logs) over the sizes from 20k up, and with --plot a log-log plot (gnuplot).

    /usr/bin/python3 bench/graph_scaling_bench.py [--graphs classical,twosquared] [--levels 0,1,2]
        [--twosq build/bin/twosq] [--plot FILE.png]

The error is the mean distance between a match's target vertex and the true one (the source vertex's own id), over
the matches the graph keeps, in units of √area of the target (the closed-loop check leaves some vertices out: the
coverage is the share kept).
"""
import argparse
import json
import math
import os
import pathlib
import shutil
import subprocess
import sys
import tempfile
import time

import numpy as np

ROOT = pathlib.Path(__file__).resolve().parent.parent
GRAPHS = ["classical", "twosquared"]
# The stage columns: every node of a graph falls in one (exporters and metrics together).
COLUMNS = [("descriptors", ("descriptor",)), ("matcher", ("matcher",)), ("deformer", ("deformer",)),
           ("exporters", ("exporter", "metric"))]


def read_off(path):
    lines = [l for l in path.read_text().split("\n") if l.strip() and not l.startswith("#")]
    nv, nf = (int(x) for x in lines[1].split()[:2])
    V = np.array([[float(x) for x in l.split()[:3]] for l in lines[2:2 + nv]])
    F = np.array([[int(x) for x in l.split()[1:4]] for l in lines[2 + nv:2 + nv + nf]], dtype=np.int64)
    return V, F


def write_off(path, V, F):
    with open(path, "w") as f:
        f.write(f"OFF\n{len(V)} {len(F)} 0\n")
        np.savetxt(f, V, fmt="%.9g")
        np.savetxt(f, np.c_[np.full(len(F), 3), F], fmt="%d")


def subdivide(V, F):
    """1-to-4 midpoint subdivision: every vertex keeps its id; edge (a, b)'s midpoint gets an id from the sorted edge
    list, so two meshes of one connectivity stay in correspondence vertex for vertex."""
    e = np.sort(np.concatenate([F[:, [0, 1]], F[:, [1, 2]], F[:, [2, 0]]]), axis=1)
    uniq, inv = np.unique(e, axis=0, return_inverse=True)
    mid = len(V) + inv.reshape(3, -1).T
    V2 = np.vstack([V, 0.5 * (V[uniq[:, 0]] + V[uniq[:, 1]])])
    a, b, c = F.T
    ab, bc, ca = mid.T
    return V2, np.vstack([np.c_[a, ab, ca], np.c_[ab, b, bc], np.c_[ca, bc, c], np.c_[ab, bc, ca]])


def area(V, F):
    return 0.5 * np.linalg.norm(np.cross(V[F[:, 1]] - V[F[:, 0]], V[F[:, 2]] - V[F[:, 0]]), axis=1).sum()


def write_atomically(path, text):
    """Written beside the target under a temporary name, then renamed over it: a killed run leaves the old file."""
    tmp = path.with_name(f".{path.name}.tmp-{os.getpid()}")
    tmp.write_text(text)
    os.replace(tmp, path)


def fitted_exponent(points):
    x = np.log([p[0] for p in points])
    y = np.log([p[1] for p in points])
    return float(np.polyfit(x, y, 1)[0])


def run_graph(twosq, graph, source, target, out):
    cmd = [str(twosq), "run", str(ROOT / "configs" / "graphs" / f"{graph}.yaml"), "--out", str(out),
           "--set", f"nodes.source.params.path={source}", "--set", f"nodes.target.params.path={target}"]
    t0 = time.perf_counter()
    r = subprocess.run(cmd, capture_output=True, text=True)
    wall = time.perf_counter() - t0
    if r.returncode:
        last = r.stderr.strip().splitlines()[-1] if r.stderr.strip() else f"exit {r.returncode}"
        raise RuntimeError(last)
    return wall, json.loads((out / "metrics.json").read_text())["nodes"]


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--graphs", default=",".join(GRAPHS))
    ap.add_argument("--levels", default="0,1,2", help="midpoint subdivisions of the bull pair (0: as shipped)")
    ap.add_argument("--twosq", default=str(ROOT / "build" / "bin" / "twosq"))
    ap.add_argument("--plot", default="")
    args = ap.parse_args()
    graphs = args.graphs.split(",")
    for g in graphs:
        if g not in GRAPHS:
            sys.exit(f"graph_scaling_bench: unknown graph '{g}' (accepted: {', '.join(GRAPHS)})")
    levels = [int(x) for x in args.levels.split(",")]
    if any(l < 0 or l > 3 for l in levels):
        sys.exit("graph_scaling_bench: --levels are 0 to 3 (3: ~400k vertices)")
    if not pathlib.Path(args.twosq).is_file():
        sys.exit(f"graph_scaling_bench: {args.twosq} is not a file (build first, or pass --twosq)")

    work = pathlib.Path(tempfile.mkdtemp(prefix="twosq-graph-scaling-"))
    rows = []
    try:
        V0, F0 = read_off(ROOT / "examples" / "data" / "bull_s0.off")
        V1, F1 = read_off(ROOT / "examples" / "data" / "bull_s1.off")
        meshes = {}
        for level in range(max(levels) + 1):
            if level:
                V0, F0 = subdivide(V0, F0)
                V1, F1 = subdivide(V1, F1)
            if level in levels:
                s, t = work / f"bull_s0_{level}.off", work / f"bull_s1_{level}.off"
                write_off(s, V0, F0)
                write_off(t, V1, F1)
                meshes[level] = (s, t, V1.copy(), math.sqrt(area(V1, F1)))
        for graph in graphs:
            for level in levels:
                s, t, target_vertices, scale = meshes[level]
                out = work / f"run_{graph}_{level}"
                try:
                    wall, nodes = run_graph(args.twosq, graph, s, t, out)
                except RuntimeError as e:
                    print(f"  {graph} level {level}: failed: {e}", flush=True)
                    continue
                stage = {name: sum(n["wall_seconds"] for n in nodes.values() if n["stage"] in kinds)
                         for name, kinds in COLUMNS}
                peak = max(n["peak_rss_mb"] for n in nodes.values())
                m = np.loadtxt(out / "match" / "correspondences.csv", delimiter=",", skiprows=1, ndmin=2)
                src, dst = m[:, 0].astype(np.int64), m[:, 1].astype(np.int64)
                error = float(np.linalg.norm(target_vertices[dst] - target_vertices[src], axis=1).mean() / scale)
                rows.append({"graph": graph, "vertices": len(target_vertices), **stage, "whole": wall, "peak": peak,
                             "error": error, "coverage": len(src) / len(target_vertices)})
                r = rows[-1]
                print(f"  {graph:11s} {r['vertices']:7d} vertices: whole {wall:7.2f} s, peak {peak:6.0f} MiB, "
                      f"error {error:.5f}", flush=True)
                shutil.rmtree(out, ignore_errors=True)
    finally:
        shutil.rmtree(work, ignore_errors=True)

    names = [c[0] for c in COLUMNS]
    print("\n  " + f"{'graph':11s} {'vertices':>8s} " + " ".join(f"{n[:11] + ' s':>13s}" for n in names) +
          f" {'whole s':>8s} {'peak MiB':>9s} {'error':>8s} {'coverage':>8s}")
    for r in rows:
        print("  " + f"{r['graph']:11s} {r['vertices']:8d} " + " ".join(f"{r[n]:13.2f}" for n in names) +
              f" {r['whole']:8.2f} {r['peak']:9.0f} {r['error']:8.5f} {r['coverage']:8.3f}")
    print("  (stage seconds: the nodes' own times from metrics.json; whole: the `twosq run` process, start-up and\n"
          "   mesh files included; peak: the largest node peak resident memory)")
    for graph in graphs:
        mine = [r for r in rows if r["graph"] == graph and r["vertices"] >= 20000]
        if len(mine) >= 2:
            fits = ", ".join(f"{n} n^{fitted_exponent([(r['vertices'], max(r[n], 1e-3)) for r in mine]):.2f}"
                             for n in names)
            print(f"  {graph}: time ∝ n^{fitted_exponent([(r['vertices'], r['whole']) for r in mine]):.2f} (whole); "
                  f"{fits}; fitted over the {len(mine)} sizes from 20k up")
    if args.plot and rows:
        plot = pathlib.Path(args.plot)
        data, script = plot.with_suffix(".dat"), plot.with_suffix(".gp")
        text = "# graph vertices " + " ".join(names) + " whole peak_mib error\n"
        for graph in graphs:
            text += f"\n\n# {graph}\n"
            for r in rows:
                if r["graph"] == graph:
                    text += f"{graph} {r['vertices']} " + " ".join(f"{r[n]:.4f}" for n in names) + \
                            f" {r['whole']:.4f} {r['peak']:.1f} {r['error']:.6f}\n"
        write_atomically(data, text)
        series = []
        for i, graph in enumerate(graphs):
            series.append(f"'{data}' index {i} using 2:7 with linespoints lw 2 title '{graph} whole'")
            for j, n in enumerate(names):
                series.append(f"'{data}' index {i} using 2:{3 + j} with linespoints dt 2 title '{graph} {n}'")
        write_atomically(script, "set terminal pngcairo size 900,600 noenhanced\n"
                          f"set output '{plot}'\nset logscale xy\nset grid\nset key outside right\n"
                          "set xlabel 'vertices per mesh'\nset ylabel 'seconds'\n"
                          "set title 'classical.yaml and twosquared.yaml on the bull pair, subdivided'\n"
                          "plot " + ", ".join(series) + "\n")
        status = subprocess.run(["gnuplot", str(script)]).returncode
        print(f"  plot: {plot} ({'gnuplot' if status == 0 else 'gnuplot failed'}; data {data})")


if __name__ == "__main__":
    main()
