# twosquared's libraries: one folder each (include/twosq/<name>/, src/, a CMakeLists.txt calling twosq_library;
# cmake/TwosqLibrary.cmake). The toolbox below is part of the installed SDK; the solvers (arap, geodesics,
# velocity, image3d) are defined by the first plugin or bench that calls twosq_use_library for them.
foreach(lib image meshio render spatial spectral onnx)  # in dependency order: meshio and onnx link image
  add_subdirectory(${lib})
endforeach()
