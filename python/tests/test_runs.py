"""Graphs and grids from Python against the CLI; interrupts, threads, progress and Open3D."""
import os
import pathlib
import signal
import subprocess
import sys
import threading
import time

import numpy as np
import pytest

import twosquared as tsq
from conftest import EXAMPLES, SOURCE, icosphere, twosq

GRAPH = {
    "run": {"seed": 3, "threads": 1},
    "nodes": {
        "source": {"stage": "generator", "plugin": "mesh_file", "params": {"path": str(EXAMPLES / "bull_s0.off")}},
        "target": {"stage": "generator", "plugin": "mesh_file", "params": {"path": str(EXAMPLES / "bull_s1.off")}},
        "f0": {"stage": "descriptor", "plugin": "shot", "inputs": {"mesh": "source"}},
        "f1": {"stage": "descriptor", "plugin": "shot", "inputs": {"mesh": "target"}},
        "match": {"stage": "matcher", "plugin": "functional_map",
                  "inputs": {"source": "source", "target": "target", "source_features": "f0", "target_features": "f1"}},
        "deform": {"stage": "deformer", "plugin": "linear_interpolation",
                   "inputs": {"source": "source", "target": "target", "correspondences": "match"}},
        "frames": {"stage": "exporter", "plugin": "ply_sequence", "inputs": {"deformation": "deform"},
                   "params": {"frames": 3}},
        "error": {"stage": "metric", "plugin": "correspondence_error",
                  "inputs": {"source": "source", "target": "target", "correspondences": "match"},
                  "params": {"source_truth": str(EXAMPLES / "bull.vts"), "target_truth": str(EXAMPLES / "bull.vts"),
                             "one_based": True}},
    },
}


@pytest.fixture(scope="module")
def graph_file(tmp_path_factory):
    path = tmp_path_factory.mktemp("graph") / "graph.yaml"
    import json
    path.write_text(json.dumps(GRAPH))  # JSON is YAML
    return path


@pytest.fixture(scope="module")
def cli_run(graph_file, tmp_path_factory):
    out = tmp_path_factory.mktemp("cli") / "run"
    twosq("run", str(graph_file), "--out", str(out))
    return tsq.Run(out)


def test_a_run_from_python_equals_the_clis(graph_file, cli_run, tmp_path):
    for graph in (graph_file, GRAPH):
        r = tsq.run(graph, tmp_path / ("file" if graph is graph_file else "dict"), progress=False)
        np.testing.assert_array_equal(r.outputs["f0"], cli_run.outputs["f0"])
        np.testing.assert_array_equal(r.outputs["match"].target, cli_run.outputs["match"].target)
        np.testing.assert_array_equal(r.outputs["frames"], cli_run.outputs["frames"])
        assert r.outputs["error"].summary == cli_run.outputs["error"].summary
        assert r.outputs["frames"].shape == (3, 6200, 3)
        V, F, _ = r.outputs["source"]
        assert V.shape == (6200, 3)
        assert r.metrics["nodes"]["error"].keys() == cli_run.metrics["nodes"]["error"].keys()
        names = ["frame_0000.ply", "frame_0001.ply", "frame_0002.ply", "sequence.json"]
        assert [f.name for f in r.files["frames"]] == names
        with pytest.raises(KeyError, match="'deform' is a deformer"):
            r.outputs["deform"]


def test_overrides_and_resume(graph_file, tmp_path):
    r = tsq.run(graph_file, tmp_path / "r", {"nodes.frames.params.frames": 4}, progress=False)
    assert r.outputs["frames"].shape[0] == 4
    again = tsq.run(graph_file, tmp_path / "r", ["nodes.frames.params.frames=4"], resume=True, progress=False)
    assert {n["id"] for n in again.report["nodes"] if n["resumed"]} >= {"f0", "f1", "match"}
    with pytest.raises(tsq.ConfigError) as e:
        tsq.run(graph_file, tmp_path / "r", progress=False)
    assert "holds a run" in str(e.value) or "already" in str(e.value)


