find_package(flann REQUIRED)
find_package(PkgConfig REQUIRED)
pkg_check_modules(LZ4 REQUIRED IMPORTED_TARGET liblz4)  # every flann::Index use needs it
twosq_add_plugin(linear_interpolation SOURCES linear_interpolation.cpp LINK flann::flann_cpp PkgConfig::LZ4)
