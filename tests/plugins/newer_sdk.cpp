// A plugin library built against a newer SDK minor version than the twosq loading it (TWOSQ_TEST_NEWER_SDK, one
// minor above this build's): its headers may declare what this twosq does not provide, so the loader refuses it
// before its register function runs.
#include <cstdlib>

#include "twosq/plugin.hpp"

namespace {
void must_not_be_called(twosq::Registrar&) { std::abort(); }
}  // namespace

extern "C" __attribute__((visibility("default"))) const twosq::PluginInfo twosq_plugin_info = {
    TWOSQ_ABI_VERSION, TWOSQ_TEST_NEWER_SDK, "newer_sdk", "0.0.1", must_not_be_called};
