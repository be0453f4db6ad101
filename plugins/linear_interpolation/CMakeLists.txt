twosq_add_plugin(linear_interpolation SOURCES linear_interpolation.cpp LINK twosquared::spatial)
