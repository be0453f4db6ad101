#!/usr/bin/env bash
# Installs the SDK into a temporary prefix, builds examples/hello_plugin against the *installed*
# package (find_package(twosquared)), runs the plugin's own tests, then loads it into the installed
# twosq through TWOSQ_PLUGIN_PATH and runs a graph that mixes its types with built-in ones.
# With PYTHON, also imports the installed Python package from the prefix's site directory (no build tree on its
# path) and runs the same graph through it.
# usage: sdk_install_test.sh BUILD_DIR SOURCE_DIR [PYTHON]
set -euo pipefail
build=$1 source=$2 python=${3:-}
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
cmake --install "$build" --prefix "$work/prefix" > "$work/install.log"
cmake -S "$source/examples/hello_plugin" -B "$work/hello" -G Ninja -DCMAKE_PREFIX_PATH="$work/prefix" \
  -DCMAKE_BUILD_TYPE=Release ${CMAKE_CXX_COMPILER_LAUNCHER:+-DCMAKE_CXX_COMPILER_LAUNCHER=$CMAKE_CXX_COMPILER_LAUNCHER} > "$work/configure.log"
cmake --build "$work/hello" > "$work/build.log" || { cat "$work/build.log"; exit 1; }
if grep -q "warning:" "$work/build.log"; then cat "$work/build.log"; echo "hello_plugin built with warnings"; exit 1; fi
ctest --test-dir "$work/hello" --output-on-failure
# The toolbox headers are installed under twosq/<library>/; a former SDK path still compiles, with a warning naming
# the new one.
for h in meshio/mesh_io spatial/nearest spatial/feature_pca spectral/spectral onnx/onnx image/image render/render; do
  test -f "$work/prefix/include/twosq/$h.hpp" || { echo "twosq/$h.hpp not installed"; exit 1; }
done
echo '#include <twosq/mesh_io.hpp>' > "$work/old.cpp"
c++ -std=c++20 -fsyntax-only -I"$work/prefix/include" -I/usr/include/eigen3 "$work/old.cpp" 2> "$work/old.log" ||
  { cat "$work/old.log"; echo "the former header path does not compile"; exit 1; }
grep -q "twosq/mesh_io.hpp is deprecated: include twosq/meshio/mesh_io.hpp" "$work/old.log" ||
  { cat "$work/old.log"; echo "no deprecation warning for the former header path"; exit 1; }
export TWOSQ_PLUGIN_PATH="$work/hello/plugins"
twosq="$work/prefix/bin/twosq"
"$twosq" plugins > "$work/plugins.txt"
for t in mesh_file ply_sequence obj_sequence hello_icosphere hello_height; do
  grep -q " $t — " "$work/plugins.txt" || { cat "$work/plugins.txt"; echo "type $t not listed"; exit 1; }
done
grep -q "subdivisions (int, default 2, 0 <= subdivisions <= 7): loop subdivisions" "$work/plugins.txt"
"$twosq" run "$source/examples/hello_plugin/hello.yaml" --out "$work/run"
test -f "$work/run/height/features.npy"
test -f "$work/run/export/frame_0002.ply"
if [ -n "$python" ]; then
  site=$("$python" "$source/python/site_dir.py" "$work/prefix")
  test -f "$site/twosquared/__init__.pyi" -a -f "$site/twosquared/py.typed" || { echo "twosquared not in $site"; exit 1; }
  PYTHONPATH="$site" TWOSQ_PREFIX="$work/prefix" "$python" - "$source/examples/hello_plugin/hello.yaml" "$work/pyrun" <<'PY'
import os, sys
import twosquared as tsq
prefix = os.environ["TWOSQ_PREFIX"]
assert tsq._core.__file__.startswith(prefix), tsq._core.__file__
assert tsq._core.plugin_search_path()[0].startswith(prefix), tsq._core.plugin_search_path()  # the prefix's libtwosq_core
names = {t["name"] for t in tsq.plugins()}
assert {"hello_icosphere", "hello_height", "shot", "functional_map"} <= names, names
run = tsq.run(sys.argv[1], sys.argv[2], progress=False)
assert run.outputs["height"].shape == (642, 1), run.outputs["height"].shape
assert run.outputs["export"].shape == (3, 642, 3), run.outputs["export"].shape
V, F, _ = run.outputs["small"]  # a third-party stage called on arrays
import numpy as np
np.testing.assert_allclose(tsq.describe(V, F, "hello_height", axis="z", progress=False), run.outputs["height"], atol=1e-6)
PY
  echo "sdk_install_test: the installed Python package imports from $site and runs hello.yaml"
fi
echo "sdk_install_test: installed SDK builds, tests and runs hello_plugin"
