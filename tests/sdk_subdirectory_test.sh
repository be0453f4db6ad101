#!/usr/bin/env bash
# twosquared used from source by a third party, as FetchContent (and so add_subdirectory) gives it: a consumer
# project pulls in this source tree, builds examples/hello_plugin with the same twosq_add_plugin against the
# twosquared:: targets, and runs it in the twosq it built. Only the targets the consumer needs are built.
# usage: sdk_subdirectory_test.sh SOURCE_DIR
set -euo pipefail
source=$1
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
mkdir -p "$work/consumer"
cat > "$work/consumer/CMakeLists.txt" <<CMAKE
cmake_minimum_required(VERSION 3.25)
project(consumer LANGUAGES C CXX)
include(FetchContent)
FetchContent_Declare(twosquared SOURCE_DIR "$source")
FetchContent_MakeAvailable(twosquared)
twosq_add_plugin(hello_plugin SOURCES "$source/examples/hello_plugin/hello_plugin.cpp")
CMAKE
cmake -S "$work/consumer" -B "$work/build" -G Ninja -DCMAKE_BUILD_TYPE=Release \
  ${CMAKE_CXX_COMPILER_LAUNCHER:+-DCMAKE_CXX_COMPILER_LAUNCHER=$CMAKE_CXX_COMPILER_LAUNCHER} > "$work/configure.log" ||
  { cat "$work/configure.log"; exit 1; }
for option in TWOSQ_BUILD_TESTS TWOSQ_BUILD_BENCH; do  # off by default below a top-level project
  grep -q "^$option:BOOL=OFF" "$work/build/CMakeCache.txt" || { echo "$option is not OFF under FetchContent"; exit 1; }
done
cmake --build "$work/build" --target hello_plugin twosq > "$work/build.log" || { cat "$work/build.log"; exit 1; }
test -f "$work/build/plugins/twosq_hello_plugin.so"
export TWOSQ_PLUGIN_PATH="$work/build/plugins" TWOSQ_REGISTRY_CACHE="$work/registry.json"
twosq="$work/build/_deps/twosquared-build/bin/twosq"
"$twosq" plugins hello_height > "$work/plugins.txt"
grep -q "descriptor hello_height — per-vertex height along an axis" "$work/plugins.txt" || { cat "$work/plugins.txt"; exit 1; }
echo "sdk_subdirectory_test: hello_plugin builds and loads with twosquared under FetchContent"
