// Deprecated: this header moved to twosq/render/render.hpp (the library twosquared::render). It forwards there for one
// release.
#pragma once
#warning "twosq/render.hpp is deprecated: include twosq/render/render.hpp"
#include "twosq/render/render.hpp"
