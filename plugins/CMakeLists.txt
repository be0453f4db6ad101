# Built-in plugins: each folder is laid out like a third-party plugin and built by the same twosq_add_plugin,
# against the same twosquared:: targets. Only where they go differs: beside the twosq libraries, in the build
# tree and when installed.
set(TWOSQ_PLUGIN_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/${TWOSQ_PLUGIN_SUBDIR})
set(TWOSQ_PLUGIN_INSTALL_DIRECTORY ${TWOSQ_PLUGIN_SUBDIR})
set(TWOSQ_PLUGIN_INSTALL_RPATH "$ORIGIN/../..")  # <prefix>/lib/twosquared/plugins → <prefix>/lib

foreach(plugin mesh_file sequence_exporters correspondence_file linear_interpolation metrics nearest_neighbour
               pcl_descriptors spectral_descriptors ceres_arap functional_map velocity_mlp diff3f_onnx image_to_3d
               gltf_exporter preview)
  if(TWOSQ_PLUGINS STREQUAL "all" OR plugin IN_LIST TWOSQ_PLUGINS)
    add_subdirectory(${plugin})
  endif()
endforeach()
