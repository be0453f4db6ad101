"""The stage calls on arrays: known answers, the arrays they accept and the errors they raise."""
import json

import numpy as np
import pytest

import twosquared as tsq
from conftest import EXAMPLES, twosq


def test_plugins_are_what_the_cli_lists():
    assert tsq.plugins() == json.loads(twosq("plugins", "--json").stdout)
    kinds = {t["kind"] for t in tsq.plugins()}
    assert kinds == {"generator", "descriptor", "matcher", "deformer", "exporter", "metric"}
    shot = next(t for t in tsq.plugins("descriptor") if t["name"] == "shot")
    assert {"name", "type", "doc", "required"} <= set(shot["params"][0])
    with pytest.raises(ValueError, match="^kind: 'matchers' is not a stage kind"):
        tsq.plugins("matchers")


def test_help_names_the_parameters_of_the_plugins_a_call_runs():
    for t in tsq.plugins("matcher"):
        assert f"\n  {t['name']} — " in tsq.match.__doc__
        for p in t["params"]:
            assert f"    {p['name']} ({p['type']}, " in tsq.match.__doc__
    assert "velocity_mlp" in tsq.deform.__doc__ and "velocity_mlp" not in tsq.match.__doc__


def test_read_and_write_mesh_round_trip(tmp_path, sphere):
    V, F = sphere
    for name in ("s.ply", "s.obj"):
        tsq.write_mesh(tmp_path / name, V, F)
        V2, F2, extras = tsq.read_mesh(tmp_path / name)
        assert V2.dtype == np.float64 and F2.dtype == np.int32
        np.testing.assert_allclose(V2, V, rtol=0, atol=1e-7)  # binary PLY keeps float32
        np.testing.assert_array_equal(F2, F)
        assert extras["name"]
    V, F, _ = tsq.read_mesh(EXAMPLES / "bull_s0.off")
    assert V.shape == (6200, 3) and F.shape == (12396, 3)


def test_read_mesh_errors_are_input_errors(tmp_path):
    with pytest.raises(tsq.InputError) as e:
        tsq.read_mesh(tmp_path / "none.off")
    assert str(e.value).startswith(str(tmp_path / "none.off"))
    assert isinstance(e.value, ValueError) and isinstance(e.value, tsq.Error)


def test_describe_is_float32_and_any_layout_gives_the_same_features(bull):
    V0, F0, _, _ = bull
    f = tsq.describe(V0, F0, "shot", progress=False)
    assert f.dtype == np.float32 and f.shape[0] == 6200 and f.ndim == 2
    g = tsq.describe(np.asfortranarray(V0.astype(np.float32)).astype(np.float64, order="F"),
                     np.asfortranarray(F0.astype(np.int64)), "shot", progress=False)
    np.testing.assert_array_equal(f, g)
    # float32 vertices are read as floats of the same values
    V32 = V0.astype(np.float32)
    np.testing.assert_array_equal(tsq.describe(V32, F0, "shot", progress=False),
                                  tsq.describe(V32.astype(np.float64), F0, "shot", progress=False))


def test_results_are_numpy_arrays_over_the_results_memory(sphere):
    V, F = sphere
    f = tsq.describe(V, F, "hks", progress=False)
    assert f.base is not None and f.flags["C_CONTIGUOUS"] and not f.flags["OWNDATA"]


def test_identity_matches_and_linear_interpolation_are_exact(sphere):
    V0, F0 = sphere
    V1 = V0 * 2.0 + np.array([1.0, 0, 0])
    m = tsq.match(V0, F0, V1, F0, plugin="correspondence_file", mode="identity", progress=False)
    np.testing.assert_array_equal(m.target, np.arange(len(V0)))
    assert m.target.dtype == np.int64 and m.confidence.dtype == np.float32 and len(m) == len(V0)
    d = tsq.deform(V0, F0, V1, F0, m, plugin="linear_interpolation", progress=False)
    np.testing.assert_allclose(d.at(0.25), 0.75 * V0 + 0.25 * V1, atol=1e-12)
    frames = d.frames(5)
    assert frames.shape == (5, len(V0), 3)
    np.testing.assert_allclose(frames[0], V0, atol=1e-12)
    np.testing.assert_allclose(frames[-1], V1, atol=1e-12)
    np.testing.assert_allclose(d.positions(V0[:3], 0.5), 0.5 * (V0[:3] + V1[:3]), atol=1e-11)


def test_arap_moves_a_translated_mesh_rigidly(sphere):
    V0, F0 = sphere
    V1 = V0 + np.array([0.5, -0.25, 2.0])
    d = tsq.deform(V0, F0, V1, F0, np.arange(len(V0)), plugin="ceres_arap", frames=5, progress=False)
    for t in (0.0, 0.5, 1.0):
        np.testing.assert_allclose(d.at(t), V0 + t * (V1 - V0), atol=1e-6)


