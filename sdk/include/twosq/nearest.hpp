// Deprecated: this header moved to twosq/spatial/nearest.hpp (the library twosquared::spatial). It forwards there for
// one release.
#pragma once
#warning "twosq/nearest.hpp is deprecated: include twosq/spatial/nearest.hpp"
#include "twosq/spatial/nearest.hpp"
