// The log of twosq::core::run_graph (internal to core): log.txt and the progress stream, with the heartbeat of a
// running node; and the Context a running stage talks to.
#pragma once
#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <chrono>
#include <condition_variable>
#include <cstring>
#include <filesystem>
#include <map>
#include <mutex>
#include <ostream>
#include <string>
#include <thread>

#include "twosq/core/graph.hpp"
#include "twosq/core/runner.hpp"
#include "twosq/error.hpp"
#include "twosq/io.hpp"
#include "twosq/stage.hpp"

namespace twosq::core::run_parts {

namespace fs = std::filesystem;

/// log.txt (appended to on resume) and the progress stream. A long step's progress is a line at each tenth of the
/// way in both (but none sooner than 2 s after the step's previous one, so a quick step logs only its end), or, on a
/// terminal, a bar redrawn in place (at most ten times a second) that the next line replaces (and lines in log.txt).
/// While a node runs, a line is written whenever nothing was for RunOptions::heartbeat: the node, its time so far
/// and its last progress ("  fm: working, 15 s (300/1000 iterations)"), so a step that reports no progress (one
/// network evaluation, a solver's factorisation) is seen to be alive; on a terminal whose bar moved within that time
/// it goes to log.txt alone.
class RunLog {
 public:
  /// Opens log.txt without following a link (a link there is refused: the run writes nothing through one).
  RunLog(const RunOptions& options, bool resume)
      : fd_(::open((options.out / "log.txt").c_str(),
                   O_WRONLY | O_CREAT | O_NOFOLLOW | O_NONBLOCK | O_CLOEXEC | (resume ? O_APPEND : O_TRUNC), 0644)),
        progress_(options.progress),
        bars_(options.progress && options.progress_bars),
        heartbeat_(options.heartbeat) {
    const fs::path path = options.out / "log.txt";
    if (fd_ < 0) {
      const int error = errno;
      if (error == ELOOP)
        throw InputError(path.string() + ": is a symbolic link; a run writes nothing through a link (remove it)");
      if (error == ENXIO || error == EISDIR)  // a FIFO no one reads, a directory
        throw InputError(path.string() + ": is " + file_kind(path) + ", not a regular file (the run's log goes there)");
      throw RunError(path.string() + ": cannot open the run's log: " + std::strerror(error));
    }
    struct stat st {};
    if (::fstat(fd_, &st) != 0 || !S_ISREG(st.st_mode)) {
      ::close(fd_);
      throw InputError(path.string() + ": is " + file_kind(path) + ", not a regular file (the run's log goes there)");
    }
    written_ = std::chrono::steady_clock::now();
    beat_ = std::thread([this] { beat(); });
  }
  ~RunLog() {
    {
      const std::lock_guard<std::mutex> lock(mutex_);
      stop_ = true;
    }
    wake_.notify_all();
    beat_.join();
    ::close(fd_);
  }
  RunLog(const RunLog&) = delete;
  RunLog& operator=(const RunLog&) = delete;
  void operator()(const std::string& line) {
    const std::lock_guard<std::mutex> lock(mutex_);
    write(line, true);
  }

  /// While it lives, `node` is the running node the heartbeat names.
  class Working {
   public:
    Working(RunLog& log, const std::string& node) : log_(log) {
      {
        const std::lock_guard<std::mutex> lock(log_.mutex_);
        log_.active_ = node;
        log_.figures_.clear();
        log_.started_ = log_.written_ = std::chrono::steady_clock::now();
      }
      log_.wake_.notify_all();
    }
    ~Working() {
      const std::lock_guard<std::mutex> lock(log_.mutex_);
      log_.active_.clear();
    }
    Working(const Working&) = delete;
    Working& operator=(const Working&) = delete;

