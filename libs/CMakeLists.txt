# twosquared's libraries: one folder each (include/twosq/<name>/, src/, a CMakeLists.txt calling twosq_library;
# cmake/TwosqLibrary.cmake). The toolbox below is part of the installed SDK; the solvers (arap, geodesics,
# velocity, image3d, simplify) are defined by the first plugin or bench that calls twosq_use_library for them.
set(_toolbox image meshio render spatial spectral)  # in dependency order: meshio and onnx link image
if(TWOSQ_WITH_ONNX)
  list(APPEND _toolbox onnx)
else()
  message(STATUS "twosquared: TWOSQ_WITH_ONNX=OFF: twosquared::onnx and the plugins that need it (diff3f_onnx, "
                 "image_to_3d) are not built")
endif()
foreach(lib IN LISTS _toolbox)
  add_subdirectory(${lib})
endforeach()
