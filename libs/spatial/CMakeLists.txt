# twosquared::spatial — nearest-row and nearest-point search (exact GEMM, FLANN), dense float products (OpenBLAS or
# Eigen), vertex blending, the closed-loop check and the joint PCA of two feature sets, shared by plugins.
find_package(flann REQUIRED)
find_package(PkgConfig REQUIRED)
pkg_check_modules(LZ4 REQUIRED IMPORTED_TARGET liblz4)  # every flann::Index use needs it
find_package(OpenMP REQUIRED)  # the exact search's blocks; FLANN's multi-core search
# The exact search's GEMMs: cblas_sgemm from libblas.so.3 (libblas-dev's link name, not FindBLAS, which would pick
# a vendor's own library): OpenBLAS wherever libopenblas0 holds that alternative, checked at run time (nearest.cpp).
find_library(TWOSQ_BLAS_LIB NAMES blas REQUIRED)
find_path(TWOSQ_CBLAS_INC cblas.h PATH_SUFFIXES x86_64-linux-gnu REQUIRED)
twosq_library(spatial EXPORTED SOURCES src/nearest.cpp src/dense.cpp src/vertex_blend.cpp src/closed_loop.cpp
              src/feature_pca.cpp
              PRIVATE flann::flann_cpp PkgConfig::LZ4 OpenMP::OpenMP_CXX ${TWOSQ_BLAS_LIB} ${CMAKE_DL_LIBS})
target_include_directories(twosq_spatial PRIVATE ${TWOSQ_CBLAS_INC})
# The argmin's CPU-specific clones (AVX-512, AVX2, SSE2) compute the same values: no fused multiply-adds. Clang
# without optimisation (-O0/-O1) reports its `omp simd` loops as not vectorised; that is expected there.
set_source_files_properties(src/nearest.cpp PROPERTIES COMPILE_OPTIONS
                            "-ffp-contract=off;$<$<CXX_COMPILER_ID:Clang>:-Wno-pass-failed>")
