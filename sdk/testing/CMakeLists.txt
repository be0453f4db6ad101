# twosquared::testing — the stage harness and conformance suite (links core to load plugins as twosq does).
add_library(twosq_testing SHARED src/harness.cpp)
target_include_directories(twosq_testing PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include> $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
target_link_libraries(twosq_testing PUBLIC twosq_sdk twosq_core)
target_link_libraries(twosq_testing INTERFACE GTest::gtest)  # the suite is header-only (TEST_P in conformance.hpp)
set_target_properties(twosq_testing PROPERTIES EXPORT_NAME testing
  VERSION ${PROJECT_VERSION} SOVERSION ${PROJECT_VERSION_MAJOR}.${PROJECT_VERSION_MINOR})
install(TARGETS twosq_testing EXPORT twosquaredTargets LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR})
install(DIRECTORY include/twosq DESTINATION ${CMAKE_INSTALL_INCLUDEDIR} FILES_MATCHING PATTERN "*.hpp")
