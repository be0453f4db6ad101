// A library whose entry symbol `twosq_plugin_info` is an absolute symbol at address 0: reading it as a
// PluginInfo would dereference a null pointer.
__asm__(".globl twosq_plugin_info\n.set twosq_plugin_info, 0\n");
