# Built-in plugins: each folder is laid out like a third-party plugin and built by the same twosq_add_plugin,
# against the same twosquared:: targets. Only where they go differs: beside the twosq libraries, in the build
# tree and when installed.
set(TWOSQ_PLUGIN_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/${TWOSQ_PLUGIN_SUBDIR})
set(TWOSQ_PLUGIN_INSTALL_DIRECTORY ${TWOSQ_PLUGIN_SUBDIR})
set(TWOSQ_PLUGIN_INSTALL_RPATH "$ORIGIN/../..")  # <prefix>/lib/twosquared/plugins → <prefix>/lib

# The plugins are the folders here with a CMakeLists.txt (found, not listed); TWOSQ_PLUGINS picks some of them.
file(GLOB _entries LIST_DIRECTORIES true RELATIVE ${CMAKE_CURRENT_SOURCE_DIR} ${CMAKE_CURRENT_SOURCE_DIR}/*)
set(TWOSQ_ALL_PLUGINS)
foreach(entry IN LISTS _entries)
  if(IS_DIRECTORY ${CMAKE_CURRENT_SOURCE_DIR}/${entry} AND EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/${entry}/CMakeLists.txt)
    list(APPEND TWOSQ_ALL_PLUGINS ${entry})
  endif()
endforeach()
list(SORT TWOSQ_ALL_PLUGINS)
if(NOT TWOSQ_PLUGINS STREQUAL "all")
  foreach(plugin IN LISTS TWOSQ_PLUGINS)
    if(NOT plugin IN_LIST TWOSQ_ALL_PLUGINS)
      string(REPLACE ";" ", " _accepted "${TWOSQ_ALL_PLUGINS}")
      message(FATAL_ERROR "TWOSQ_PLUGINS names '${plugin}', which is no folder of plugins/ (accepted: all, or a ;-list "
                          "of: ${_accepted})")
    endif()
  endforeach()
endif()
foreach(plugin IN LISTS TWOSQ_ALL_PLUGINS)
  if(TWOSQ_PLUGINS STREQUAL "all" OR plugin IN_LIST TWOSQ_PLUGINS)
    add_subdirectory(${plugin})
  endif()
endforeach()
