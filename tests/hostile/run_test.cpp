// Hostile runs: a closed stdout, signals mid-run, leftovers of a killed run, run directories that hold other
// things, inputs inside the output, inputs that change between a run and its --resume, and --out values that
// are not directories. Nothing of the user's is deleted, nothing half-written is kept.
#include <signal.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <thread>

#include "hostile.hpp"
#include "twosq/io.hpp"

namespace twosq::hostile {
namespace {

class Runs : public Hostile {
 protected:
  void SetUp() override {
    Hostile::SetUp();
    write("tet.off", kTetrahedron);
    write("tet_moved.off", kTetrahedronMoved);
    config_ = write("graph.yaml", pipeline());
  }
  Result run(const std::string& extra = "", const std::string& out = "run") const {
    return twosq("run " + quote(config_.string()) + " --out " + quote(out) + " " + extra);
  }
  std::vector<fs::path> temporaries() const {
    std::vector<fs::path> found;
    for (const auto& e : fs::recursive_directory_iterator(dir_))
      if (is_temporary(e.path())) found.push_back(e.path());
    return found;
  }

  fs::path config_;
};

TEST_F(Runs, AClosedStdoutDoesNotKillTheRun) {
  // `head` exits after one line; every later progress line meets a closed pipe.
  const Result r = twosq::test::run_in(dir_, "bash -c " + quote(quote(TWOSQ_EXE) + " run " + quote(config_.string()) +
                                                                " --out run | head -1; exit ${PIPESTATUS[0]}"));
  EXPECT_EQ(r.code, 0) << r.err;
  EXPECT_EQ(r.out, "twosq: running 5 nodes in run\n");
  EXPECT_TRUE(fs::exists(dir_ / "run" / "export" / "frame_0002.ply"));
  EXPECT_TRUE(fs::exists(dir_ / "run" / "metrics.json"));
}

TEST_F(Runs, SigtermMidExportStopsWithExit143AndNoTemporary) {
  write("graph.yaml", pipeline("tet.off", "tet_moved.off", 100000));  // 100 000 frames: seconds of writing
  const pid_t child = ::fork();
  if (child == 0) {
    ::chdir(dir_.c_str());
    ::execl(TWOSQ_EXE, TWOSQ_EXE, "run", config_.c_str(), "--out", "run", static_cast<char*>(nullptr));
    ::_exit(127);
  }
  const fs::path started = dir_ / "run" / "export" / "frame_0200.ply";
  for (int i = 0; i < 600 && !fs::exists(started); ++i) std::this_thread::sleep_for(std::chrono::milliseconds(50));
  ASSERT_TRUE(fs::exists(started)) << "the export did not start";
  ::kill(child, SIGTERM);
  int status = 0;
  ::waitpid(child, &status, 0);
  ASSERT_TRUE(WIFEXITED(status)) << "ended by signal " << WTERMSIG(status);
  EXPECT_EQ(WEXITSTATUS(status), 143);
  EXPECT_EQ(temporaries(), std::vector<fs::path>{});
  EXPECT_FALSE(fs::exists(dir_ / "run" / "export" / ".complete"));
  EXPECT_FALSE(fs::exists(dir_ / "run" / "export" / "frame_99999.ply"));
}

TEST_F(Runs, ResumeRemovesWhatAKilledRunLeftAndNoOutputPatternMatchesIt) {
  ASSERT_EQ(run().code, 0);
  const fs::path left = dir_ / "run" / "export" / ".frame_0001.ply.tmp-99999-7";  // as a SIGKILL leaves one
  std::ofstream(left) << "half";
  EXPECT_NE(left.extension(), ".ply");
  const Result r = run("--resume");
  EXPECT_EQ(r.code, 0) << r.err;
  EXPECT_FALSE(fs::exists(left));
  EXPECT_NE(r.out.find("twosq: removed 1 temporary file an interrupted run left\n"), std::string::npos) << r.out;
}

TEST_F(Runs, OverwriteDeletesOnlyWhatTheRunWrote) {
  ASSERT_EQ(run().code, 0);
  std::ofstream(dir_ / "run" / "notes.txt") << "mine";
  std::ofstream(dir_ / "run" / "export" / "keep.txt") << "mine too";
  fs::create_directories(dir_ / "run" / "mine");
  const Result r = run("--overwrite --set nodes.export.params.frames=2");
  EXPECT_EQ(r.code, 0) << r.err;
  EXPECT_TRUE(fs::exists(dir_ / "run" / "notes.txt"));
  EXPECT_TRUE(fs::exists(dir_ / "run" / "export" / "keep.txt"));
  EXPECT_TRUE(fs::is_directory(dir_ / "run" / "mine"));
  EXPECT_TRUE(fs::exists(dir_ / "run" / "export" / "frame_0001.ply"));
  EXPECT_FALSE(fs::exists(dir_ / "run" / "export" / "frame_0002.ply")) << "a frame of the replaced run survived";
}

TEST_F(Runs, ANonEmptyDirectoryWithoutARunIsNotTouched) {
  fs::create_directories(dir_ / "run");
  std::ofstream(dir_ / "run" / "thesis.tex") << "years of work";
  for (const char* mode : {"", "--overwrite", "--resume"}) {
    const Result r = run(mode);
    EXPECT_EQ(r.code, 2) << mode;
    EXPECT_EQ(r.err,
              "twosq: config error: run: the run directory is not empty and holds no twosq run (no "
              "config.yaml); nothing in it is touched: choose a new or empty directory\n")
        << mode;
  }
  EXPECT_EQ(twosq::test::read_text(dir_ / "run" / "thesis.tex"), "years of work");
}

TEST_F(Runs, ARunWithoutAManifestIsNotOverwritten) {
  ASSERT_EQ(run().code, 0);
  fs::remove(dir_ / "run" / ".twosq-manifest");  // as a run of an older twosq has none
  const Result r = run("--overwrite");
  EXPECT_EQ(r.code, 2);
  EXPECT_EQ(r.err,
            "twosq: config error: run: cannot overwrite: the run directory has no manifest of the files its "
            "run wrote (a run of an older twosq); remove it yourself or choose another --out\n");
}

TEST_F(Runs, ANodeFolderThatIsALinkIsNeitherWrittenNorClearedThrough) {
  ASSERT_EQ(run().code, 0);
  // The export node's folder replaced by a link to another folder that holds a file of the same name.
  fs::create_directories(dir_ / "elsewhere");
  std::ofstream(dir_ / "elsewhere" / "frame_0000.ply") << "not the run's";
  fs::remove_all(dir_ / "run" / "export");
  fs::create_directory_symlink(dir_ / "elsewhere", dir_ / "run" / "export");
  for (const char* mode : {"--overwrite", "--resume"}) {
    const Result r = run(mode);
    EXPECT_EQ(r.code, 2) << mode;
    EXPECT_EQ(r.err,
              "twosq: config error: run/export: node 'export''s folder is a symbolic link; a run writes nothing "
              "through a link (remove the link, or choose another --out)\n")
        << mode;
  }
  EXPECT_EQ(twosq::test::read_text(dir_ / "elsewhere" / "frame_0000.ply"), "not the run's");
  EXPECT_EQ(std::distance(fs::directory_iterator(dir_ / "elsewhere"), fs::directory_iterator()), 1);
}

TEST_F(Runs, ALogThatIsALinkIsNotWrittenThrough) {
  ASSERT_EQ(run().code, 0);
  std::ofstream(dir_ / "precious.txt") << "years of work";
  fs::remove(dir_ / "run" / "log.txt");
  fs::create_symlink(dir_ / "precious.txt", dir_ / "run" / "log.txt");
  const Result r = run("--resume");
  EXPECT_EQ(r.code, 2);
  EXPECT_EQ(r.err,
            "twosq: input error: run/log.txt: is a symbolic link; a run writes nothing through a link "
            "(remove it)\n");
  EXPECT_EQ(twosq::test::read_text(dir_ / "precious.txt"), "years of work");
  // A FIFO there is refused too, instead of blocking until someone reads it.
  fs::remove(dir_ / "run" / "log.txt");
  ASSERT_EQ(::mkfifo((dir_ / "run" / "log.txt").c_str(), 0600), 0);
  const Result fifo = run("--resume");
  EXPECT_EQ(fifo.code, 2);
  EXPECT_EQ(fifo.err, "twosq: input error: run/log.txt: is a FIFO, not a regular file (the run's log goes there)\n");
}

TEST_F(Runs, AnInputInsideTheRunDirectoryIsRefused) {
  fs::create_directories(dir_ / "run");
  fs::copy_file(dir_ / "tet.off", dir_ / "run" / "tet.off");
  write("graph.yaml", pipeline("run/tet.off"));
  const Result r = run();
  EXPECT_EQ(r.code, 2);
  EXPECT_EQ(r.err, "twosq: config error: " + config_.string() + ":2:63: nodes.load0.params.path: the input '" +
                       (dir_ / "run" / "tet.off").string() +
                       "' lies inside the run directory 'run', which the run "
                       "writes (and --overwrite clears); move the input or choose another --out\n");
  EXPECT_TRUE(fs::exists(dir_ / "run" / "tet.off"));
}

TEST_F(Runs, ResumeRecomputesWhatAChangedInputFeeds) {
  ASSERT_EQ(run().code, 0);
  const std::string before = twosq::test::read_text(dir_ / "run" / "export" / "frame_0002.ply");
  write("tet_moved.off", "OFF\n4 4 0\n5 0 0\n6 0 0\n5 1 0\n5 0 1\n3 0 2 1\n3 0 1 3\n3 0 3 2\n3 1 2 3\n");
  const Result r = run("--resume");
  EXPECT_EQ(r.code, 0) << r.err;
  for (const char* node : {"match", "export"})
    EXPECT_NE(r.out.find("twosq: node '" + std::string(node) +
                         "' was completed from other inputs (a changed input file); recomputed\n"),
              std::string::npos)
        << r.out;
  EXPECT_NE(twosq::test::read_text(dir_ / "run" / "export" / "frame_0002.ply"), before) << "a stale frame was kept";
  // Unchanged inputs: everything resumes.
  const Result again = run("--resume");
  EXPECT_EQ(again.out.find("recomputed"), std::string::npos) << again.out;
  EXPECT_NE(again.out.find("match (matcher correspondence_file): resumed"), std::string::npos) << again.out;
}

TEST_F(Runs, OutThatIsNotADirectory) {
  std::ofstream(dir_ / "file.txt") << "x";
  EXPECT_EQ(run("", "file.txt").err, "twosq run: --out file.txt is a regular file, not a directory\n");
  const Result empty = run("", "");
  EXPECT_EQ(empty.code, 2);
  EXPECT_EQ(empty.err, "twosq run: --out is empty (it names the run directory)\n");
}

}  // namespace
}  // namespace twosq::hostile
