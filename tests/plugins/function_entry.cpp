// A library whose entry symbol is a function, not a PluginInfo object.
extern "C" __attribute__((visibility("default"))) void twosq_plugin_info() {}
