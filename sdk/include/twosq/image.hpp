// Deprecated: this header moved to twosq/image/image.hpp (the library twosquared::image). It forwards there for one
// release.
#pragma once
#warning "twosq/image.hpp is deprecated: include twosq/image/image.hpp"
#include "twosq/image/image.hpp"
