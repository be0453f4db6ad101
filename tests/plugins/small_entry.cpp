// A library whose entry symbol is a 4-byte object holding the right ABI version: a loader that trusted the
// name would read a PluginInfo past the end of it.
#include <cstdint>

#include "twosq/version.hpp"

extern "C" __attribute__((visibility("default"))) const std::uint32_t twosq_plugin_info = TWOSQ_ABI_VERSION;