   private:
    RunLog& log_;
  };
  /// Progress of `task` in node `node`.
  void progress(const std::string& node, std::string_view task, std::int64_t done, std::int64_t total,
                std::string_view status) {
    if (total <= 0) return;
    done = std::clamp<std::int64_t>(done, 0, total);
    const std::lock_guard<std::mutex> lock(mutex_);
    const std::string key = node + '\n' + std::string(task);
    const auto now = std::chrono::steady_clock::now();
    if (key != task_ || done < done_) task_ = key, tenth_ = 0, line_ = now;  // a new task, or the same anew
    done_ = done;
    const double share = double(done) / double(total);  // in [0, 1]: no overflow for any count
    const int tenth = done < total ? std::min(int(share * 10), 9) : 10;
    const std::string figures = std::to_string(done) + "/" + std::to_string(total) + " " + std::string(task) +
                                (status.empty() ? std::string() : ", " + std::string(status));
    if (node == active_) figures_ = figures;
    if (tenth > tenth_ && (done == total || now - line_ >= std::chrono::seconds(2))) {
      tenth_ = tenth;
      line_ = now;
      write("  " + node + ": " + std::to_string(tenth * 10) + "% (" + figures + ")", !bars_);
    }
    if (!bars_) return;
    if (done < total && now - drawn_ < std::chrono::milliseconds(100)) return;
    drawn_ = now;
    const int width = 24, filled = int(share * width);
    *progress_ << "\r\33[K  " << node << " [" << std::string(std::size_t(filled), '#')
               << std::string(std::size_t(width - filled), '.') << "] " << figures << std::flush;
    bar_ = true;
  }

 private:
  /// The heartbeat thread: sleeps until `heartbeat_` after the last line, then writes one if a node still runs.
  void beat() {
    std::unique_lock<std::mutex> lock(mutex_);
    while (!stop_) {
      if (active_.empty()) {
        wake_.wait(lock, [this] { return stop_ || !active_.empty(); });
        continue;
      }
      const auto due = written_ + heartbeat_;
      if (std::chrono::steady_clock::now() < due) {
        wake_.wait_until(lock, due);
        continue;
      }
      const auto now = std::chrono::steady_clock::now();
      const auto seconds = std::chrono::duration_cast<std::chrono::seconds>(now - started_).count();
      const bool bar_moved = bars_ && bar_ && now - drawn_ < heartbeat_;
      write("  " + active_ + ": working, " + std::to_string(seconds) + " s" +
                (figures_.empty() ? std::string() : " (" + figures_ + ")"),
            !bar_moved);
    }
  }

  /// A line into log.txt and, with `shown`, onto the progress stream (replacing the bar).
  void write(const std::string& line, bool shown) {
    written_ = std::chrono::steady_clock::now();
    const std::string text = line + '\n';
    for (std::size_t at = 0; at < text.size();) {  // a failed write (a full disk) loses the log line, not the run
      const ssize_t n = ::write(fd_, text.data() + at, text.size() - at);
      if (n < 0 && errno == EINTR) continue;
      if (n <= 0) break;
      at += std::size_t(n);
    }
    if (!progress_ || !shown) return;
    if (bar_) *progress_ << "\r\33[K";
    bar_ = false;
    *progress_ << line << '\n' << std::flush;
  }

  std::mutex mutex_;
  int fd_;
  std::ostream* progress_;
  bool bars_, bar_ = false;
  std::string task_;
  int tenth_ = 0;
  std::int64_t done_ = 0;
  std::chrono::steady_clock::time_point line_{}, drawn_{};
  // The heartbeat: the running node (or ""), its last progress figures, when it started, when a line was last
  // written; the thread that writes it (started last: every member above exists when it runs).
  std::chrono::milliseconds heartbeat_;
  std::string active_, figures_;
  std::chrono::steady_clock::time_point started_{}, written_{};
  bool stop_ = false;
  std::condition_variable wake_;
  std::thread beat_;
};

class RunContext final : public Context {
 public:
  RunContext(std::string node, fs::path dir, const RunSettings& settings, RunLog& log,
             const decltype(RunOptions::on_progress)& on_progress)
      : node_(std::move(node)), dir_(std::move(dir)), settings_(settings), log_(log), on_progress_(on_progress) {}
  void log(const std::string& line) override { log_("  " + line); }
  void progress(std::string_view task, std::int64_t done, std::int64_t total, std::string_view status) override {
    log_.progress(node_, task, done, total, status);
    if (on_progress_) on_progress_(node_, task, done, total, status);
  }
  void metric(const std::string& name, double value) override { metrics_[name] = value; }
  std::uint64_t seed() const override { return settings_.seed; }
  int threads() const override { return settings_.threads; }
  const fs::path& output_dir() const override { return dir_; }
  const std::map<std::string, double>& metrics() const { return metrics_; }

 private:
  std::string node_;
  fs::path dir_;
  const RunSettings& settings_;
  RunLog& log_;
  const decltype(RunOptions::on_progress)& on_progress_;
  std::map<std::string, double> metrics_;
};

}  // namespace twosq::core::run_parts
