# twosquared::spectral — cotangent Laplacian and its eigenbasis (Spectra shift-invert Lanczos on a CHOLMOD
# LDLᵀ), cached per mesh: shared by the spectral descriptors and the functional-map matcher.
find_package(Spectra 1.0 REQUIRED)          # header-only, private
find_library(CHOLMOD_LIB cholmod REQUIRED)  # Eigen::CholmodSimplicialLDLT (SuiteSparse)
find_path(CHOLMOD_INC cholmod.h PATH_SUFFIXES suitesparse REQUIRED)
twosq_library(spectral EXPORTED SOURCES src/spectral.cpp PRIVATE Spectra::Spectra ${CHOLMOD_LIB})
target_include_directories(twosq_spectral PRIVATE ${CHOLMOD_INC})
