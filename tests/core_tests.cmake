# Golden tests of the core: config parsing, Params, graph validation, plugin loading and the `twosq` CLI.
# Included from tests/CMakeLists.txt. ctest names are prefixed "core." (ctest -R '^core\.').
find_package(nlohmann_json 3 REQUIRED)  # imported in core/ only; tests/ needs its own

# Deliberately broken plugin libraries, one directory each so a case can be put on a search path alone.
set(TWOSQ_BAD_PLUGIN_DIR ${CMAKE_CURRENT_BINARY_DIR}/bad_plugins)
set(TWOSQ_BAD_PLUGIN_TARGETS)
foreach(case bad_abi newer_sdk no_entry dup_a dup_b null_entry small_entry function_entry)
  set(target twosq_test_plugin_${case})
  add_library(${target} MODULE ${CMAKE_CURRENT_SOURCE_DIR}/plugins/${case}.cpp)
  target_link_libraries(${target} PRIVATE twosquared::sdk)
  set_target_properties(${target} PROPERTIES
    PREFIX "" OUTPUT_NAME ${case}
    CXX_VISIBILITY_PRESET hidden VISIBILITY_INLINES_HIDDEN ON
    LIBRARY_OUTPUT_DIRECTORY ${TWOSQ_BAD_PLUGIN_DIR}/${case})
  list(APPEND TWOSQ_BAD_PLUGIN_TARGETS ${target})
endforeach()
# One plugin built twice with another result (rebuilt_1, rebuilt_2: the same name, version and file name).
foreach(scale 1 2)
  add_library(twosq_test_plugin_rebuilt_${scale} MODULE ${CMAKE_CURRENT_SOURCE_DIR}/plugins/rebuilt.cpp)
  target_link_libraries(twosq_test_plugin_rebuilt_${scale} PRIVATE twosquared::sdk)
  target_compile_definitions(twosq_test_plugin_rebuilt_${scale} PRIVATE TWOSQ_TEST_SCALE=${scale})
  set_target_properties(twosq_test_plugin_rebuilt_${scale} PROPERTIES
    PREFIX "" OUTPUT_NAME rebuilt
    CXX_VISIBILITY_PRESET hidden VISIBILITY_INLINES_HIDDEN ON
    LIBRARY_OUTPUT_DIRECTORY ${TWOSQ_BAD_PLUGIN_DIR}/rebuilt_${scale})
  list(APPEND TWOSQ_BAD_PLUGIN_TARGETS twosq_test_plugin_rebuilt_${scale})
endforeach()
math(EXPR _newer_minor "${PROJECT_VERSION_MINOR} + 1")
target_compile_definitions(twosq_test_plugin_newer_sdk PRIVATE
                           TWOSQ_TEST_NEWER_SDK="${PROJECT_VERSION_MAJOR}.${_newer_minor}.0")
set(TWOSQ_BAD_PLUGIN_DEFINITIONS
  TWOSQ_BAD_ABI_LIB="$<TARGET_FILE:twosq_test_plugin_bad_abi>"
  TWOSQ_NEWER_SDK_LIB="$<TARGET_FILE:twosq_test_plugin_newer_sdk>"
  TWOSQ_REBUILT_1_LIB="$<TARGET_FILE:twosq_test_plugin_rebuilt_1>"
  TWOSQ_REBUILT_2_LIB="$<TARGET_FILE:twosq_test_plugin_rebuilt_2>"
  TWOSQ_NO_ENTRY_LIB="$<TARGET_FILE:twosq_test_plugin_no_entry>"
  TWOSQ_DUP_A_LIB="$<TARGET_FILE:twosq_test_plugin_dup_a>"
  TWOSQ_DUP_B_LIB="$<TARGET_FILE:twosq_test_plugin_dup_b>"
  TWOSQ_BAD_ABI_DIR="${TWOSQ_BAD_PLUGIN_DIR}/bad_abi"
  TWOSQ_NO_ENTRY_DIR="${TWOSQ_BAD_PLUGIN_DIR}/no_entry"
  TWOSQ_DUP_A_DIR="${TWOSQ_BAD_PLUGIN_DIR}/dup_a"
  TWOSQ_DUP_B_DIR="${TWOSQ_BAD_PLUGIN_DIR}/dup_b"
  TWOSQ_NULL_ENTRY_LIB="$<TARGET_FILE:twosq_test_plugin_null_entry>"
  TWOSQ_SMALL_ENTRY_LIB="$<TARGET_FILE:twosq_test_plugin_small_entry>"
  TWOSQ_FUNCTION_ENTRY_LIB="$<TARGET_FILE:twosq_test_plugin_function_entry>")
