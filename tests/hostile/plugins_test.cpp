// Hostile plugin paths: libraries that are truncated, empty, not ELF, FIFOs, or export a broken entry point;
// missing search path entries. A bad library found in a directory is skipped with a warning naming it; named
// on TWOSQ_PLUGIN_PATH it is an error (exit 2). Nothing crashes (a truncated library used to fault in dlopen).
#include <sys/stat.h>

#include "hostile.hpp"

namespace twosq::hostile {
namespace {

class Plugins : public Hostile {
 protected:
  fs::path plugins() const {
    fs::create_directories(dir_ / "plugins");
    return dir_ / "plugins";
  }
  /// The first `bytes` of a real plugin library.
  fs::path truncated(std::uintmax_t bytes) const {
    const fs::path real = fs::path(TWOSQ_PLUGIN_DIR) / "twosq_mesh_file.so";
    std::ifstream in(real, std::ios::binary);
    std::string head(bytes, '\0');
    in.read(head.data(), std::streamsize(bytes));
    std::ofstream(plugins() / "truncated.so", std::ios::binary) << head;
    return plugins() / "truncated.so";
  }
};

TEST_F(Plugins, ATruncatedLibraryIsSkippedInADirectoryAndAnErrorWhenNamed) {
  const fs::path library = truncated(30000);
  const Result listed = twosq("plugins", "TWOSQ_PLUGIN_PATH=" + quote(plugins().string()));
  EXPECT_EQ(listed.code, 0) << listed.err;
  EXPECT_EQ(
      listed.err.rfind("twosq: warning: " + library.string() + ": cannot load plugin: truncated (30000 bytes; ", 0), 0u)
      << listed.err;
  EXPECT_NE(listed.out.find("generator mesh_file"), std::string::npos) << "the built-in plugins are still listed";
  const Result named = twosq("plugins", "TWOSQ_PLUGIN_PATH=" + quote(library.string()));
  EXPECT_EQ(named.code, 2);
  EXPECT_EQ(
      named.err.rfind("twosq: plugin error: " + library.string() + ": cannot load plugin: truncated (30000 bytes; ", 0),
      0u)
      << named.err;
}

TEST_F(Plugins, FilesThatAreNotLibraries) {
  std::ofstream(plugins() / "empty.so");
  std::ofstream(plugins() / "text.so") << std::string(100, 'x');
  ASSERT_EQ(::mkfifo((plugins() / "fifo.so").c_str(), 0600), 0);
  const Result r = twosq("plugins", "TWOSQ_PLUGIN_PATH=" + quote(plugins().string()));
  EXPECT_EQ(r.code, 0);
  const std::string p = plugins().string();
  EXPECT_EQ(r.err, "twosq: warning: " + p + "/fifo.so is a FIFO, not a plugin library; skipped\n" + "twosq: warning: " +
                       p + "/empty.so: cannot load plugin: not an ELF file (too short); skipped\n" +
                       "twosq: warning: " + p + "/text.so: cannot load plugin: not an ELF file; skipped\n");
}

TEST_F(Plugins, EntryPointsThatAreNotAPluginInfo) {
  const std::string small = TWOSQ_SMALL_ENTRY_LIB, function = TWOSQ_FUNCTION_ENTRY_LIB, null = TWOSQ_NULL_ENTRY_LIB;
  EXPECT_EQ(twosq("plugins", "TWOSQ_PLUGIN_PATH=" + quote(small)).err,
            "twosq: plugin error: " + small +
                ": its entry point 'twosq_plugin_info' is 4 bytes, not a PluginInfo (40 bytes; define it with "
                "TWOSQ_PLUGIN)\n");
  EXPECT_EQ(twosq("plugins", "TWOSQ_PLUGIN_PATH=" + quote(function)).err,
            "twosq: plugin error: " + function +
                ": its entry point 'twosq_plugin_info' is a function, not a PluginInfo (40 bytes; define it with "
                "TWOSQ_PLUGIN)\n");
  const Result r = twosq("plugins", "TWOSQ_PLUGIN_PATH=" + quote(null));  // an absolute symbol at address 0
  EXPECT_EQ(r.code, 2);
  EXPECT_EQ(r.err, "twosq: plugin error: " + null +
                       ": not a twosquared plugin: it exports no entry point 'twosq_plugin_info' (define one with "
                       "TWOSQ_PLUGIN)\n");
}

TEST_F(Plugins, AMissingPluginPathEntryIsNamed) {
  const Result r = twosq("plugins mesh_file", "TWOSQ_PLUGIN_PATH=/nonexistent/twosq:" + quote(dir_.string() + "/x"));
  EXPECT_EQ(r.code, 0);
  EXPECT_EQ(r.err,
            "twosq: warning: plugin path entry /nonexistent/twosq is missing; skipped\n"
            "twosq: warning: plugin path entry " +
                dir_.string() + "/x is missing; skipped\n");
}

}  // namespace
}  // namespace twosq::hostile
