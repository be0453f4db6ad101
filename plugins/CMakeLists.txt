# Built-in plugins: each folder is laid out like a third-party plugin (twosq_add_plugin).
add_subdirectory(mesh_file)
add_subdirectory(sequence_exporters)
add_subdirectory(correspondence_file)
add_subdirectory(linear_interpolation)
add_subdirectory(nearest_neighbour)
add_subdirectory(pcl_descriptors)
add_subdirectory(ceres_arap)