def test_functional_map_finds_the_bull_pairs_identity(bull):
    V0, F0, V1, F1 = bull
    f0, f1 = tsq.describe(V0, F0, progress=False), tsq.describe(V1, F1, progress=False)
    m = tsq.match(V0, F0, V1, F1, f0, f1, progress=False)
    e = tsq.metric("correspondence_error", V0=V0, F0=F0, V1=V1, F1=F1, matches=m, source_truth=EXAMPLES / "bull.vts",
                   target_truth=EXAMPLES / "bull.vts", one_based=True, thresholds=[0.05], progress=False)
    assert e["coverage"] == 1.0
    assert e["mean_error"] < 0.05 and e["accuracy_at_0.05"] > 0.8


def test_correspondence_error_of_the_truth_is_zero(bull):
    V0, F0, V1, F1 = bull
    e = tsq.metric("correspondence_error", V0=V0, F0=F0, V1=V1, F1=F1, matches=np.arange(len(V0)),
                   source_truth=EXAMPLES / "bull.vts", target_truth=EXAMPLES / "bull.vts", one_based=True,
                   thresholds=[0.0, 0.1], progress=False)
    assert e.summary["mean_error"] == 0.0 and e.summary["accuracy_at_0"] == 1.0


def test_a_metric_of_a_deformation_reads_its_meshes(sphere):
    V0, F0 = sphere
    V1 = V0 * 1.5
    d = tsq.deform(V0, F0, V1, F0, np.arange(len(V0)), plugin="linear_interpolation", progress=False)
    e = tsq.metric("area_deviation", deformation=d, frames=3, progress=False)
    area = lambda V: 0.5 * np.linalg.norm(np.cross(V[F0[:, 1]] - V[F0[:, 0]], V[F0[:, 2]] - V[F0[:, 0]]), axis=1).sum()
    areas = [area(V0 * s) for s in (1.0, 1.25, 1.5)]
    assert e.times.tolist() == [0.0, 0.5, 1.0]
    assert e.summary["area_deviation"] == pytest.approx(np.std(areas) / np.mean(areas), rel=1e-6)


def test_export_writes_a_gltf_animation(tmp_path, sphere):
    V0, F0 = sphere
    d = tsq.deform(V0, F0, V0 * 2, F0, np.arange(len(V0)), plugin="linear_interpolation", progress=False)
    files = tsq.export(d, tmp_path / "anim", frames=4, progress=False)
    assert [f.name for f in files] == ["animation.glb"] and files[0].stat().st_size > 0
    files = tsq.export(d, tmp_path / "ply", "ply_sequence", frames=3, progress=False)
    frames = sorted(f for f in files if f.suffix == ".ply")
    with pytest.raises(ValueError) as e:
        tsq.export(d, frames[0], "ply_sequence", progress=False)
    assert str(e.value) == f"out: {frames[0]} is a regular file, not a directory"
    assert [f.name for f in frames] == ["frame_0000.ply", "frame_0001.ply", "frame_0002.ply"]
    np.testing.assert_allclose(tsq.read_mesh(frames[-1])[0], V0 * 2, atol=1e-6)


# ---- Arrays and errors --------------------------------------------------------------------------------------

def test_wrong_arrays_raise_value_errors_naming_the_argument(sphere):
    V, F = sphere
    n = len(V)
    cases = [
        (lambda: tsq.describe(V[:, :2], F), "V: expected shape (n, 3), got (162, 2)"),
        (lambda: tsq.describe(V.astype(np.int64), F), "V: expected float32 or float64 values, got int64"),
        (lambda: tsq.describe(V, F.astype(np.float64)), "F: expected int32 or int64 values, got float64"),
        (lambda: tsq.describe(V, F[:, :2]), "F: expected shape (m, 3), got (320, 2)"),
        (lambda: tsq.describe(V, F.ravel()), "F: expected shape (m, 3), got (960,)"),
        (lambda: tsq.describe(np.where(np.arange(n)[:, None] == 7, np.nan, V), F),
         "V: row 7 holds nan (every value must be finite)"),
        (lambda: tsq.describe(V, np.vstack([F, [[0, 1, n]]])),
         f"F: face {len(F)} has vertex id {n}, outside [0, {n - 1}] (V has {n} rows)"),
        (lambda: tsq.describe(V, np.vstack([F, [[0, -1, 2]]])),
         f"F: face {len(F)} has vertex id -1, outside [0, {n - 1}] (V has {n} rows)"),
        (lambda: tsq.describe(None, F), "V: expected an array, got None"),
        (lambda: tsq.match(V, F, V, F, np.ones((n, 4)), np.ones((n - 1, 4))),
         f"features1: expected shape ({n}, d) (one row per vertex of V1), got ({n - 1}, 4)"),
        (lambda: tsq.match(V, F, V, F, np.ones((n, 4)), np.ones((n, 5))),
         "features1: expected 4 columns (as features0), got 5"),
        (lambda: tsq.match(V, F, V, F, np.ones((n, 4)), None),
         "features1: None while the other is given (give features for both meshes or for neither)"),
        (lambda: tsq.match(V, F, V, F), "features0, features1: the matcher 'functional_map' needs features of both "
                                        "meshes (e.g. twosquared.describe(V, F, plugin='shot'))"),
        (lambda: tsq.deform(V, F, V, F, np.full(n, n)),
         f"target: entry 0 is {n} (accepted: -1 for no match, or a vertex id in [0, {n - 1}])"),
        (lambda: tsq.deform(V, F, V, F, np.arange(n - 1)), f"matches: made for {n - 1} source vertices, V0 has {n}"),
        (lambda: tsq.Matches(np.arange(3), [0.5, 2.0, 1.0]), "confidence: entry 1 is 2, outside [0, 1]"),
    ]
    for call, text in cases:
        with pytest.raises(ValueError) as e:
            call()
        assert str(e.value) == text


