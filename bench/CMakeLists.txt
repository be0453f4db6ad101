# Benchmarks (TWOSQ_BUILD_BENCH): not tests. Each prints figures and ratios, with baselines run in the same
# process. They construct plugins through twosquared::harness, as the tests do, but need no GoogleTest. They read
# the evaluation data from $TWOSQ_DATA (or a folder named on their command line; bench_common.hpp: data_root()).

# twosq_bench_arap: ceres_arap against CGAL's Surface_mesh_deformation on Sumner's cat.
find_package(CGAL 5.5 REQUIRED)  # header-only in Debian 12 (libcgal-dev); CGAL::CGAL, CGAL::Eigen3_support
# When plugins/metrics found CGAL first, find_package returns before adding CGAL's module path to this folder's: add
# it (its FindTBB.cmake is the one VTK's find below must see, as when CGAL is found here first).
list(APPEND CMAKE_MODULE_PATH ${CGAL_MODULES_DIR})
include(CGAL_Eigen3_support)  # CGAL_EIGEN3_ENABLED: Eigen's SparseLU and polar rotations inside CGAL
# The CGAL translation unit on its own (it is slow to compile); the rest never sees a CGAL header.
add_library(twosq_bench_arap_cgal OBJECT arap_bench_cgal.cpp)
target_link_libraries(twosq_bench_arap_cgal PRIVATE twosquared::sdk CGAL::CGAL CGAL::Eigen3_support)
add_executable(twosq_bench_arap arap_bench.cpp $<TARGET_OBJECTS:twosq_bench_arap_cgal>)
target_link_libraries(twosq_bench_arap PRIVATE twosquared::harness twosquared::meshio)
add_dependencies(twosq_bench_arap ceres_arap)

# twosq_bench_classical: fpfh/shot + nearest_neighbour accuracy, ceres_arap/linear_interpolation quality,
# stage timings (Sumner's cat poses and the shipped example pair).
add_executable(twosq_bench_classical classical_bench.cpp)
target_link_libraries(twosq_bench_classical PRIVATE twosquared::harness twosquared::meshio)
target_compile_definitions(twosq_bench_classical PRIVATE TWOSQ_EXAMPLE_DATA="${PROJECT_SOURCE_DIR}/examples/data")
add_dependencies(twosq_bench_classical pcl_descriptors nearest_neighbour ceres_arap linear_interpolation)

# twosq_bench_matching: shape-matching accuracy (geodesic error / sqrt(area), BCICP's TOSCA set) and speed of
# descriptor + matcher graphs. Geodesics from CGAL's heat method, in their own TU like the ARAP baseline.
twosq_use_library(geodesics)  # the heat method
add_library(twosq_bench_matching_cgal OBJECT matching_bench_cgal.cpp)
target_link_libraries(twosq_bench_matching_cgal PRIVATE twosquared::sdk twosquared::geodesics CGAL::CGAL
                      CGAL::Eigen3_support)
add_executable(twosq_bench_matching matching_bench.cpp $<TARGET_OBJECTS:twosq_bench_matching_cgal>)
# LINK_ONLY: the exact shortest paths (Epick kernel) need GMP at link time, not CGAL's compile flags.
target_link_libraries(twosq_bench_matching PRIVATE twosquared::harness twosquared::meshio
                      twosquared::spatial twosquared::geodesics Threads::Threads OpenMeshCore OpenMeshTools
                      $<LINK_ONLY:CGAL::CGAL>)
add_dependencies(twosq_bench_matching pcl_descriptors nearest_neighbour)
if(TARGET twosquared::onnx)  # the --diff3f rows' model card
  target_link_libraries(twosq_bench_matching PRIVATE twosquared::onnx)
  target_compile_definitions(twosq_bench_matching PRIVATE TWOSQ_WITH_ONNX=1)
endif()
# Rows 1-5 need plugins that may not exist yet in a tree (they are skipped at run time when not registered).
foreach(plugin IN ITEMS spectral_descriptors functional_map diff3f_onnx)
  if(TARGET ${plugin})
    add_dependencies(twosq_bench_matching ${plugin})
  endif()
endforeach()

# twosq_bench_velocity: velocity_mlp training speed (--speed: ms/step, per-term shares, GFLOP/s against the sgemm
# peak; links twosquared::velocity to call twosq::velocity::train directly) and quality (--quality: rigid, stretch,
# cat pose, camel gallop; loss ablations against ceres_arap and linear_interpolation). Long: not in the default run.
if(TARGET velocity_mlp)
  find_package(Torch REQUIRED)  # its imported targets are directory-scoped: twosquared::velocity needs them here too
  add_executable(twosq_bench_velocity velocity_bench.cpp)
  target_link_libraries(twosq_bench_velocity PRIVATE twosquared::harness twosquared::meshio twosquared::velocity)
  add_dependencies(twosq_bench_velocity velocity_mlp ceres_arap linear_interpolation pcl_descriptors)
  if(TARGET functional_map)
    add_dependencies(twosq_bench_velocity functional_map)
  endif()
endif()

# twosq_bench_diff3f: diff3f_onnx speed (rendering, unprojection, the network per call and per mesh) and peak memory
# on a 10k-face TOSCA mesh; --compare-tiling: what tiling views into one network input does to the features.
if(TARGET diff3f_onnx)
  add_executable(twosq_bench_diff3f diff3f_bench.cpp)
  target_link_libraries(twosq_bench_diff3f PRIVATE twosquared::harness twosquared::meshio)
  target_compile_definitions(twosq_bench_diff3f PRIVATE TWOSQ_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
  add_dependencies(twosq_bench_diff3f diff3f_onnx)
endif()

# twosq_bench_image_to_3d: coarse-to-fine against dense occupancy decoding (analytic decoder, resolutions 256 and
# 384) and the iso-surface, VTK's FlyingEdges3D against OpenVDB's volumeToMesh (Debian's libopenvdb-dev).
if(TARGET twosquared::onnx)
  list(APPEND CMAKE_MODULE_PATH /usr/lib/x86_64-linux-gnu/cmake/OpenVDB)
  find_package(OpenVDB REQUIRED)
  twosq_use_library(image3d)
  add_executable(twosq_bench_image_to_3d image_to_3d_bench.cpp)
  target_link_libraries(twosq_bench_image_to_3d PRIVATE twosquared::image3d twosquared::onnx OpenVDB::openvdb)
endif()

# twosq_bench_fidelity: in-betweens against a real animation's true in-between frames (the flamingo wing-flap):
# linear_interpolation, ceres_arap (both in-between modes), velocity_mlp (full, w/o L_s), true and estimated matches.
add_executable(twosq_bench_fidelity fidelity_bench.cpp)
target_link_libraries(twosq_bench_fidelity PRIVATE twosquared::harness twosquared::meshio)
add_dependencies(twosq_bench_fidelity ceres_arap linear_interpolation pcl_descriptors)
foreach(plugin IN ITEMS functional_map velocity_mlp)
  if(TARGET ${plugin})
    add_dependencies(twosq_bench_fidelity ${plugin})
  endif()
endforeach()
