# The ARAP solver and interpolation (arap_system.hpp/.cpp) as a static PIC library: linked by the ceres_arap
# plugin and by velocity_mlp (its `init: arap_interpolation` starts the field from the ARAP trajectory). Included
# by every folder that needs it; defined once.
include_guard(GLOBAL)
find_library(CHOLMOD_LIB cholmod REQUIRED)  # Eigen::CholmodSimplicialLDLT (SuiteSparse, also behind Ceres)
find_path(CHOLMOD_INC cholmod.h PATH_SUFFIXES suitesparse REQUIRED)
find_package(OpenMP REQUIRED)  # the local step

add_library(twosq_arap_core STATIC ${CMAKE_CURRENT_LIST_DIR}/arap_system.cpp)
set_target_properties(twosq_arap_core PROPERTIES POSITION_INDEPENDENT_CODE ON CXX_VISIBILITY_PRESET hidden
                                                 VISIBILITY_INLINES_HIDDEN ON)
target_include_directories(twosq_arap_core PUBLIC ${CMAKE_CURRENT_LIST_DIR} ${CHOLMOD_INC})
target_link_libraries(twosq_arap_core PUBLIC twosquared::sdk ${CHOLMOD_LIB} OpenMP::OpenMP_CXX)