def test_config_errors_have_the_clis_text_with_file_line_and_column(tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text("nodes:\n  a:\n    stage: generator\n    plugin: mesh_file\n    params: {path: x.off, scale: 2}\n")
    cli = twosq("validate", str(bad), check=False)
    with pytest.raises(tsq.ConfigError) as e:
        tsq.run(bad, tmp_path / "out", progress=False)
    assert cli.returncode == 2
    assert cli.stderr.strip() == "twosq: config error: " + str(e.value)
    assert str(e.value).startswith(f"{bad}:5:")


def test_progress_reaches_the_callback_and_a_callbacks_error_stops_the_stage(sphere):
    V0, F0 = sphere
    seen = []
    tsq.deform(V0, F0, V0 * 1.1, F0, np.arange(len(V0)), plugin="velocity_mlp", steps=200,
               progress=lambda *a: seen.append(a))
    tasks = {s[0] for s in seen}
    assert tasks == {"training steps"}
    assert seen[-1][1] == seen[-1][2] == 200 and all(b[1] >= a[1] for a, b in zip(seen, seen[1:]))

    class Stop(Exception):
        pass

    def stop(task, done, total, status):
        if done >= 20:
            raise Stop(f"stopped at {done}")

    with pytest.raises(Stop, match="^stopped at"):
        tsq.deform(V0, F0, V0 * 1.1, F0, np.arange(len(V0)), plugin="velocity_mlp", steps=5000, progress=stop)


def test_a_tqdm_bar_by_default(sphere, capsys):
    pytest.importorskip("tqdm")
    V0, F0 = sphere
    tsq.deform(V0, F0, V0 * 1.1, F0, np.arange(len(V0)), plugin="velocity_mlp", steps=50)
    assert "training steps" in capsys.readouterr().err


def _interrupt_after(seconds):
    fired = []

    def fire():
        fired.append(time.monotonic())
        os.kill(os.getpid(), signal.SIGINT)

    timer = threading.Timer(seconds, fire)
    timer.start()
    return fired, timer


def test_ctrl_c_stops_velocity_mlp_training_within_a_second():
    V0, F0 = icosphere(3)
    fired, timer = _interrupt_after(1.5)
    started = time.monotonic()
    with pytest.raises(KeyboardInterrupt):
        tsq.deform(V0, F0, V0 * 1.2, F0, np.arange(len(V0)), plugin="velocity_mlp", steps=1000000, progress=False)
    timer.join()
    assert fired and time.monotonic() - fired[0] < 1.0, time.monotonic() - started


def _with_velocity(steps):
    graph = dict(GRAPH, nodes=dict(GRAPH["nodes"]))
    graph["nodes"]["deform"] = dict(graph["nodes"]["deform"], plugin="velocity_mlp", params={"steps": steps})
    return graph


def test_ctrl_c_stops_a_run_within_a_second(tmp_path):
    fired, timer = _interrupt_after(8.0)
    with pytest.raises(KeyboardInterrupt):
        tsq.run(_with_velocity(1000000), tmp_path / "r", progress=False)
    timer.join()
    assert time.monotonic() - fired[0] < 1.0
    assert (tmp_path / "r" / "f0" / "features.npy").is_file()


def test_an_interrupted_run_resumes(tmp_path):
    graph = _with_velocity(60)

    def stop_at_the_deformer(task, done, total, status):
        if task.startswith("deform: training"):
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        tsq.run(graph, tmp_path / "r", progress=stop_at_the_deformer)
    r = tsq.run(graph, tmp_path / "r", resume=True, progress=False)
    assert {n["id"] for n in r.report["nodes"] if n["resumed"]} == {"f0", "f1", "match"}
    assert r.outputs["frames"].shape == (3, 6200, 3)


def test_calls_from_threads_run_at_once_and_agree(bull):
    V0, F0, V1, F1 = bull
    expected = [tsq.describe(V, F, "shot", progress=False) for V, F in ((V0, F0), (V1, F1))]
    results = [None, None]
    ticks = [0]
    done = threading.Event()

    def work(i, V, F):
        results[i] = tsq.describe(V, F, "shot", progress=False)

    threads = [threading.Thread(target=work, args=(i, V, F)) for i, (V, F) in enumerate(((V0, F0), (V1, F1)))]
    for t in threads:
        t.start()

    def count():  # runs Python while the stages run: the GIL is free
        while not done.is_set():
            ticks[0] += 1
            time.sleep(0.001)

    counter = threading.Thread(target=count)
    counter.start()
    for t in threads:
        t.join()
    done.set()
    counter.join()
    for r, e in zip(results, expected):
        np.testing.assert_array_equal(r, e)
    assert ticks[0] > 50


def test_open3d_meshes_in_matches_out():
    o3d = pytest.importorskip("open3d")
    mesh = o3d.geometry.TriangleMesh.create_sphere(radius=1.0, resolution=12)
    moved = o3d.geometry.TriangleMesh(mesh)
    moved.translate((0.0, 0.0, 0.001))
    V0, F0 = np.asarray(mesh.vertices), np.asarray(mesh.triangles)
    V1, F1 = np.asarray(moved.vertices), np.asarray(moved.triangles)
    assert F0.dtype == np.int32
    m = tsq.match(V0, F0, V1, F1, V0, V1, plugin="nearest_neighbour", progress=False)
    np.testing.assert_array_equal(m.target, np.arange(len(V0)))
    d = tsq.deform(V0, F0, V1, F1, m, plugin="linear_interpolation", progress=False)
    half = o3d.geometry.TriangleMesh(o3d.utility.Vector3dVector(d.at(0.5)), mesh.triangles)
    np.testing.assert_allclose(np.asarray(half.vertices), V0 + [0, 0, 0.0005], atol=1e-12)


def test_a_grid_from_python(tmp_path, graph_file):
    grid_file = tmp_path / "grid.yaml"
    grid_file.write_text(f"base: {graph_file}\ngrid:\n  nodes.frames.params.frames: [2, 3]\n")
    out = tmp_path / "g"
    g = tsq.grid(grid_file, out, jobs=1)
    rows = g.results
    assert [r["status"] for r in rows] == ["ok", "ok"]
    assert sorted(r.outputs["frames"].shape[0] for r in g.runs.values()) == [2, 3]
    with pytest.raises(tsq.ConfigError) as e:
        tsq.grid(tmp_path / "none.yaml", tmp_path / "g2")
    assert str(tmp_path / "none.yaml") in str(e.value)


def test_the_examples_run(tmp_path):
    env = dict(os.environ, MPLBACKEND="Agg")
    out = subprocess.run([sys.executable, str(SOURCE / "examples/python/match_arap_gltf.py"), str(tmp_path / "a")],
                         capture_output=True, text=True, env=env, check=True)
    assert pathlib.Path(out.stdout.split()[-1]).name == "animation.glb"
    out = subprocess.run([sys.executable, str(SOURCE / "examples/python/accuracy_curve.py"), "--out",
                          str(tmp_path / "curve.png")], capture_output=True, text=True, env=env, check=True)
    assert (tmp_path / "curve.png").stat().st_size > 0 and "functional_map: mean geodesic error" in out.stdout


def test_the_stubs_name_every_public_function():
    import ast
    stub = ast.parse((pathlib.Path(tsq.__file__).with_name("__init__.pyi")).read_text())
    names = {n.name for n in stub.body if isinstance(n, (ast.FunctionDef, ast.ClassDef))}
    names |= {a.asname or a.name for n in stub.body if isinstance(n, ast.ImportFrom) for a in n.names}
    assert set(tsq.__all__) <= names, set(tsq.__all__) - names
