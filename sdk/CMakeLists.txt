# The SDK: installed headers plus small shared libraries. Plugins link only these (as twosquared::<name>, the
# names an installed or add_subdirectory'd twosquared gives).
set(TWOSQ_ABI_VERSION 4)
configure_file(include/twosq/version.hpp.in ${CMAKE_CURRENT_BINARY_DIR}/include/twosq/version.hpp @ONLY)

function(twosq_sdk_library target export_name)
  set_target_properties(${target} PROPERTIES OUTPUT_NAME ${target} EXPORT_NAME ${export_name}
    VERSION ${PROJECT_VERSION} SOVERSION ${PROJECT_VERSION_MAJOR}.${PROJECT_VERSION_MINOR})
  add_library(twosquared::${export_name} ALIAS ${target})
endfunction()

# twosquared::sdk — data types, stage interfaces, options and Params, errors, file formats, plugin handshake,
# geometry and the shared rules (length units, scale guard).
add_library(twosq_sdk SHARED
  src/error.cpp src/config_node.cpp src/params.cpp src/types.cpp src/stage.cpp src/io.cpp src/geometry.cpp
  src/format.cpp src/resources.cpp src/feature_pca.cpp)
target_include_directories(twosq_sdk PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
  $<BUILD_INTERFACE:${CMAKE_CURRENT_BINARY_DIR}/include>
  $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
target_link_libraries(twosq_sdk PUBLIC Eigen3::Eigen)
target_compile_features(twosq_sdk PUBLIC cxx_std_20)  # the headers use concepts: every user compiles as C++20
twosq_sdk_library(twosq_sdk sdk)

# twosquared::image — PNG/JPEG in (libpng, libjpeg-turbo; libexif for JPEG orientation), PNG out, foreground masks and the
# recentring image-to-3D models expect.
find_package(PkgConfig REQUIRED)
pkg_check_modules(EXIF REQUIRED IMPORTED_TARGET libexif)
pkg_check_modules(TURBOJPEG REQUIRED IMPORTED_TARGET libturbojpeg)
find_package(PNG REQUIRED)
add_library(twosq_image SHARED src/image.cpp)
target_link_libraries(twosq_image PUBLIC twosquared::sdk PRIVATE stb PNG::PNG PkgConfig::TURBOJPEG PkgConfig::EXIF)
twosq_sdk_library(twosq_image image)

# twosquared::meshio — mesh files via OpenMesh (OBJ/PLY/OFF/STL) and tinygltf (glTF/GLB), one reader/writer per
# format behind one registry.
find_package(TinyGLTF REQUIRED)  # Debian ships the implementation (with stb_image) as libtinygltf.so
add_library(twosq_meshio SHARED src/mesh_io.cpp src/mesh_io_openmesh.cpp src/mesh_io_gltf.cpp src/mesh_io_obj.cpp)
# stb: stb_image_write for OBJ textures (libstb.so, which libtinygltf also uses).
target_link_libraries(twosq_meshio PUBLIC twosquared::sdk PRIVATE twosq_image OpenMeshCore TinyGLTF::TinyGLTF stb)
twosq_sdk_library(twosq_meshio meshio)

# twosquared::render — Embree renders of a mesh from many cameras (hit triangle, barycentrics, depth, normals,
# shading): multi-view descriptors, example images, previews.
find_package(embree 3.13 REQUIRED)
find_package(OpenMP REQUIRED)
add_library(twosq_render SHARED src/render.cpp)
target_link_libraries(twosq_render PUBLIC twosquared::sdk PRIVATE embree OpenMP::OpenMP_CXX)
twosq_sdk_library(twosq_render render)

# twosquared::spatial — nearest-row and nearest-point search (exact GEMM, FLANN), dense float products (OpenBLAS or
# Eigen), vertex blending and the closed-loop check, shared by plugins.
find_package(flann REQUIRED)
find_package(PkgConfig REQUIRED)
pkg_check_modules(LZ4 REQUIRED IMPORTED_TARGET liblz4)  # every flann::Index use needs it
find_package(OpenMP REQUIRED)  # the exact search's blocks; FLANN's multi-core search
# The exact search's GEMMs: cblas_sgemm from libblas.so.3 (libblas-dev's link name, not FindBLAS, which would pick
# a vendor's own library): OpenBLAS wherever libopenblas0 holds that alternative, checked at run time (nearest.cpp).
find_library(TWOSQ_BLAS_LIB NAMES blas REQUIRED)
find_path(TWOSQ_CBLAS_INC cblas.h PATH_SUFFIXES x86_64-linux-gnu REQUIRED)
add_library(twosq_spatial SHARED src/nearest.cpp src/dense.cpp src/vertex_blend.cpp src/closed_loop.cpp)
target_link_libraries(twosq_spatial PUBLIC twosquared::sdk PRIVATE flann::flann_cpp PkgConfig::LZ4 OpenMP::OpenMP_CXX
                                                                   ${TWOSQ_BLAS_LIB} ${CMAKE_DL_LIBS})
target_include_directories(twosq_spatial PRIVATE ${TWOSQ_CBLAS_INC})
# The argmin's CPU-specific clones (AVX-512, AVX2, SSE2) compute the same values: no fused multiply-adds. Clang
# without optimisation (-O0/-O1) reports its `omp simd` loops as not vectorised; that is expected there.
set_source_files_properties(src/nearest.cpp PROPERTIES COMPILE_OPTIONS
                            "-ffp-contract=off;$<$<CXX_COMPILER_ID:Clang>:-Wno-pass-failed>")
twosq_sdk_library(twosq_spatial spatial)

# twosquared::spectral — cotangent Laplacian and its eigenbasis (Spectra shift-invert Lanczos on a CHOLMOD
# LDLᵀ), cached per mesh: shared by the spectral descriptors and the functional-map matcher.
find_package(Spectra 1.0 REQUIRED)          # header-only, private
find_library(CHOLMOD_LIB cholmod REQUIRED)  # Eigen::CholmodSimplicialLDLT (SuiteSparse)
find_path(CHOLMOD_INC cholmod.h PATH_SUFFIXES suitesparse REQUIRED)
add_library(twosq_spectral SHARED src/spectral.cpp)
target_link_libraries(twosq_spectral PUBLIC twosquared::sdk PRIVATE Spectra::Spectra ${CHOLMOD_LIB})
target_include_directories(twosq_spectral PRIVATE ${CHOLMOD_INC})
twosq_sdk_library(twosq_spectral spectral)

# twosquared::onnx — model cards and checked ONNX Runtime sessions for plugins that run pretrained networks.
# ONNX Runtime is the prebuilt library scripts/install-deps unpacks; its .so is symbol-versioned, so the one linked
# is the one installed beside the SDK.
set(TWOSQ_ONNXRUNTIME_DIR "${PROJECT_SOURCE_DIR}/third_party/onnxruntime" CACHE PATH
    "ONNX Runtime: lib/libonnxruntime.so.1 and include/onnxruntime_cxx_api.h")
if(NOT EXISTS "${TWOSQ_ONNXRUNTIME_DIR}/lib/libonnxruntime.so.1" OR
   NOT EXISTS "${TWOSQ_ONNXRUNTIME_DIR}/include/onnxruntime_cxx_api.h")
  message(FATAL_ERROR "ONNX Runtime not found in TWOSQ_ONNXRUNTIME_DIR=${TWOSQ_ONNXRUNTIME_DIR} "
                      "(run scripts/install-deps, which unpacks it there)")
endif()
add_library(twosq_onnxruntime SHARED IMPORTED)
set_target_properties(twosq_onnxruntime PROPERTIES
  IMPORTED_LOCATION "${TWOSQ_ONNXRUNTIME_DIR}/lib/libonnxruntime.so.1" IMPORTED_SONAME "libonnxruntime.so.1"
  INTERFACE_INCLUDE_DIRECTORIES "${TWOSQ_ONNXRUNTIME_DIR}/include")
add_library(twosq_onnx SHARED src/onnx.cpp)
target_link_libraries(twosq_onnx PUBLIC twosquared::sdk twosquared::image PRIVATE twosq_onnxruntime yaml-cpp)
twosq_sdk_library(twosq_onnx onnx)
install(FILES "${TWOSQ_ONNXRUNTIME_DIR}/lib/libonnxruntime.so.1" DESTINATION ${CMAKE_INSTALL_LIBDIR})

install(TARGETS twosq_sdk twosq_meshio twosq_image twosq_render twosq_spatial twosq_spectral twosq_onnx EXPORT twosquaredTargets
  LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR} INCLUDES DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
install(DIRECTORY include/twosq DESTINATION ${CMAKE_INSTALL_INCLUDEDIR} FILES_MATCHING PATTERN "*.hpp")
install(FILES ${CMAKE_CURRENT_BINARY_DIR}/include/twosq/version.hpp DESTINATION ${CMAKE_INSTALL_INCLUDEDIR}/twosq)
