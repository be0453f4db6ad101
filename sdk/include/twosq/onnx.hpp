// Deprecated: this header moved to twosq/onnx/onnx.hpp (the library twosquared::onnx). It forwards there for one
// release.
#pragma once
#warning "twosq/onnx.hpp is deprecated: include twosq/onnx/onnx.hpp"
#include "twosq/onnx/onnx.hpp"
