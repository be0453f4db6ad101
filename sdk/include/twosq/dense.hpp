// Deprecated: this header moved to twosq/spatial/dense.hpp (the library twosquared::spatial). It forwards there for one
// release.
#pragma once
#warning "twosq/dense.hpp is deprecated: include twosq/spatial/dense.hpp"
#include "twosq/spatial/dense.hpp"
