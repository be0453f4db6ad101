// Library twosquared::spatial. Dense float products at the BLAS's speed: OpenBLAS's sgemm wherever it serves
// libblas.so.3 (checked at run time; its kernels are chosen for the CPU at load time), Eigen's GEMM otherwise.
// The exact nearest-row search (nearest.hpp) runs its products through the same choice.
#pragma once
#include "twosq/types.hpp"

namespace twosq {

/// Whether cblas_sgemm is OpenBLAS's, and not the reference BLAS (slower than Eigen's GEMM, so not used).
bool blas_is_openblas();

/// op(a) · op(b), op the matrix itself or its transpose (row-major float, any shapes whose inner dimensions
/// agree). OpenBLAS runs on at most `threads` threads, on one inside a parallel region.
FeatureMatrix multiply(const FeatureMatrix& a, bool transpose_a, const FeatureMatrix& b, bool transpose_b,
                       int threads = 1);

}  // namespace twosq
