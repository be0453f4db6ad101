// A shared library that exports a function but no `twosq_plugin` entry point.
extern "C" __attribute__((visibility("default"))) int twosq_not_a_plugin() { return 42; }
