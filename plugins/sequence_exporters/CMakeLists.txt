twosq_add_plugin(sequence_exporters SOURCES sequence_exporters.cpp LINK twosquared::meshio)
