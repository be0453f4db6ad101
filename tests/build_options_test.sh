#!/bin/bash
# TWOSQ_WITH_ONNX and TWOSQ_WITH_VIEWER: a tree without ONNX Runtime and three.js (the npm downloads of
# scripts/install-deps) fails to configure while they are on, with a message naming the option; with both off it
# configures (saying what is off, without the plugins that need ONNX Runtime), builds twosq, and `twosq view` says
# that this build has no viewer. TWOSQ_WITH_PYTHON: off, the package is left out (said, no target); on with an
# interpreter that lacks numpy or pybind11, a configure error naming the packages and the option.
#   tests/build_options_test.sh SOURCE_DIR WORK_DIR
set -euo pipefail
src=$1
work=$2
rm -rf "$work"
mkdir -p "$work"
missing=(-DTWOSQ_ONNXRUNTIME_DIR="$work/no-onnxruntime" -DTWOSQ_THREE_DIR="$work/no-three")
common=(-G Ninja -DCMAKE_BUILD_TYPE=Release -DTWOSQ_BUILD_TESTS=OFF -DTWOSQ_BUILD_BENCH=OFF -Wno-dev)
fail() {
  echo "build_options_test: $*" >&2
  exit 1
}
expect_said() {  # <log> <text>: the log says <text> (CMake wraps long messages: compared with spaces joined)
  tr '\n' ' ' < "$1" | tr -s ' ' | grep -qF -- "$2" || fail "$(basename "$1"): no '$2' in: $(tail -8 "$1")"
}

if cmake -S "$src" -B "$work/onnx-on" "${common[@]}" "${missing[@]}" > "$work/onnx-on.log" 2>&1; then
  fail "configured with TWOSQ_WITH_ONNX=ON and no ONNX Runtime"
fi
expect_said "$work/onnx-on.log" "ONNX Runtime not found in TWOSQ_ONNXRUNTIME_DIR=$work/no-onnxruntime"
expect_said "$work/onnx-on.log" "-DTWOSQ_WITH_ONNX=OFF"

if cmake -S "$src" -B "$work/viewer-on" "${common[@]}" "${missing[@]}" -DTWOSQ_WITH_ONNX=OFF \
  > "$work/viewer-on.log" 2>&1; then
  fail "configured with TWOSQ_WITH_VIEWER=ON and no three.js"
fi
expect_said "$work/viewer-on.log" "three.js not found in TWOSQ_THREE_DIR=$work/no-three"
expect_said "$work/viewer-on.log" "-DTWOSQ_WITH_VIEWER=OFF"

if cmake -S "$src" -B "$work/python-on" "${common[@]}" "${missing[@]}" -DTWOSQ_WITH_ONNX=OFF -DTWOSQ_WITH_VIEWER=OFF \
  -DTWOSQ_WITH_PYTHON=ON -DPython3_EXECUTABLE="$work/no-python3" > "$work/python-on.log" 2>&1; then
  fail "configured with TWOSQ_WITH_PYTHON=ON and no Python"
fi
expect_said "$work/python-on.log" "TWOSQ_WITH_PYTHON needs Python 3 with numpy and pybind11"
expect_said "$work/python-on.log" "-DTWOSQ_WITH_PYTHON=OFF"

cmake -S "$src" -B "$work/off" "${common[@]}" "${missing[@]}" -DTWOSQ_WITH_ONNX=OFF -DTWOSQ_WITH_VIEWER=OFF \
  -DTWOSQ_WITH_PYTHON=OFF > "$work/off.log" 2>&1 || fail "did not configure with both off: $(tail -20 "$work/off.log")"
expect_said "$work/off.log" "TWOSQ_WITH_ONNX=OFF: twosquared::onnx and the plugins that need it (diff3f_onnx, image_to_3d) are not built"
expect_said "$work/off.log" "TWOSQ_WITH_VIEWER=OFF: twosq view is not built in"
expect_said "$work/off.log" "twosquared: the Python package is left out (TWOSQ_WITH_PYTHON=OFF)"
for target in twosq_onnx diff3f_onnx image_to_3d twosq_viewer_page twosq_python; do
  if cmake --build "$work/off" --target help | grep -q "^$target:"; then fail "target $target is in the build"; fi
done
cmake --build "$work/off" --target twosq > "$work/build.log" 2>&1 || fail "twosq did not build: $(tail -20 "$work/build.log")"
set +e
message=$("$work/off/bin/twosq" view "$work" 2>&1)
code=$?
set -e
[ "$code" -eq 2 ] || fail "twosq view exited with $code: $message"
expected="twosq view: this twosq was built without the viewer (configured with TWOSQ_WITH_VIEWER=OFF); configure with -DTWOSQ_WITH_VIEWER=ON, which needs three.js from scripts/install-deps"
[ "$message" = "$expected" ] || fail "twosq view said: $message"
rm -rf "$work"
echo "build_options_test: ok"
