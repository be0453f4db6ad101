// Deprecated: this header moved to twosq/spatial/closed_loop.hpp (the library twosquared::spatial). It forwards there
// for one release.
#pragma once
#warning "twosq/closed_loop.hpp is deprecated: include twosq/spatial/closed_loop.hpp"
#include "twosq/spatial/closed_loop.hpp"
