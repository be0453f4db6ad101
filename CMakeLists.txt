cmake_minimum_required(VERSION 3.25)
project(twosquared VERSION 1.2.0 LANGUAGES C CXX)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_POSITION_INDEPENDENT_CODE ON)
if(PROJECT_IS_TOP_LEVEL AND NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()
# No -march=native / -mavx* anywhere: Debian's PCL and Ceres use 16-byte Eigen alignment, and a TU that includes
# PCL headers built with AVX frees PCL's objects with the wrong allocator (a crash).
add_compile_options(-Wall -Wextra)
option(TWOSQ_WARNINGS_AS_ERRORS "Treat compiler warnings in twosquared's own code as errors" OFF)
if(TWOSQ_WARNINGS_AS_ERRORS)
  add_compile_options(-Werror)
endif()
# Boost.DLL (core's loader) on std::filesystem everywhere (the same shared_library API in every TU, no
# Boost::filesystem).
add_compile_definitions(BOOST_DLL_USE_STD_FS)

find_program(CCACHE_PROGRAM ccache)
if(CCACHE_PROGRAM AND NOT CMAKE_CXX_COMPILER_LAUNCHER)
  set(CMAKE_CXX_COMPILER_LAUNCHER ${CCACHE_PROGRAM})
endif()

include(GNUInstallDirs)
# Tests and benchmarks default to on only when twosquared is the top-level project (not under add_subdirectory or
# FetchContent); the benchmarks do not need the tests.
option(TWOSQ_BUILD_TESTS "Build the test suite" ${PROJECT_IS_TOP_LEVEL})
option(TWOSQ_BUILD_BENCH "Build the benchmarks (bench/)" ${PROJECT_IS_TOP_LEVEL})
# What needs a download scripts/install-deps makes (npm packages): off, the rest builds and tests without it.
option(TWOSQ_WITH_ONNX "Build twosquared::onnx and the plugins that run networks on it (diff3f_onnx, image_to_3d); needs ONNX Runtime" ON)
option(TWOSQ_WITH_VIEWER "Build the page of twosq view; needs three.js" ON)
# The Python package (python/): on when Debian's /usr/bin/python3 (or Python3_EXECUTABLE) has numpy and pybind11.
if(NOT DEFINED Python3_EXECUTABLE AND EXISTS /usr/bin/python3)
  set(Python3_EXECUTABLE /usr/bin/python3 CACHE FILEPATH "The Python the twosquared package is built for")
endif()
find_package(Python3 3.9 COMPONENTS Interpreter Development.Module NumPy)
if(Python3_FOUND)
  execute_process(COMMAND ${Python3_EXECUTABLE} -c "import pybind11; print(pybind11.get_cmake_dir())"
                  OUTPUT_VARIABLE _pybind11_dir OUTPUT_STRIP_TRAILING_WHITESPACE ERROR_QUIET)
  find_package(pybind11 2.6 CONFIG QUIET HINTS ${_pybind11_dir})
endif()
if(Python3_FOUND AND Python3_NumPy_FOUND AND pybind11_FOUND)
  set(_twosq_python_default ON)
else()
  set(_twosq_python_default OFF)
endif()
option(TWOSQ_WITH_PYTHON "Build the Python package twosquared (needs pybind11 and numpy for Python3_EXECUTABLE)"
       ${_twosq_python_default})
set(TWOSQ_PLUGINS "all" CACHE STRING "The built-in plugins to build: all, or a ;-list of folders of plugins/")
# Sanitizer builds (scripts/sanitize, scripts/fuzz): AddressSanitizer + UndefinedBehaviorSanitizer on all of
# twosquared's code, every finding fatal; the fuzzers need clang (libFuzzer).
option(TWOSQ_SANITIZE "Build with AddressSanitizer and UndefinedBehaviorSanitizer" OFF)
option(TWOSQ_BUILD_FUZZERS "Build the libFuzzer targets of tests/fuzz (clang; implies TWOSQ_SANITIZE)" OFF)
if(TWOSQ_SANITIZE OR TWOSQ_BUILD_FUZZERS)
  set(_sanitizers -fsanitize=address,undefined -fno-sanitize-recover=all -fno-omit-frame-pointer)
  add_compile_options(${_sanitizers})
  add_link_options(${_sanitizers})
endif()
if(TWOSQ_BUILD_FUZZERS)
  if(NOT CMAKE_CXX_COMPILER_ID STREQUAL "Clang")
    message(FATAL_ERROR "TWOSQ_BUILD_FUZZERS needs clang (libFuzzer): configure with CXX=clang++-14 CC=clang-14")
  endif()
  add_compile_options(-fsanitize=fuzzer-no-link)
endif()

# Build-tree layout mirrors the install layout: bin/, lib/, lib/twosquared/plugins/.
set(CMAKE_RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/${CMAKE_INSTALL_BINDIR})
set(CMAKE_LIBRARY_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/${CMAKE_INSTALL_LIBDIR})
set(TWOSQ_PLUGIN_SUBDIR ${CMAKE_INSTALL_LIBDIR}/twosquared/plugins)
set(CMAKE_INSTALL_RPATH "$ORIGIN/../${CMAKE_INSTALL_LIBDIR}")

find_package(Threads REQUIRED)
find_package(Eigen3 3.4 REQUIRED NO_MODULE)
find_package(Boost 1.74 REQUIRED COMPONENTS program_options)
find_package(yaml-cpp 0.7 REQUIRED)
find_package(OpenMesh REQUIRED)
if(TWOSQ_BUILD_TESTS)
  find_package(GTest REQUIRED)
endif()

include(${PROJECT_SOURCE_DIR}/cmake/TwosqPlugin.cmake)  # twosq_add_plugin(), as find_package(twosquared) gives it
include(${PROJECT_SOURCE_DIR}/cmake/TwosqLibrary.cmake)  # twosq_library(), twosq_use_library(): libs/

add_subdirectory(sdk)   # the plugin contract
add_subdirectory(libs)  # the toolbox (and, on demand, the solvers)
add_subdirectory(core)  # the host: config, graph, loader, runner, grids, node cache; the twosq CLI
if(TWOSQ_BUILD_TESTS OR TWOSQ_BUILD_BENCH)
  add_subdirectory(testing)  # the harness and the conformance suite
endif()
if(TWOSQ_BUILD_TESTS)
  enable_testing()  # before plugins/: each plugin folder registers its own tests
  # Small ONNX models with known answers (tests/models/make_onnx_models.py, Debian's python3-onnx), written into
  # TWOSQ_TEST_ONNX_MODELS by the target twosq_test_onnx_models, for the tests of twosquared::onnx, diff3f_onnx and image_to_3d.
  set(TWOSQ_TEST_ONNX_MODELS ${PROJECT_BINARY_DIR}/test_models)
  set(_models normals normals_dyn constant two_maps half flat i3d_conditioner i3d_denoiser_sphere i3d_denoiser_torus
      i3d_state i3d_query_sphere i3d_query_torus)
  list(TRANSFORM _models PREPEND ${TWOSQ_TEST_ONNX_MODELS}/)
  list(TRANSFORM _models APPEND .onnx)
  foreach(c normals normals32 constant two_maps wrong_input i3d_sphere i3d_torus i3d_wrong_output)
    list(APPEND _models ${TWOSQ_TEST_ONNX_MODELS}/${c}.yaml)
  endforeach()
  add_custom_command(OUTPUT ${_models}
    COMMAND /usr/bin/python3 ${PROJECT_SOURCE_DIR}/tests/models/make_onnx_models.py ${TWOSQ_TEST_ONNX_MODELS}
    DEPENDS ${PROJECT_SOURCE_DIR}/tests/models/make_onnx_models.py
    COMMENT "Making the test ONNX models")
  add_custom_target(twosq_test_onnx_models DEPENDS ${_models})
endif()
add_subdirectory(plugins)
if(TWOSQ_WITH_PYTHON)
  if(NOT (Python3_FOUND AND Python3_NumPy_FOUND AND pybind11_FOUND))
    message(FATAL_ERROR "TWOSQ_WITH_PYTHON needs Python 3 with numpy and pybind11 (Debian: python3-dev python3-numpy "
                        "pybind11-dev python3-pybind11, which scripts/install-deps installs) or -DTWOSQ_WITH_PYTHON=OFF")
  endif()
  add_subdirectory(python)  # import twosquared
else()
  message(STATUS "twosquared: the Python package is left out (TWOSQ_WITH_PYTHON=OFF)")
endif()
add_subdirectory(examples/images)  # twosq_render_images: the example image pair
if(TWOSQ_BUILD_TESTS)
  add_subdirectory(tests)
endif()
if(TWOSQ_BUILD_BENCH)
  add_subdirectory(bench)
endif()
if(TWOSQ_BUILD_FUZZERS)
  add_subdirectory(tests/fuzz)
endif()

include(CMakePackageConfigHelpers)
configure_package_config_file(cmake/twosquaredConfig.cmake.in
  ${PROJECT_BINARY_DIR}/twosquaredConfig.cmake
  INSTALL_DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/twosquared)
write_basic_package_version_file(${PROJECT_BINARY_DIR}/twosquaredConfigVersion.cmake
  COMPATIBILITY SameMajorVersion)
install(EXPORT twosquaredTargets NAMESPACE twosquared:: DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/twosquared)
if(TARGET twosq_harness)
  install(EXPORT twosquaredTestingTargets NAMESPACE twosquared:: DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/twosquared)
endif()
install(FILES ${PROJECT_BINARY_DIR}/twosquaredConfig.cmake ${PROJECT_BINARY_DIR}/twosquaredConfigVersion.cmake
  cmake/TwosqPlugin.cmake DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/twosquared)
