# The one pattern of twosquared's libraries (libs/<name>/: include/twosq/<name>/*.hpp, src/*.cpp, a CMakeLists.txt
# that calls twosq_library):
#   twosq_library(<name> SOURCES src/a.cpp ... [PUBLIC dep...] [PRIVATE dep...] [EXPORTED])
# makes the shared library twosq_<name> (libtwosq_<name>.so, versioned like the SDK), alias twosquared::<name>,
# headers from its include/ folder. EXPORTED ones are part of the installed SDK (find_package(twosquared) gives
# them; their headers are installed); the others are installed for the plugins that link them at run time only.
#   twosq_use_library(<name>)
# defines libs/<name> on first use: the solver libraries (arap, geodesics, velocity, image3d, simplify) are
# configured only when a plugin or a bench that links them is built. The SDK's toolbox libraries are always defined
# (libs/CMakeLists.txt).
include_guard(GLOBAL)

function(twosq_library name)
  cmake_parse_arguments(ARG "EXPORTED" "" "SOURCES;PUBLIC;PRIVATE" ${ARGN})
  set(target twosq_${name})
  add_library(${target} SHARED ${ARG_SOURCES})
  target_include_directories(${target} PUBLIC $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
                                              $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
  target_link_libraries(${target} PUBLIC twosquared::sdk ${ARG_PUBLIC} PRIVATE ${ARG_PRIVATE})
  set_target_properties(${target} PROPERTIES OUTPUT_NAME ${target} EXPORT_NAME ${name}
    VERSION ${PROJECT_VERSION} SOVERSION ${PROJECT_VERSION_MAJOR}.${PROJECT_VERSION_MINOR})
  add_library(twosquared::${name} ALIAS ${target})
  if(ARG_EXPORTED)
    install(TARGETS ${target} EXPORT twosquaredTargets LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR}
            INCLUDES DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
    install(DIRECTORY include/twosq DESTINATION ${CMAKE_INSTALL_INCLUDEDIR} FILES_MATCHING PATTERN "*.hpp")
  else()
    install(TARGETS ${target} LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR})
  endif()
endfunction()

function(twosq_use_library name)
  if(NOT TARGET twosq_${name})
    add_subdirectory(${PROJECT_SOURCE_DIR}/libs/${name} ${PROJECT_BINARY_DIR}/libs/${name})
  endif()
endfunction()
