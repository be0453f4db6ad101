# The Python package `twosquared`: python/twosquared (the API, its stubs) over the extension twosquared._core
# (src/module.cpp), which links the libraries the twosq CLI uses. Built into <build>/python/twosquared, so
# PYTHONPATH=<build>/python imports it from the build tree; `cmake --install` puts it into the interpreter's site
# directory under the install prefix (python/site_dir.py), its RPATH pointing at the prefix's libraries.
pybind11_add_module(twosq_python MODULE NO_EXTRAS src/module.cpp)  # NO_EXTRAS: no LTO (as the libraries)
target_link_libraries(twosq_python PRIVATE twosquared::core twosquared::sdk twosquared::meshio)
set(TWOSQ_PYTHON_DIR ${PROJECT_BINARY_DIR}/python/twosquared)
set_target_properties(twosq_python PROPERTIES OUTPUT_NAME _core LIBRARY_OUTPUT_DIRECTORY ${TWOSQ_PYTHON_DIR})

set(_py_files __init__.py __init__.pyi _core.pyi py.typed)
set(_py_outputs)
foreach(f ${_py_files})
  add_custom_command(OUTPUT ${TWOSQ_PYTHON_DIR}/${f}
    COMMAND ${CMAKE_COMMAND} -E copy_if_different ${CMAKE_CURRENT_SOURCE_DIR}/twosquared/${f} ${TWOSQ_PYTHON_DIR}/${f}
    DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/twosquared/${f})
  list(APPEND _py_outputs ${TWOSQ_PYTHON_DIR}/${f})
endforeach()
add_custom_target(twosq_python_files ALL DEPENDS ${_py_outputs})
add_dependencies(twosq_python twosq_python_files)

list(TRANSFORM _py_files PREPEND ${CMAKE_CURRENT_SOURCE_DIR}/twosquared/)
install(CODE "
  execute_process(COMMAND ${Python3_EXECUTABLE} ${CMAKE_CURRENT_SOURCE_DIR}/site_dir.py \"\${CMAKE_INSTALL_PREFIX}\"
                  OUTPUT_VARIABLE _site OUTPUT_STRIP_TRAILING_WHITESPACE RESULT_VARIABLE _rc)
  if(NOT _rc EQUAL 0 OR _site STREQUAL \"\")
    message(FATAL_ERROR \"twosquared: cannot find the Python site directory under \${CMAKE_INSTALL_PREFIX}\")
  endif()
  file(INSTALL DESTINATION \"\${_site}/twosquared\" TYPE FILE FILES ${_py_files} \"$<TARGET_FILE:twosq_python>\")
  file(RELATIVE_PATH _rpath \"\${_site}/twosquared\" \"\${CMAKE_INSTALL_PREFIX}/${CMAKE_INSTALL_LIBDIR}\")
  file(RPATH_SET FILE \"\${_site}/twosquared/$<TARGET_FILE_NAME:twosq_python>\" NEW_RPATH \"\\\$ORIGIN/\${_rpath}\")
  message(STATUS \"twosquared: the Python package is in \${_site}/twosquared\")
")

if(TWOSQ_BUILD_TESTS)
  # The pytest suite (tests/), against the package in the build tree and the plugins beside it.
  add_test(NAME python COMMAND ${Python3_EXECUTABLE} -m pytest -q -p no:cacheprovider ${CMAKE_CURRENT_SOURCE_DIR}/tests)
  set_tests_properties(python PROPERTIES
    ENVIRONMENT "PYTHONPATH=${PROJECT_BINARY_DIR}/python;TWOSQ_SOURCE_DIR=${PROJECT_SOURCE_DIR};TWOSQ_REGISTRY_CACHE=;PYTHONDONTWRITEBYTECODE=1"
    TIMEOUT 900)
endif()
