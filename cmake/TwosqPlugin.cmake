# twosq_add_plugin(<target> SOURCES <src>... [LINK <lib>...])
#
# Builds a twosquared plugin: a MODULE library with hidden visibility, linked to the SDK, named
# twosq_<target>.so and placed where `twosq` finds it (the build tree's lib/twosquared/plugins when built
# inside twosquared; the current build directory's plugins/ otherwise, for TWOSQ_PLUGIN_PATH).
# Third-party plugins get this function from find_package(twosquared).
function(twosq_add_plugin target)
  cmake_parse_arguments(ARG "" "" "SOURCES;LINK" ${ARGN})
  if(NOT ARG_SOURCES)
    message(FATAL_ERROR "twosq_add_plugin(${target}): SOURCES is required")
  endif()
  add_library(${target} MODULE ${ARG_SOURCES})
  if(TARGET twosq_sdk)
    set(_sdk twosq_sdk)
    set(_dir ${CMAKE_BINARY_DIR}/${TWOSQ_PLUGIN_SUBDIR})
  else()
    set(_sdk twosquared::sdk)
    set(_dir ${CMAKE_CURRENT_BINARY_DIR}/plugins)
  endif()
  target_link_libraries(${target} PRIVATE ${_sdk} ${ARG_LINK})
  set_target_properties(${target} PROPERTIES
    PREFIX "" OUTPUT_NAME "twosq_${target}"
    CXX_VISIBILITY_PRESET hidden VISIBILITY_INLINES_HIDDEN ON
    LIBRARY_OUTPUT_DIRECTORY ${_dir})
  if(TARGET twosq_sdk)
    # Installed into <prefix>/lib/twosquared/plugins: the SDK libraries are two levels up.
    set_target_properties(${target} PROPERTIES INSTALL_RPATH "$ORIGIN/../..")
    install(TARGETS ${target} LIBRARY DESTINATION ${TWOSQ_PLUGIN_SUBDIR})
  endif()
endfunction()
