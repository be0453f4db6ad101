// Hostile viewers: `twosq view` asked to serve files a run does not hold itself (a node folder or an animation.glb
// that is a symbolic link, even one swapped in while it serves), requests that name another host (DNS rebinding),
// node ids that are paths, a view.html that is a directory. Each is refused with a clear message; nothing outside
// the run is served.
#include <arpa/inet.h>
#include <netinet/in.h>
#include <poll.h>
#include <signal.h>
#include <spawn.h>
#include <sys/socket.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cstring>

#include "hostile.hpp"

extern char** environ;

namespace twosq::hostile {
namespace {

/// `twosq view <run> --port 0` in the background until destroyed; `port` is the one it serves on (0 when it did
/// not start: `output` says why).
class Server {
 public:
  Server(const fs::path& dir, const std::string& run) {
    int out[2];
    if (::pipe(out) != 0) return;
    posix_spawn_file_actions_t actions;
    posix_spawn_file_actions_init(&actions);
    posix_spawn_file_actions_adddup2(&actions, out[1], 1);
    posix_spawn_file_actions_adddup2(&actions, out[1], 2);
    posix_spawn_file_actions_addclose(&actions, out[0]);
    const std::string exe = TWOSQ_EXE, run_dir = (dir / run).string();
    std::vector<char*> argv = {
        const_cast<char*>(exe.c_str()), const_cast<char*>("view"), const_cast<char*>(run_dir.c_str()),
        const_cast<char*>("--port"),    const_cast<char*>("0"),    nullptr};
    if (posix_spawn(&pid_, exe.c_str(), &actions, nullptr, argv.data(), environ) != 0) pid_ = -1;
    posix_spawn_file_actions_destroy(&actions);
    ::close(out[1]);
    // The first line names the address (or the process ends with an error).
    const auto until = std::chrono::steady_clock::now() + std::chrono::seconds(20);
    char buffer[512];
    while (output.find('\n') == std::string::npos && std::chrono::steady_clock::now() < until) {
      pollfd p{out[0], POLLIN, 0};
      if (::poll(&p, 1, 200) <= 0) continue;
      const ssize_t n = ::read(out[0], buffer, sizeof buffer);
      if (n <= 0) break;
      output.append(buffer, std::size_t(n));
    }
    ::close(out[0]);
    const std::size_t at = output.find("http://127.0.0.1:");
    if (at != std::string::npos) port = std::atoi(output.c_str() + at + 17);
  }
  ~Server() {
    if (pid_ > 0) {
      ::kill(pid_, SIGTERM);
      ::waitpid(pid_, nullptr, 0);
    }
  }
  Server(const Server&) = delete;
  Server& operator=(const Server&) = delete;

  /// The whole answer to `request` (sent as is).
  std::string ask(const std::string& request) const {
    const int fd = ::socket(AF_INET, SOCK_STREAM, 0);
    sockaddr_in address{};
    address.sin_family = AF_INET;
    address.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
    address.sin_port = htons(std::uint16_t(port));
    std::string answer;
    if (::connect(fd, reinterpret_cast<const sockaddr*>(&address), sizeof address) == 0 &&
        ::send(fd, request.data(), request.size(), MSG_NOSIGNAL) == ssize_t(request.size())) {
      char buffer[4096];
      for (ssize_t n; (n = ::recv(fd, buffer, sizeof buffer, 0)) > 0;) answer.append(buffer, std::size_t(n));
    }
    ::close(fd);
    return answer;
  }
  std::string get(const std::string& target, const std::string& host) const {
    return ask("GET " + target + " HTTP/1.1\r\n" + (host.empty() ? "" : "Host: " + host + "\r\n") + "\r\n");
  }
  std::string local() const { return "127.0.0.1:" + std::to_string(port); }

  int port = 0;
  std::string output;

