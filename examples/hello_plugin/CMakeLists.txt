# A complete third-party plugin, built against the *installed* SDK:
#   cmake -S examples/hello_plugin -B build-hello -DCMAKE_PREFIX_PATH=<twosquared prefix>
#   cmake --build build-hello && ctest --test-dir build-hello
#   TWOSQ_PLUGIN_PATH=build-hello/plugins twosq run examples/hello_plugin/hello.yaml
cmake_minimum_required(VERSION 3.25)
project(hello_plugin VERSION 1.0.0 LANGUAGES CXX)
set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
add_compile_options(-Wall -Wextra)

find_package(twosquared 1.0 REQUIRED COMPONENTS testing)  # testing: the harness and conformance suite

# One library, two stage types: a generator and a descriptor.
twosq_add_plugin(hello_plugin SOURCES hello_plugin.cpp)

# The plugin's own tests: known answers plus the SDK's conformance suite, through the harness.
enable_testing()
add_executable(hello_plugin_test hello_plugin_test.cpp)
target_link_libraries(hello_plugin_test PRIVATE twosquared::testing GTest::gtest_main)
add_dependencies(hello_plugin_test hello_plugin)
include(GoogleTest)
gtest_discover_tests(hello_plugin_test PROPERTIES ENVIRONMENT "TWOSQ_PLUGIN_PATH=${CMAKE_CURRENT_BINARY_DIR}/plugins")
