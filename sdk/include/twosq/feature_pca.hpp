// Deprecated: this header moved to twosq/spatial/feature_pca.hpp (the library twosquared::spatial). It forwards there
// for one release.
#pragma once
#warning "twosq/feature_pca.hpp is deprecated: include twosq/spatial/feature_pca.hpp"
#include "twosq/spatial/feature_pca.hpp"
