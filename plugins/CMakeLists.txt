# Built-in plugins: each folder is laid out like a third-party plugin and built by the same twosq_add_plugin,
# against the same twosquared:: targets. Only where they go differs: beside the twosq libraries, in the build
# tree and when installed.
set(TWOSQ_PLUGIN_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/${TWOSQ_PLUGIN_SUBDIR})
set(TWOSQ_PLUGIN_INSTALL_DIRECTORY ${TWOSQ_PLUGIN_SUBDIR})
set(TWOSQ_PLUGIN_INSTALL_RPATH "$ORIGIN/../..")  # <prefix>/lib/twosquared/plugins → <prefix>/lib

add_subdirectory(mesh_file)
add_subdirectory(sequence_exporters)
add_subdirectory(correspondence_file)
add_subdirectory(linear_interpolation)
add_subdirectory(nearest_neighbour)
add_subdirectory(pcl_descriptors)
add_subdirectory(spectral_descriptors)
add_subdirectory(ceres_arap)
add_subdirectory(functional_map)
add_subdirectory(velocity_mlp)
