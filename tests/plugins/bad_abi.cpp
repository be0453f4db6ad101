// A plugin library built for another ABI: it exports the `twosq_plugin_info` handshake by hand (not through
// TWOSQ_PLUGIN) with abi_version = TWOSQ_ABI_VERSION + 1. The loader must reject it after reading only
// abi_version, so its register function must never run.
#include <cstdlib>

#include "twosq/plugin.hpp"

namespace {
void must_not_be_called(twosq::Registrar&) { std::abort(); }
}  // namespace

extern "C" __attribute__((visibility("default"))) const twosq::PluginInfo twosq_plugin_info = {
    TWOSQ_ABI_VERSION + 1, TWOSQ_SDK_VERSION, "bad_abi", "0.0.1", must_not_be_called};
