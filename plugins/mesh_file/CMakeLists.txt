twosq_add_plugin(mesh_file SOURCES mesh_file.cpp LINK twosquared::meshio)
