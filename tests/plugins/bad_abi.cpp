// A plugin library built for another ABI: it exports the `twosq_plugin` handshake by hand (not through
// TWOSQ_PLUGIN) with abi_version = TWOSQ_ABI_VERSION + 1. The loader must reject it after reading only
// abi_version, so its register function must never run.
#include <cstdlib>

#include "twosq/plugin.hpp"

namespace {

void must_not_be_called(twosq::Registrar&) { std::abort(); }

const twosq::PluginInfo bad_abi_info = {TWOSQ_ABI_VERSION + 1, TWOSQ_SDK_VERSION, "bad_abi", "0.0.1",
                                        must_not_be_called};

}  // namespace

BOOST_DLL_ALIAS(bad_abi_info, twosq_plugin)