def test_stage_errors_have_the_cli_text(sphere):
    V, F = sphere
    with pytest.raises(tsq.ConfigError) as e:
        tsq.describe(V, F, "shott")
    assert str(e.value).startswith("describe(plugin='shott'): plugin: unknown descriptor plugin 'shott' (available: ")
    assert str(e.value).endswith("; did you mean 'shot'?")
    with pytest.raises(tsq.ConfigError) as e:
        tsq.describe(V, F, "functional_map")
    assert str(e.value).startswith("describe(plugin='functional_map'): plugin: plugin 'functional_map' is a matcher, "
                                   "not a descriptor (descriptor plugins: ")
    with pytest.raises(tsq.ConfigError) as e:
        tsq.describe(V, F, "shot", radiuss=0.1)
    assert str(e.value).startswith("describe(plugin='shot'): radiuss: unknown parameter 'radiuss' of shot (accepted: ")
    with pytest.raises(tsq.ConfigError) as e:
        tsq.deform(V, F, V, F, np.arange(len(V)), plugin="ceres_arap", frames=1)
    assert str(e.value) == ("deform(plugin='ceres_arap'): frames: frames = 1 violates the constraint "
                            + _constraint("ceres_arap", "frames"))
    with pytest.raises(tsq.ConfigError) as e:
        tsq.describe(V, F, "shot", radius=object())
    assert str(e.value) == ("describe(plugin='shot'): radius: a object is not a parameter value (accepted: bool, int, "
                            "float, str, os.PathLike, a list of these)")
    with pytest.raises(TypeError, match="^parameter 'radius' given both in params= and as a keyword$"):
        tsq.describe(V, F, "shot", params={"radius": 0.1}, radius=0.2)
    assert issubclass(tsq.ConfigError, ValueError) and issubclass(tsq.RunError, RuntimeError)


def _constraint(plugin, name):
    spec = next(p for t in tsq.plugins() if t["name"] == plugin for p in t["params"] if p["name"] == name)
    return spec["constraint"]


def test_params_take_python_values_and_params_dicts(sphere):
    V, F = sphere
    a = tsq.describe(V, F, "hks", params={"num_times": 8}, progress=False)
    b = tsq.describe(V, F, "hks", num_times=np.int64(8), progress=False)
    assert a.shape == (len(V), 8)
    np.testing.assert_array_equal(a, b)


def test_stage_threads_default_to_all_cores_and_are_bounded():
    import os
    assert tsq.threads() == os.cpu_count()
    top = tsq._core.max_threads()
    with pytest.raises(ValueError) as e:
        tsq.set_threads(top + 1)
    assert str(e.value) == f"threads: {top + 1} is outside [0, {top}] (0: all cores; at most 4 × the cores)"
    tsq.set_threads(1)
    try:
        assert tsq.threads() == 1
    finally:
        tsq.set_threads(0)
    assert tsq.threads() == os.cpu_count()


def test_numpy_scalars_are_the_numbers_they_hold(sphere):
    V, F = sphere
    a = tsq.describe(V, F, "wks", num_energies=np.int32(32), variance=np.float64(5.5), scaled=np.bool_(True),
                     progress=False)
    b = tsq.describe(V, F, "wks", num_energies=32, variance=5.5, scaled=True, progress=False)
    np.testing.assert_array_equal(a, b)


def test_stage_log_lines_go_to_the_twosquared_logger(bull, caplog):
    V0, F0, V1, F1 = bull
    import logging
    with caplog.at_level(logging.INFO, logger="twosquared"):
        f0 = tsq.describe(V0, F0, "shot", progress=False)
        m = tsq.match(V0, F0, V1, F1, f0, tsq.describe(V1, F1, "shot", progress=False), progress=False)
    messages = [r.getMessage() for r in caplog.records if r.name == "twosquared"]
    assert any(line.startswith("shot: radius ") for line in messages), messages
    assert any(line.startswith("functional_map: ") and "source vertices matched" in line for line in messages)
    assert set(m.log) <= set(messages)
