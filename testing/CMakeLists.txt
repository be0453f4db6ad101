# twosquared::harness — construct any registered stage by name, fixtures with known answers (no GoogleTest; the
# benchmarks use it too). twosquared::testing — the harness plus the GoogleTest conformance suite and error
# helpers (header-only). Both form the `testing` component of the installed package.
add_library(twosq_harness SHARED src/harness.cpp)
target_include_directories(twosq_harness PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include> $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
target_link_libraries(twosq_harness PUBLIC twosquared::sdk twosquared::core)
set_target_properties(twosq_harness PROPERTIES OUTPUT_NAME twosq_testing EXPORT_NAME harness
  VERSION ${PROJECT_VERSION} SOVERSION ${PROJECT_VERSION_MAJOR}.${PROJECT_VERSION_MINOR})
add_library(twosquared::harness ALIAS twosq_harness)
install(TARGETS twosq_harness EXPORT twosquaredTestingTargets LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR})

if(TWOSQ_BUILD_TESTS)
  add_library(twosq_testing INTERFACE)
  target_link_libraries(twosq_testing INTERFACE twosquared::harness GTest::gtest)
  set_target_properties(twosq_testing PROPERTIES EXPORT_NAME testing)
  add_library(twosquared::testing ALIAS twosq_testing)
  install(TARGETS twosq_testing EXPORT twosquaredTestingTargets)
endif()
install(DIRECTORY include/twosq DESTINATION ${CMAKE_INSTALL_INCLUDEDIR} FILES_MATCHING PATTERN "*.hpp")
