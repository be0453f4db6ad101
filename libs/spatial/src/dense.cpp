#include "twosq/spatial/dense.hpp"

#include <dlfcn.h>
#include <omp.h>

#include <algorithm>
#include <limits>
#include <string>

#include "twosq/error.hpp"

extern "C" {
#include <cblas.h>  // Debian's header declares the functions without extern "C"
}

namespace twosq {

/// libblas.so.3 is the alternative libopenblas0 installs (kernels chosen for the CPU at run time, AVX-512 where there
/// is one) or the reference BLAS. Looked up in the library that holds cblas_sgemm and its dependencies, so that it also
/// holds where this library was loaded into a local scope (a plugin dlopen'ed with RTLD_LOCAL), out of RTLD_DEFAULT's
/// reach.
bool blas_is_openblas() {
  static const bool openblas = [] {
    Dl_info info{};
    if (!dladdr(reinterpret_cast<void*>(&cblas_sgemm), &info) || !info.dli_fname) return false;
    void* library = dlopen(info.dli_fname, RTLD_LAZY | RTLD_NOLOAD);
    if (!library) return false;
    const bool found = dlsym(library, "openblas_get_config") != nullptr;
    dlclose(library);
    return found;
  }();
  return openblas;
}

FeatureMatrix multiply(const FeatureMatrix& a, bool transpose_a, const FeatureMatrix& b, bool transpose_b,
                       int threads) {
  const Index m = transpose_a ? a.cols() : a.rows(), k = transpose_a ? a.rows() : a.cols();
  const Index kb = transpose_b ? b.cols() : b.rows(), n = transpose_b ? b.rows() : b.cols();
  if (k != kb)
    throw InputError("dense product: " + std::to_string(m) + "x" + std::to_string(k) + " times " + std::to_string(kb) +
                     "x" + std::to_string(n) + " (the inner dimensions differ)");
  FeatureMatrix c(m, n);
  if (m == 0 || n == 0) return c;
  constexpr Index int_max = std::numeric_limits<int>::max();
  if (k == 0) {
    c.setZero();
  } else if (blas_is_openblas() && std::max({m, n, k, a.cols(), b.cols()}) < int_max) {
    // OpenBLAS (OpenMP build) runs as many threads as omp_get_max_threads() outside a parallel region.
    const int saved = omp_get_max_threads();
    omp_set_num_threads(std::max(1, threads));
    cblas_sgemm(CblasRowMajor, transpose_a ? CblasTrans : CblasNoTrans, transpose_b ? CblasTrans : CblasNoTrans, int(m),
                int(n), int(k), 1.0f, a.data(), int(a.cols()), b.data(), int(b.cols()), 0.0f, c.data(), int(n));
    omp_set_num_threads(saved);
  } else if (transpose_a && transpose_b) {
    c.noalias() = a.transpose() * b.transpose();
  } else if (transpose_a) {
    c.noalias() = a.transpose() * b;
  } else if (transpose_b) {
    c.noalias() = a * b.transpose();
  } else {
    c.noalias() = a * b;
  }
  return c;
}

}  // namespace twosq