 private:
  pid_t pid_ = -1;
};

std::string body(const std::string& answer) {
  const std::size_t at = answer.find("\r\n\r\n");
  return at == std::string::npos ? "" : answer.substr(at + 4);
}
std::string status(const std::string& answer) { return answer.substr(0, answer.find("\r\n")); }

class View : public Hostile {
 protected:
  void SetUp() override {
    Hostile::SetUp();
    fs::create_directories(dir_ / "run" / "anim");
    write("run/anim/animation.glb", "glTF the run's own animation");
    write("secret.txt", "a file outside the run");
  }
};

TEST_F(View, AnAnimationThatIsALinkIsNotServed) {
  fs::remove(dir_ / "run" / "anim" / "animation.glb");
  fs::create_symlink(dir_ / "secret.txt", dir_ / "run" / "anim" / "animation.glb");
  const Result found = twosq("view run");
  EXPECT_EQ(found.code, 2);
  EXPECT_EQ(found.err,
            "twosq: input error: run: no node folder holds an animation.glb (add a gltf exporter node to the graph "
            "and rerun it)\n");
  const Result named = twosq("view run --node anim");
  EXPECT_EQ(named.code, 2);
  EXPECT_EQ(named.err,
            "twosq: input error: run/anim/animation.glb: is a symbolic link (twosq view serves only files the run "
            "holds itself)\n");
  // A node folder that is a link to another folder.
  fs::create_directories(dir_ / "elsewhere");
  write("elsewhere/animation.glb", "glTF not the run's");
  fs::create_directory_symlink(dir_ / "elsewhere", dir_ / "run" / "linked");
  const Result linked = twosq("view run --node linked");
  EXPECT_EQ(linked.code, 2);
  EXPECT_EQ(linked.err,
            "twosq: input error: run/linked: the node folder is a symbolic link (twosq view serves only files the "
            "run holds itself)\n");
  EXPECT_FALSE(fs::exists(dir_ / "run" / "view.html"));
}

TEST_F(View, ALinkSwappedInWhileServingIsNotFollowed) {
  const Server server(dir_, "run");
  ASSERT_GT(server.port, 0) << server.output;
  EXPECT_EQ(body(server.get("/animation.glb", server.local())), "glTF the run's own animation");
  fs::remove(dir_ / "run" / "anim" / "animation.glb");
  fs::create_symlink(dir_ / "secret.txt", dir_ / "run" / "anim" / "animation.glb");
  const std::string answer = server.get("/animation.glb", server.local());
  EXPECT_EQ(status(answer), "HTTP/1.1 404 Not Found");
  EXPECT_EQ(answer.find("outside the run"), std::string::npos) << answer;
  // The node folder swapped for a link to a folder with an animation.glb: not followed either.
  fs::remove_all(dir_ / "run" / "anim");
  fs::create_directories(dir_ / "elsewhere");
  write("elsewhere/animation.glb", "glTF not the run's");
  fs::create_directory_symlink(dir_ / "elsewhere", dir_ / "run" / "anim");
  EXPECT_EQ(status(server.get("/animation.glb", server.local())), "HTTP/1.1 404 Not Found");
}

TEST_F(View, OnlyRequestsForTheLoopbackHostAndPortAreAnswered) {
  const Server server(dir_, "run");
  ASSERT_GT(server.port, 0) << server.output;
  const std::string p = std::to_string(server.port);
  EXPECT_EQ(status(server.get("/", "127.0.0.1:" + p)), "HTTP/1.1 200 OK");
  EXPECT_EQ(status(server.get("/", "localhost:" + p)), "HTTP/1.1 200 OK");
  EXPECT_EQ(status(server.ask("GET /animation.glb HTTP/1.1\r\nhOsT:   localhost:" + p + "  \r\n\r\n")),
            "HTTP/1.1 200 OK");
  // A page of another site whose name was rebound to 127.0.0.1, another port, no Host at all.
  const std::string rebound = server.get("/animation.glb", "attacker.example:" + p);
  EXPECT_EQ(status(rebound), "HTTP/1.1 403 Forbidden");
  EXPECT_EQ(body(rebound), "Host 'attacker.example:" + p + "' refused (twosq view answers only Host: 127.0.0.1:" + p +
                               " or localhost:" + p + ")\n");
  EXPECT_EQ(status(server.get("/", "127.0.0.1:1")), "HTTP/1.1 403 Forbidden");
  const std::string none = server.get("/", "");
  EXPECT_EQ(status(none), "HTTP/1.1 403 Forbidden");
  EXPECT_EQ(body(none),
            "no Host header refused (twosq view answers only Host: 127.0.0.1:" + p + " or localhost:" + p + ")\n");
}

TEST_F(View, ANodeThatIsAPathAndAPageThatIsAFolderAreRefused) {
  const Result path = twosq("view run --node ../../x");
  EXPECT_EQ(path.code, 2);
  EXPECT_EQ(path.err,
            "twosq view: --node '../../x' is not a node id (a node id must start with a lower-case letter and "
            "contain only a-z, 0-9 and _)\n");
  fs::create_directories(dir_ / "run" / "view.html");
  const Result page = twosq("view run --no-serve");
  EXPECT_EQ(page.code, 2);
  EXPECT_EQ(page.err,
            "twosq: input error: run/view.html: is a directory, not a regular file (twosq view writes the page "
            "there: move it away)\n");
}

}  // namespace
}  // namespace twosq::hostile
