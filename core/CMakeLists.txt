# Core: plugin loading, config parsing, graph validation and running. Not seen by plugins.
find_package(nlohmann_json 3 REQUIRED)

add_library(twosq_core SHARED src/config.cpp src/registry.cpp src/loader.cpp src/library_identity.cpp src/graph.cpp src/runner.cpp src/run_directory.cpp src/node_cache.cpp src/grid.cpp src/grid_results.cpp src/grid_execution.cpp src/grid_backends.cpp src/stage_kinds.cpp src/describe.cpp)
target_include_directories(twosq_core PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include> $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
target_link_libraries(twosq_core PUBLIC twosquared::sdk
  PRIVATE twosquared::meshio yaml-cpp nlohmann_json::nlohmann_json Boost::headers)
set_target_properties(twosq_core PROPERTIES EXPORT_NAME core
  VERSION ${PROJECT_VERSION} SOVERSION ${PROJECT_VERSION_MAJOR}.${PROJECT_VERSION_MINOR})
add_library(twosquared::core ALIAS twosq_core)
# twosq_executable(): the bindir relative to the libdir (the build tree mirrors the install layout).
file(RELATIVE_PATH _twosq_lib_to_bin ${CMAKE_INSTALL_FULL_LIBDIR} ${CMAKE_INSTALL_FULL_BINDIR})
target_compile_definitions(twosq_core PRIVATE TWOSQ_LIBDIR_TO_BINDIR="${_twosq_lib_to_bin}")

# The viewer page of `twosq view`: three.js (npm three, which scripts/install-deps puts into third_party/node)
# inlined into cli/viewer/viewer.html at build time, and the page linked into twosq whole (cli/viewer_page.cpp).
if(TWOSQ_WITH_VIEWER)
  set(TWOSQ_THREE_DIR "${PROJECT_SOURCE_DIR}/third_party/node/node_modules/three" CACHE PATH
      "three.js 0.147 (npm three): build/three.min.js and examples/js/")
  if(NOT EXISTS "${TWOSQ_THREE_DIR}/build/three.min.js" OR
     NOT EXISTS "${TWOSQ_THREE_DIR}/examples/js/loaders/GLTFLoader.js")
    message(FATAL_ERROR "three.js not found in TWOSQ_THREE_DIR=${TWOSQ_THREE_DIR} "
                        "(run scripts/install-deps, which installs it there, or configure with -DTWOSQ_WITH_VIEWER=OFF "
                        "to build twosq without the page of twosq view)")
  endif()
  set(_viewer_page "${CMAKE_CURRENT_BINARY_DIR}/viewer.html")
  add_custom_command(OUTPUT "${_viewer_page}"
    COMMAND ${CMAKE_COMMAND} -DTEMPLATE=${CMAKE_CURRENT_SOURCE_DIR}/cli/viewer/viewer.html -DTHREE_DIR=${TWOSQ_THREE_DIR}
            -DOUT=${_viewer_page} -P ${CMAKE_CURRENT_SOURCE_DIR}/cli/viewer/bundle.cmake
    DEPENDS cli/viewer/viewer.html cli/viewer/bundle.cmake "${TWOSQ_THREE_DIR}/build/three.min.js"
            "${TWOSQ_THREE_DIR}/examples/js/loaders/GLTFLoader.js"
            "${TWOSQ_THREE_DIR}/examples/js/controls/OrbitControls.js"
    COMMENT "Bundling the viewer page (three.js inlined)" VERBATIM)
  add_custom_target(twosq_viewer_page DEPENDS "${_viewer_page}")
  set_source_files_properties(cli/viewer_page.cpp PROPERTIES OBJECT_DEPENDS "${_viewer_page}"
                              COMPILE_DEFINITIONS "TWOSQ_VIEWER_PAGE=\"${_viewer_page}\"")
else()
  message(STATUS "twosquared: TWOSQ_WITH_VIEWER=OFF: twosq view is not built in (it says so when called)")
endif()

add_executable(twosq cli/main.cpp cli/grid_command.cpp cli/view_command.cpp cli/viewer_page.cpp)
if(TWOSQ_WITH_VIEWER)
  add_dependencies(twosq twosq_viewer_page)
endif()
find_package(Threads REQUIRED)
target_link_libraries(twosq PRIVATE twosq_core Boost::program_options nlohmann_json::nlohmann_json Threads::Threads)

install(TARGETS twosq_core EXPORT twosquaredTargets LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR})
install(TARGETS twosq RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
install(DIRECTORY include/twosq DESTINATION ${CMAKE_INSTALL_INCLUDEDIR} FILES_MATCHING PATTERN "*.hpp")
