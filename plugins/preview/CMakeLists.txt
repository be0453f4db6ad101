# preview: the sequence rendered with Embree (twosquared::render) into PNGs and a contact sheet.
twosq_add_plugin(preview SOURCES preview.cpp LINK twosquared::render twosquared::image)

if(TWOSQ_BUILD_TESTS)
  add_executable(preview_test tests/preview_test.cpp)
  target_link_libraries(preview_test PRIVATE twosquared::testing twosquared::image GTest::gtest_main)
  add_dependencies(preview_test preview)
  include(GoogleTest)
  gtest_discover_tests(preview_test)
endif()
