# The SDK: the plugin contract (handshake, stage interfaces, options and Params, types, errors, the config node and
# its YAML reader, run-directory I/O) in libtwosq_sdk and installed headers. The toolbox libraries plugins also
# link (mesh I/O, images, rendering, search, spectral, ONNX) are in libs/.
set(TWOSQ_ABI_VERSION 4)
configure_file(include/twosq/version.hpp.in ${CMAKE_CURRENT_BINARY_DIR}/include/twosq/version.hpp @ONLY)

# twosquared::sdk — data types, stage interfaces, options and Params, errors, file formats, plugin handshake,
# geometry and the shared rules (length units, scale guard).
add_library(twosq_sdk SHARED
  src/error.cpp src/config_node.cpp src/params.cpp src/types.cpp src/stage.cpp src/io.cpp src/geometry.cpp
  src/format.cpp src/resources.cpp src/yaml.cpp)
target_include_directories(twosq_sdk PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
  $<BUILD_INTERFACE:${CMAKE_CURRENT_BINARY_DIR}/include>
  $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
find_package(yaml-cpp REQUIRED)
target_link_libraries(twosq_sdk PUBLIC Eigen3::Eigen PRIVATE yaml-cpp)
target_compile_features(twosq_sdk PUBLIC cxx_std_20)  # the headers use concepts: every user compiles as C++20
set_target_properties(twosq_sdk PROPERTIES OUTPUT_NAME twosq_sdk EXPORT_NAME sdk VERSION ${PROJECT_VERSION}
                                           SOVERSION ${PROJECT_VERSION_MAJOR}.${PROJECT_VERSION_MINOR})
add_library(twosquared::sdk ALIAS twosq_sdk)

install(TARGETS twosq_sdk EXPORT twosquaredTargets
  LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR} INCLUDES DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
install(DIRECTORY include/twosq DESTINATION ${CMAKE_INSTALL_INCLUDEDIR} FILES_MATCHING PATTERN "*.hpp")
install(FILES ${CMAKE_CURRENT_BINARY_DIR}/include/twosq/version.hpp DESTINATION ${CMAKE_INSTALL_INCLUDEDIR}/twosq)
