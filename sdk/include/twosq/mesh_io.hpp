// Deprecated: this header moved to twosq/meshio/mesh_io.hpp (the library twosquared::meshio). It forwards there for one
// release.
#pragma once
#warning "twosq/mesh_io.hpp is deprecated: include twosq/meshio/mesh_io.hpp"
#include "twosq/meshio/mesh_io.hpp"
