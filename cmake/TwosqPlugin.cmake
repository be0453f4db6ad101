# twosq_add_plugin(<target> SOURCES <src>... [LINK <lib>...])
#
# Builds a twosquared plugin: a MODULE library with hidden visibility, linked to twosquared::sdk (and LINK),
# named twosq_<target>.so. The same function builds twosquared's own plugins and third-party ones, from an
# installed twosquared (find_package) or one added with add_subdirectory / FetchContent. Variables read:
#   TWOSQ_PLUGIN_OUTPUT_DIRECTORY   where the library is written (default: <current binary dir>/plugins; put that
#                                   folder on TWOSQ_PLUGIN_PATH)
#   TWOSQ_PLUGIN_INSTALL_DIRECTORY  if set, `cmake --install` puts the library there (with
#                                   TWOSQ_PLUGIN_INSTALL_RPATH as its RPATH when set)
function(twosq_add_plugin target)
  cmake_parse_arguments(ARG "" "" "SOURCES;LINK" ${ARGN})
  if(NOT ARG_SOURCES)
    message(FATAL_ERROR "twosq_add_plugin(${target}): SOURCES is required")
  endif()
  if(NOT TARGET twosquared::sdk)
    message(FATAL_ERROR "twosq_add_plugin(${target}): no twosquared::sdk target; find_package(twosquared) or "
                        "add_subdirectory(<twosquared>) first")
  endif()
  if(DEFINED TWOSQ_PLUGIN_OUTPUT_DIRECTORY)
    set(_dir ${TWOSQ_PLUGIN_OUTPUT_DIRECTORY})
  else()
    set(_dir ${CMAKE_CURRENT_BINARY_DIR}/plugins)
  endif()
  add_library(${target} MODULE ${ARG_SOURCES})
  target_link_libraries(${target} PRIVATE twosquared::sdk ${ARG_LINK})
  set_target_properties(${target} PROPERTIES
    PREFIX "" OUTPUT_NAME "twosq_${target}"
    CXX_VISIBILITY_PRESET hidden VISIBILITY_INLINES_HIDDEN ON
    LIBRARY_OUTPUT_DIRECTORY ${_dir})
  if(DEFINED TWOSQ_PLUGIN_INSTALL_DIRECTORY)
    if(DEFINED TWOSQ_PLUGIN_INSTALL_RPATH)
      set_target_properties(${target} PROPERTIES INSTALL_RPATH "${TWOSQ_PLUGIN_INSTALL_RPATH}")
    endif()
    install(TARGETS ${target} LIBRARY DESTINATION ${TWOSQ_PLUGIN_INSTALL_DIRECTORY})
  endif()
endfunction()
