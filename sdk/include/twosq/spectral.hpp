// Deprecated: this header moved to twosq/spectral/spectral.hpp (the library twosquared::spectral). It forwards there
// for one release.
#pragma once
#warning "twosq/spectral.hpp is deprecated: include twosq/spectral/spectral.hpp"
#include "twosq/spectral/spectral.hpp"
