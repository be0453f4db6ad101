# twosquared::image — PNG/JPEG in (libpng, libjpeg-turbo; libexif for JPEG orientation), PNG out, foreground masks
# and the recentring image-to-3D models expect.
find_package(PkgConfig REQUIRED)
pkg_check_modules(EXIF REQUIRED IMPORTED_TARGET libexif)
pkg_check_modules(TURBOJPEG REQUIRED IMPORTED_TARGET libturbojpeg)
find_package(PNG REQUIRED)
twosq_library(image EXPORTED SOURCES src/image.cpp PRIVATE stb PNG::PNG PkgConfig::TURBOJPEG PkgConfig::EXIF)
