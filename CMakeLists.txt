cmake_minimum_required(VERSION 3.25)
project(twosquared VERSION 0.1.0 LANGUAGES C CXX)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_POSITION_INDEPENDENT_CODE ON)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()
# No -march=native / -mavx* anywhere: Debian's PCL and Ceres use 16-byte Eigen alignment (see DEPENDENCIES.md).
add_compile_options(-Wall -Wextra)
# Boost.DLL on std::filesystem everywhere (same shared_library API in every TU, no Boost::filesystem).
add_compile_definitions(BOOST_DLL_USE_STD_FS)

find_program(CCACHE_PROGRAM ccache)
if(CCACHE_PROGRAM)
  set(CMAKE_CXX_COMPILER_LAUNCHER ${CCACHE_PROGRAM})
endif()

include(GNUInstallDirs)
option(TWOSQ_BUILD_TESTS "Build the test suite" ON)

# Build-tree layout mirrors the install layout: bin/, lib/, lib/twosquared/plugins/.
set(CMAKE_RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/${CMAKE_INSTALL_BINDIR})
set(CMAKE_LIBRARY_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/${CMAKE_INSTALL_LIBDIR})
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

list(APPEND CMAKE_MODULE_PATH ${CMAKE_SOURCE_DIR}/cmake)
include(TwosqPlugin)   # twosq_add_plugin(), the same helper third parties get from find_package(twosquared)

add_subdirectory(sdk)
add_subdirectory(core)
if(TWOSQ_BUILD_TESTS)
  enable_testing()  # before plugins/: each plugin folder registers its own tests
  add_subdirectory(sdk/testing)
endif()
add_subdirectory(plugins)
if(TWOSQ_BUILD_TESTS)
  add_subdirectory(tests)
endif()
add_subdirectory(bench)  # benchmarks build with the tree (they need twosq_testing: skipped without tests)

include(CMakePackageConfigHelpers)
configure_package_config_file(cmake/twosquaredConfig.cmake.in
  ${CMAKE_BINARY_DIR}/twosquaredConfig.cmake
  INSTALL_DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/twosquared)
write_basic_package_version_file(${CMAKE_BINARY_DIR}/twosquaredConfigVersion.cmake
  COMPATIBILITY SameMinorVersion)
install(EXPORT twosquaredTargets NAMESPACE twosquared:: DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/twosquared)
install(FILES ${CMAKE_BINARY_DIR}/twosquaredConfig.cmake ${CMAKE_BINARY_DIR}/twosquaredConfigVersion.cmake
  cmake/TwosqPlugin.cmake DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/twosquared)
