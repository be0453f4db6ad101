include(GoogleTest)
if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/mesh_io_test.cmake)
  include(${CMAKE_CURRENT_SOURCE_DIR}/mesh_io_test.cmake)
endif()

set(TWOSQ_BUILTIN_PLUGINS mesh_file sequence_exporters correspondence_file linear_interpolation metrics gltf_exporter
                          preview)
# twosq_have_plugins(<var> <plugin>...): <var> is TRUE when every named plugin is part of this build (TWOSQ_PLUGINS
# may leave some out, as the sanitizer build does); tests that need them are registered only then.
function(twosq_have_plugins var)
  set(${var} TRUE PARENT_SCOPE)
  foreach(p ${ARGN})
    if(NOT TARGET ${p})
      set(${var} FALSE PARENT_SCOPE)
    endif()
  endforeach()
endfunction()

add_executable(sdk_test sdk_test.cpp)
target_link_libraries(sdk_test PRIVATE twosquared::testing twosquared::spatial GTest::gtest_main)
gtest_discover_tests(sdk_test)

# twosquared::spectral: cotangent Laplacian, eigenbasis, cache (known answers on icospheres).
add_executable(spectral_test spectral_test.cpp)
target_link_libraries(spectral_test PRIVATE twosquared::spectral twosquared::testing GTest::gtest_main)
gtest_discover_tests(spectral_test TEST_PREFIX "spectral." DISCOVERY_TIMEOUT 60)

# twosquared::image: PNG/JPEG reading and its checks, masks, recentring.
add_executable(image_test image_test.cpp)
find_package(PkgConfig REQUIRED)
pkg_check_modules(TEST_TURBOJPEG REQUIRED IMPORTED_TARGET libturbojpeg)  # a CMYK JPEG made for the test
target_link_libraries(image_test PRIVATE twosquared::image twosquared::testing stb PkgConfig::TEST_TURBOJPEG
                      GTest::gtest_main)
gtest_discover_tests(image_test TEST_PREFIX "image.")

# twosquared::onnx: model cards, the model-against-card check, runs of small generated models.
if(TARGET twosquared::onnx)
  add_executable(onnx_test onnx_test.cpp)
  target_link_libraries(onnx_test PRIVATE twosquared::onnx GTest::gtest_main)
  target_compile_definitions(onnx_test PRIVATE TWOSQ_TEST_ONNX_MODELS="${TWOSQ_TEST_ONNX_MODELS}")
  add_dependencies(onnx_test twosq_test_onnx_models)
  gtest_discover_tests(onnx_test TEST_PREFIX "onnx.")
endif()

# The metric stages on fixtures with known answers (and the conformance suite).
twosq_have_plugins(have_metrics metrics)
if(have_metrics)
  add_executable(metrics_test metrics_test.cpp)
  target_link_libraries(metrics_test PRIVATE twosquared::testing twosquared::meshio GTest::gtest_main)
  add_dependencies(metrics_test metrics)
  gtest_discover_tests(metrics_test TEST_PREFIX "metrics.")
endif()

add_executable(plugins_test plugins_test.cpp)
target_link_libraries(plugins_test PRIVATE twosquared::testing twosquared::meshio GTest::gtest_main)
add_dependencies(plugins_test ${TWOSQ_BUILTIN_PLUGINS})
gtest_discover_tests(plugins_test)

if(NOT TWOSQ_SANITIZE)  # both build twosquared again, as a user does: the normal build runs them
  # The installed SDK, used by a third party: install, build examples/hello_plugin against it, run it.
  # With the Python package built, the third argument is its interpreter: the test imports the installed package too.
  add_test(NAME sdk_install_and_hello_plugin
    COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/sdk_install_test.sh ${PROJECT_BINARY_DIR} ${PROJECT_SOURCE_DIR}
            $<$<BOOL:${TWOSQ_WITH_PYTHON}>:${Python3_EXECUTABLE}>)
  # twosquared as a source dependency (FetchContent / add_subdirectory): the same twosq_add_plugin builds a
  # third-party plugin against the twosquared:: targets.
  add_test(NAME sdk_subdirectory_hello_plugin
    COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/sdk_subdirectory_test.sh ${PROJECT_SOURCE_DIR})
  # TWOSQ_WITH_ONNX / TWOSQ_WITH_VIEWER: without the npm downloads, on is a configure error naming the option and
  # off configures, builds twosq and says what is off.
  add_test(NAME build_without_onnx_and_viewer
    COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/build_options_test.sh ${PROJECT_SOURCE_DIR}
            ${CMAKE_CURRENT_BINARY_DIR}/build_options_test)
  set_tests_properties(build_without_onnx_and_viewer PROPERTIES TIMEOUT 1200)
  if(CCACHE_PROGRAM)
    set_tests_properties(sdk_install_and_hello_plugin sdk_subdirectory_hello_plugin PROPERTIES
      ENVIRONMENT "CMAKE_CXX_COMPILER_LAUNCHER=${CCACHE_PROGRAM}")
  endif()
