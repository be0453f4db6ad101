# Core: plugin loading, config parsing, graph validation and running. Not seen by plugins.
find_package(nlohmann_json 3 REQUIRED)

add_library(twosq_core SHARED src/config.cpp src/registry.cpp src/loader.cpp src/graph.cpp src/runner.cpp src/node_cache.cpp src/grid.cpp src/grid_results.cpp)
target_include_directories(twosq_core PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include> $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
target_link_libraries(twosq_core PUBLIC twosquared::sdk
  PRIVATE twosquared::meshio yaml-cpp nlohmann_json::nlohmann_json Boost::headers)
set_target_properties(twosq_core PROPERTIES EXPORT_NAME core
  VERSION ${PROJECT_VERSION} SOVERSION ${PROJECT_VERSION_MAJOR}.${PROJECT_VERSION_MINOR})
add_library(twosquared::core ALIAS twosq_core)

add_executable(twosq cli/main.cpp cli/grid_command.cpp)
target_link_libraries(twosq PRIVATE twosq_core Boost::program_options nlohmann_json::nlohmann_json)

install(TARGETS twosq_core EXPORT twosquaredTargets LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR})
install(TARGETS twosq RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
install(DIRECTORY include/twosq DESTINATION ${CMAKE_INSTALL_INCLUDEDIR} FILES_MATCHING PATTERN "*.hpp")
