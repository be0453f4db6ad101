# Mesh files (libs/meshio). The test links stb itself: it encodes and decodes PNG textures.
add_executable(mesh_io_test mesh_io_test.cpp)
target_link_libraries(mesh_io_test PRIVATE twosq_meshio stb GTest::gtest_main)
gtest_discover_tests(mesh_io_test)