set(TWOSQ_BUILTIN_PLUGIN_TARGETS mesh_file sequence_exporters correspondence_file linear_interpolation)

add_executable(twosq_config_test ${CMAKE_CURRENT_SOURCE_DIR}/config_test.cpp)
target_link_libraries(twosq_config_test PRIVATE twosquared::testing GTest::gtest_main)
gtest_discover_tests(twosq_config_test TEST_PREFIX core.)

add_executable(twosq_params_test ${CMAKE_CURRENT_SOURCE_DIR}/params_test.cpp)
target_link_libraries(twosq_params_test PRIVATE twosquared::testing GTest::gtest_main)
gtest_discover_tests(twosq_params_test TEST_PREFIX core.)

add_executable(twosq_graph_test ${CMAKE_CURRENT_SOURCE_DIR}/graph_test.cpp)
target_link_libraries(twosq_graph_test PRIVATE twosquared::testing GTest::gtest_main)
add_dependencies(twosq_graph_test ${TWOSQ_BUILTIN_PLUGIN_TARGETS})
gtest_discover_tests(twosq_graph_test TEST_PREFIX core.)

add_executable(twosq_runner_test ${CMAKE_CURRENT_SOURCE_DIR}/runner_test.cpp)
target_link_libraries(twosq_runner_test PRIVATE twosquared::testing GTest::gtest_main)
add_dependencies(twosq_runner_test ${TWOSQ_BUILTIN_PLUGIN_TARGETS})
gtest_discover_tests(twosq_runner_test TEST_PREFIX core.)

add_executable(twosq_loader_test ${CMAKE_CURRENT_SOURCE_DIR}/loader_test.cpp)
target_link_libraries(twosq_loader_test PRIVATE twosquared::testing GTest::gtest_main)
target_compile_definitions(twosq_loader_test PRIVATE ${TWOSQ_BAD_PLUGIN_DEFINITIONS} TWOSQ_EXE="$<TARGET_FILE:twosq>")
add_dependencies(twosq_loader_test twosq ${TWOSQ_BAD_PLUGIN_TARGETS} ${TWOSQ_BUILTIN_PLUGIN_TARGETS})
foreach(heavy pcl_descriptors velocity_mlp)  # AGraphLoadsOnlyTheLibrariesItUses checks they stay unloaded
  if(TARGET ${heavy})
    add_dependencies(twosq_loader_test ${heavy})
  endif()
endforeach()
gtest_discover_tests(twosq_loader_test TEST_PREFIX core.)

add_executable(twosq_cli_test ${CMAKE_CURRENT_SOURCE_DIR}/cli_test.cpp)
target_link_libraries(twosq_cli_test PRIVATE twosquared::testing twosquared::meshio nlohmann_json::nlohmann_json GTest::gtest_main)
target_compile_definitions(twosq_cli_test PRIVATE TWOSQ_EXE="$<TARGET_FILE:twosq>" ${TWOSQ_BAD_PLUGIN_DEFINITIONS}
                           TWOSQ_WITH_VIEWER=$<BOOL:${TWOSQ_WITH_VIEWER}>)
add_dependencies(twosq_cli_test twosq ${TWOSQ_BAD_PLUGIN_TARGETS} ${TWOSQ_BUILTIN_PLUGIN_TARGETS})
gtest_discover_tests(twosq_cli_test TEST_PREFIX core.)

# The node cache through the twosq executable: fpfh and nearest_neighbour on the example pair.
twosq_have_plugins(_have_cache_plugins pcl_descriptors nearest_neighbour)
if(_have_cache_plugins)
  add_executable(twosq_cache_test ${CMAKE_CURRENT_SOURCE_DIR}/cache_test.cpp)
  target_link_libraries(twosq_cache_test PRIVATE twosquared::testing nlohmann_json::nlohmann_json GTest::gtest_main)
  target_compile_definitions(twosq_cache_test PRIVATE TWOSQ_EXE="$<TARGET_FILE:twosq>"
                             TWOSQ_SOURCE_DIR="${PROJECT_SOURCE_DIR}" ${TWOSQ_BAD_PLUGIN_DEFINITIONS})
  add_dependencies(twosq_cache_test twosq ${TWOSQ_BUILTIN_PLUGIN_TARGETS} ${TWOSQ_BAD_PLUGIN_TARGETS} pcl_descriptors
                   nearest_neighbour)
  gtest_discover_tests(twosq_cache_test TEST_PREFIX core.)
endif()