endif()

# The shipped example pair is exactly what scripts/make-example makes from the Debian package.
add_test(NAME example_pair_is_reproducible
  COMMAND bash -c "out=$(mktemp -d) && /usr/bin/python3 ${PROJECT_SOURCE_DIR}/scripts/make-example $out >/dev/null && for f in bull_s0 bull_s1 bull_mid; do cmp $out/$f.off ${PROJECT_SOURCE_DIR}/examples/data/$f.off || exit 1; done; rm -rf $out")
include(${CMAKE_CURRENT_SOURCE_DIR}/core_tests.cmake)
include(${CMAKE_CURRENT_SOURCE_DIR}/hostile/hostile.cmake)

# Whole graphs on the shipped example, through the twosq executable.
set(_integration_plugins pcl_descriptors nearest_neighbour ceres_arap spectral_descriptors functional_map)
twosq_have_plugins(_have ${_integration_plugins})
if(_have)
  add_executable(integration_test integration_test.cpp)
  target_link_libraries(integration_test PRIVATE twosquared::testing twosquared::meshio twosquared::image
                        GTest::gtest_main)
  target_compile_definitions(integration_test PRIVATE TWOSQ_EXE="$<TARGET_FILE:twosq>"
                             TWOSQ_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
                             TWOSQ_NODE_MODULES="${PROJECT_SOURCE_DIR}/third_party/node/node_modules")
  add_dependencies(integration_test twosq ${TWOSQ_BUILTIN_PLUGINS} ${_integration_plugins})
  if(TARGET diff3f_onnx)  # the diff3f graph with the tests' identity network
    target_compile_definitions(integration_test PRIVATE TWOSQ_TEST_ONNX_MODELS="${TWOSQ_TEST_ONNX_MODELS}")
    add_dependencies(integration_test diff3f_onnx twosq_test_onnx_models)
  endif()
  if(TARGET image_to_3d)
    add_dependencies(integration_test image_to_3d)
  endif()
  gtest_discover_tests(integration_test)
endif()

# `twosq view` in headless Chromium (playwright-core from npm drives Debian's chromium; skipped, exit 77, without it).
if(TWOSQ_WITH_VIEWER AND TARGET gltf_exporter AND TARGET linear_interpolation AND TARGET correspondence_file AND
   TARGET mesh_file)
  find_program(TWOSQ_NODE node REQUIRED)
  add_test(NAME core.viewer_in_chromium
           COMMAND ${TWOSQ_NODE} ${CMAKE_CURRENT_SOURCE_DIR}/viewer/viewer_test.cjs $<TARGET_FILE:twosq>
                   ${PROJECT_SOURCE_DIR} ${PROJECT_SOURCE_DIR}/third_party/node/node_modules
                   ${CMAKE_CURRENT_BINARY_DIR}/viewer_test)
  set_tests_properties(core.viewer_in_chromium PROPERTIES SKIP_RETURN_CODE 77 TIMEOUT 300)
endif()

# Ablation grids: grid files, datasets and whole grids through the twosq executable.
add_executable(grid_test grid_test.cpp)
target_link_libraries(grid_test PRIVATE twosquared::core twosquared::testing nlohmann_json::nlohmann_json
                      GTest::gtest_main)
target_compile_definitions(grid_test PRIVATE TWOSQ_EXE="$<TARGET_FILE:twosq>" TWOSQ_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
add_dependencies(grid_test twosq ${TWOSQ_BUILTIN_PLUGINS})
gtest_discover_tests(grid_test TEST_PREFIX core. PROPERTIES TIMEOUT 600)
# The Slurm backend against a single-node Slurm the test starts itself (skipped, exit 77, where it cannot).
add_test(NAME core.grid_slurm COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/grid_slurm_test.sh $<TARGET_FILE:twosq>
                                          ${PROJECT_SOURCE_DIR})
set_tests_properties(core.grid_slurm PROPERTIES SKIP_RETURN_CODE 77 TIMEOUT 300 RESOURCE_LOCK slurm_ports)

# The example images are what scripts/make-example-images renders from the shipped meshes (within the tolerance of
# other CPUs' ray arithmetic).
add_test(NAME example_images_reproducible
  COMMAND twosq_render_images ${CMAKE_CURRENT_BINARY_DIR}/example_images ${PROJECT_SOURCE_DIR}/examples/data/bull_s0.off
          ${PROJECT_SOURCE_DIR}/examples/data/bull_s1.off --size 512 --azimuth 0 --elevation 10 --fov 30
          --compare ${PROJECT_SOURCE_DIR}/examples/data)
