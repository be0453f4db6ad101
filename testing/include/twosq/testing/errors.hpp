// Asserting error text in tests: error_text<E>(f) is the what() of the E that f throws.
#pragma once
#include <gtest/gtest.h>

#include <string>

#include "twosq/error.hpp"

namespace twosq::testing {

/// The what() of the E that `f` throws ("" and a test failure if it throws none).
template <class E = Error, class F>
std::string error_text(F&& f) {
  try {
    f();
  } catch (const E& e) {
    return e.what();
  }
  ADD_FAILURE() << "expected an exception, none was thrown";
  return "";
}

}  // namespace twosq::testing
