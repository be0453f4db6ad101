// Hostile configs: YAML that expands without bound (aliases), nests without bound, files too large or not
// files at all, integers beyond their type, thread counts beyond the machine. Each is a config error (exit 2)
// with the exact message, found before anything runs; none grows memory or crashes.
#include <sys/stat.h>
#include <unistd.h>

#include "hostile.hpp"
#include "twosq/resources.hpp"

namespace twosq::hostile {
namespace {

class Configs : public Hostile {
 protected:
  void SetUp() override {
    Hostile::SetUp();
    write("tet.off", kTetrahedron);
    write("tet_moved.off", kTetrahedronMoved);
  }
  /// `twosq validate <file>`: exit 2 and exactly this line.
  void expect_error(const fs::path& config, const std::string& line, const std::string& extra = "") const {
    const Result r = twosq("validate " + quote(config.string()) + extra);
    EXPECT_EQ(r.code, 2) << r.err;
    EXPECT_EQ(r.err, line + "\n");
  }
};

TEST_F(Configs, BillionLaughsIsBoundedAndSaysSo) {
  // 581 bytes: ten levels of ten aliases would expand to 10^10 values.
  std::string yaml = "a0: &a0 [x, x, x, x, x, x, x, x, x, x]\n";
  for (int i = 1; i < 10; ++i) {  // (appended piece by piece: gcc 12's -Wrestrict false positive on a + b + c)
    yaml.append("a").append(std::to_string(i)).append(": &a").append(std::to_string(i)).append(" [");
    for (int j = 0; j < 10; ++j) yaml.append(j ? ", *a" : "*a").append(std::to_string(i - 1));
    yaml.append("]\n");
  }
  yaml += "nodes: *a9\n";
  const fs::path config = write("laughs.yaml", yaml);
  const Result r = twosq("validate " + quote(config.string()), "TWOSQ_MEMORY_BUDGET=1G");
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.err.find(": the document expands to more than 1000000 values (YAML aliases repeat what they refer to); "
                       "the limit is 1000000\n"),
            std::string::npos)
      << r.err;
}

TEST_F(Configs, NestingIsBounded) {
  const fs::path config = write("deep.yaml", "a: " + std::string(300, '[') + std::string(300, ']') + "\n");
  const Result r = twosq("validate " + quote(config.string()));
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.err.find(": the document nests deeper than 256 levels\n"), std::string::npos) << r.err;
}

TEST_F(Configs, AConfigFileTooLarge) {
  const fs::path config = write("huge.yaml", "# " + std::string((16 << 20) + 10, 'x') + "\n");
  expect_error(config, "twosq: config error: " + config.string() + ": config file has 16777229 bytes; the limit is " +
                           "16777216");
}

TEST_F(Configs, ConfigPathsThatAreNotFiles) {
  const fs::path fifo = dir_ / "fifo.yaml";
  ASSERT_EQ(::mkfifo(fifo.c_str(), 0600), 0);
  expect_error(fifo, "twosq: config error: " + fifo.string() + ": is a FIFO, expected a YAML file");
  expect_error("/dev/zero", "twosq: config error: /dev/zero: is a character device, expected a YAML file");
  fs::create_symlink(dir_ / "loop_b.yaml", dir_ / "loop_a.yaml");
  fs::create_symlink(dir_ / "loop_a.yaml", dir_ / "loop_b.yaml");
  expect_error(dir_ / "loop_a.yaml", "twosq: config error: " + (dir_ / "loop_a.yaml").string() +
                                         ": is a symbolic link loop, expected a YAML "
                                         "file");
  const fs::path long_path = dir_ / (std::string(300, 'y') + ".yaml");
  expect_error(long_path, "twosq: config error: " + long_path.string() + ": is a path too long, expected a YAML file");
}

TEST_F(Configs, ABaseThatIsAFifo) {
  ASSERT_EQ(::mkfifo((dir_ / "base.yaml").c_str(), 0600), 0);
  const fs::path config = write("graph.yaml", "base: base.yaml\n" + pipeline());
  expect_error(config, "twosq: config error: " + config.string() + ":1:7: base: base config '" +
                           (dir_ / "base.yaml").string() + "' is a FIFO, expected a YAML file");
}

TEST_F(Configs, IntegersBeyondTheirTypeAreNotTruncated) {
  const fs::path config = write("graph.yaml", "run: {threads: 100000000000}\n" + pipeline());
  expect_error(config, "twosq: config error: " + config.string() +
                           ":1:16: run.threads: threads = 100000000000 is outside the range of its integer type "
                           "(-2147483648 to 2147483647)");
  const fs::path frames = write("frames.yaml", pipeline("tet.off", "tet_moved.off", 3));
  expect_error(frames,
               "twosq: config error: <--set nodes.export.params.frames=4294967295>: nodes.export.params.frames: frames "
               "= 4294967295 is outside the range of its integer type (-2147483648 to 2147483647)",
               " --set nodes.export.params.frames=4294967295");
}

TEST_F(Configs, RunThreadsAreClampedToTheMachineAndTheLogSaysSo) {
  const fs::path config = write("graph.yaml", "run: {threads: 100000}\n" + pipeline());
  const Result r = twosq("run " + quote(config.string()) + " --out run");
  EXPECT_EQ(r.code, 0) << r.err;
  EXPECT_NE(r.out.find("twosq: run.threads = 100000 clamped to "), std::string::npos) << r.out;
  EXPECT_NE(twosq::test::read_text(dir_ / "run" / "config.yaml").find("threads: " + std::to_string(max_threads())),
            std::string::npos)
      << "config.yaml records the threads the run used";
}

TEST_F(Configs, ABareRunNamesItsArgument) {
  const Result r = twosq("run");
  EXPECT_EQ(r.code, 2);
  EXPECT_EQ(r.err,
            "twosq run: missing the CONFIG argument (usage: twosq run CONFIG [options]; see twosq run --help)\n");
  EXPECT_EQ(twosq("validate").err,
            "twosq validate: missing the CONFIG argument (usage: twosq validate CONFIG [options]; see twosq validate "
            "--help)\n");
}

}  // namespace
}  // namespace twosq::hostile
