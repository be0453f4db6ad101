# twosquared::arap — the ARAP system (cotangent weights, a prefactored CHOLMOD LDLᵀ, local/global solves) and the
# as-rigid-as-possible interpolation: the ceres_arap deformer and velocity_mlp's `init: arap_interpolation`.
find_library(CHOLMOD_LIB cholmod REQUIRED)  # Eigen::CholmodSimplicialLDLT (SuiteSparse, also behind Ceres)
find_path(CHOLMOD_INC cholmod.h PATH_SUFFIXES suitesparse REQUIRED)
find_package(OpenMP REQUIRED)  # the local step
twosq_library(arap SOURCES src/arap_system.cpp PUBLIC ${CHOLMOD_LIB} PRIVATE OpenMP::OpenMP_CXX)
target_include_directories(twosq_arap PUBLIC ${CHOLMOD_INC})  # arap_system.hpp holds Eigen's CHOLMOD solver
