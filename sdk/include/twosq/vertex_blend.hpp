// Deprecated: this header moved to twosq/spatial/vertex_blend.hpp (the library twosquared::spatial). It forwards there
// for one release.
#pragma once
#warning "twosq/vertex_blend.hpp is deprecated: include twosq/spatial/vertex_blend.hpp"
#include "twosq/spatial/vertex_blend.hpp"
