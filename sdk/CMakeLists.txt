# The SDK: installed headers plus small shared libraries. Plugins link only these.
set(TWOSQ_ABI_VERSION 1)
configure_file(include/twosq/version.hpp.in ${CMAKE_CURRENT_BINARY_DIR}/include/twosq/version.hpp @ONLY)

# twosquared::sdk — data types, stage interfaces, Params, errors, file formats, plugin handshake.
add_library(twosq_sdk SHARED
  src/error.cpp src/config_node.cpp src/params.cpp src/types.cpp src/stage.cpp src/io.cpp src/geometry.cpp
  src/format.cpp)
target_include_directories(twosq_sdk PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
  $<BUILD_INTERFACE:${CMAKE_CURRENT_BINARY_DIR}/include>
  $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
target_link_libraries(twosq_sdk PUBLIC Eigen3::Eigen Boost::headers)
target_compile_definitions(twosq_sdk PUBLIC BOOST_DLL_USE_STD_FS)
set_target_properties(twosq_sdk PROPERTIES OUTPUT_NAME twosq_sdk EXPORT_NAME sdk
  VERSION ${PROJECT_VERSION} SOVERSION ${PROJECT_VERSION_MAJOR}.${PROJECT_VERSION_MINOR})

# twosquared::meshio — mesh files via OpenMesh (OBJ/PLY/OFF/STL) and tinygltf (glTF/GLB), one reader/writer per
# format behind one registry.
add_library(twosq_meshio SHARED src/mesh_io.cpp src/mesh_io_openmesh.cpp src/mesh_io_gltf.cpp src/mesh_io_obj.cpp)
find_package(TinyGLTF REQUIRED)  # Debian ships the implementation (with stb_image) as libtinygltf.so
# stb: stb_image_write for OBJ textures (libstb.so, which libtinygltf also uses).
target_link_libraries(twosq_meshio PUBLIC twosq_sdk PRIVATE OpenMeshCore TinyGLTF::TinyGLTF stb)
set_target_properties(twosq_meshio PROPERTIES OUTPUT_NAME twosq_meshio EXPORT_NAME meshio
  VERSION ${PROJECT_VERSION} SOVERSION ${PROJECT_VERSION_MAJOR}.${PROJECT_VERSION_MINOR})

# twosquared::spatial — nearest-vertex queries (FLANN) and the closed-loop check, shared by plugins.
find_package(flann REQUIRED)
find_package(PkgConfig REQUIRED)
pkg_check_modules(LZ4 REQUIRED IMPORTED_TARGET liblz4)  # every flann::Index use needs it
add_library(twosq_spatial SHARED src/vertex_blend.cpp src/closed_loop.cpp)
target_link_libraries(twosq_spatial PUBLIC twosq_sdk PRIVATE flann::flann_cpp PkgConfig::LZ4)
set_target_properties(twosq_spatial PROPERTIES OUTPUT_NAME twosq_spatial EXPORT_NAME spatial
  VERSION ${PROJECT_VERSION} SOVERSION ${PROJECT_VERSION_MAJOR}.${PROJECT_VERSION_MINOR})

# twosquared::spectral — cotangent Laplacian and its eigenbasis (Spectra shift-invert Lanczos on a CHOLMOD
# LDLᵀ), cached per mesh: shared by the spectral descriptors and the functional-map matcher.
find_package(Spectra 1.0 REQUIRED)          # header-only, private
find_library(CHOLMOD_LIB cholmod REQUIRED)  # Eigen::CholmodSimplicialLDLT (SuiteSparse)
find_path(CHOLMOD_INC cholmod.h PATH_SUFFIXES suitesparse REQUIRED)
add_library(twosq_spectral SHARED src/spectral.cpp)
target_link_libraries(twosq_spectral PUBLIC twosq_sdk PRIVATE Spectra::Spectra ${CHOLMOD_LIB})
target_include_directories(twosq_spectral PRIVATE ${CHOLMOD_INC})
set_target_properties(twosq_spectral PROPERTIES OUTPUT_NAME twosq_spectral EXPORT_NAME spectral
  VERSION ${PROJECT_VERSION} SOVERSION ${PROJECT_VERSION_MAJOR}.${PROJECT_VERSION_MINOR})

install(TARGETS twosq_sdk twosq_meshio twosq_spatial twosq_spectral EXPORT twosquaredTargets
  LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR} INCLUDES DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
install(DIRECTORY include/twosq DESTINATION ${CMAKE_INSTALL_INCLUDEDIR} FILES_MATCHING PATTERN "*.hpp")
install(FILES ${CMAKE_CURRENT_BINARY_DIR}/include/twosq/version.hpp DESTINATION ${CMAKE_INSTALL_INCLUDEDIR}/twosq)
