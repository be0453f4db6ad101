// `twosq view RUN_DIR [--node ID] [--port N] [--no-serve]`: writes RUN_DIR/view.html, the viewer page (three.js
// inlined at build time: no network at view time), and serves it and the run's animation.glb (what a gltf exporter
// node wrote into its folder) on 127.0.0.1 only — a free port unless --port — until interrupted. The server answers
// GET and HEAD of / (the page) and /animation.glb, 404 to anything else, and only requests whose Host header names
// 127.0.0.1 or localhost at its port (403 otherwise: a rebound DNS name gets nothing); each connection on its own
// thread (at most 128 at once: a browser's idle preconnections must not hold up the page), one request each, which
// must arrive within 30 s (a loaded browser keeps preconnected sockets idle that long); the .glb is read anew for every
// request (a rerun shows at the next reload), opened without following a link at the node folder or the file, and only
// if it is a regular file.
#include <arpa/inet.h>
#include <fcntl.h>
#include <netinet/in.h>
#include <sys/socket.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <boost/program_options.hpp>
#include <cctype>
#include <cerrno>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <string>
#include <thread>
#include <vector>

#include "commands.hpp"
#include "twosq/core/graph.hpp"
#include "twosq/io.hpp"

namespace po = boost::program_options;
namespace fs = std::filesystem;

namespace twosq::cli {

namespace {

constexpr std::uintmax_t kMaxGlbBytes = std::uintmax_t(4) << 30;  // what the page could load in a browser
/// Connections served at once (a browser opens a few idle ones ahead), and the seconds a request may take to arrive.
constexpr int kMaxConnections = 128;
constexpr int kRequestSeconds = 30;

/// Refuses what the run does not hold itself: a node folder or an animation.glb that is a symbolic link.
void require_unlinked(const fs::path& folder) {
  std::error_code ec;
  if (fs::is_symlink(fs::symlink_status(folder, ec)))
    throw InputError(folder.string() +
                     ": the node folder is a symbolic link (twosq view serves only files the run "
                     "holds itself)");
  if (fs::is_symlink(fs::symlink_status(folder / "animation.glb", ec)))
    throw InputError((folder / "animation.glb").string() +
                     ": is a symbolic link (twosq view serves only files the run holds itself)");
}

/// The node whose .glb to show: RUN_DIR/<node>/animation.glb, the node given or the only (else the first by name) one
/// found; node folders and files that are symbolic links are not the run's own and are passed over.
std::string find_animation(const fs::path& run, const std::string& node) {
  if (!node.empty()) {
    if (!core::valid_node_id(node))
      throw UsageError("twosq view: --node '" + node + "' is not a node id (a node id " +
                       std::string(core::kNodeIdRule) + ")");
    require_unlinked(run / node);
    require_regular_file(run / node / "animation.glb", "animation (a gltf exporter node's output)");
    return node;
  }
  std::vector<fs::path> found;
  std::error_code ec;
  for (const auto& entry : fs::directory_iterator(run, ec)) {
    std::error_code e1, e2;
    if (fs::is_directory(entry.symlink_status(e1)) &&
        fs::is_regular_file(fs::symlink_status(entry.path() / "animation.glb", e2)))
      found.push_back(entry.path());
  }
  if (ec) throw InputError(run.string() + ": cannot list the run directory: " + ec.message());
  if (found.empty())
    throw InputError(run.string() +
                     ": no node folder holds an animation.glb (add a gltf exporter node to the graph and rerun it)");
  std::sort(found.begin(), found.end());
  if (found.size() > 1) {
    std::string names;
    for (const auto& f : found) names += (names.empty() ? "" : ", ") + f.filename().string();
    std::cerr << "twosq view: several nodes wrote an animation.glb (" << names << "); showing "
              << found.front().filename().string() << " (choose with --node)\n";
  }
  return found.front().filename().string();
}

/// RUN_DIR/<node>/animation.glb opened for reading without following a link at either step, and only if it is a
/// regular file (−1 otherwise); its size in `size`.
int open_animation(const fs::path& run, const std::string& node, std::uintmax_t& size) {
  const int dir = ::open(run.c_str(), O_RDONLY | O_DIRECTORY | O_CLOEXEC);
  if (dir < 0) return -1;
  const int folder = ::openat(dir, node.c_str(), O_RDONLY | O_DIRECTORY | O_NOFOLLOW | O_CLOEXEC);
  ::close(dir);
  if (folder < 0) return -1;
  const int fd = ::openat(folder, "animation.glb", O_RDONLY | O_NOFOLLOW | O_NONBLOCK | O_CLOEXEC);
  ::close(folder);
  if (fd < 0) return -1;
  struct stat st {};
  if (::fstat(fd, &st) != 0 || !S_ISREG(st.st_mode)) {
    ::close(fd);
    return -1;
  }
  size = std::uintmax_t(st.st_size);
  return fd;
}

/// The request's Host header (the value, spaces trimmed), or "" when it has none.
std::string host_of(const std::string& request) {
  std::size_t at = request.find("\r\n");
  while (at != std::string::npos && at + 2 < request.size()) {
    const std::size_t end = request.find("\r\n", at + 2);
    const std::string line = request.substr(at + 2, end == std::string::npos ? end : end - at - 2);
    if (line.empty()) break;
    const std::size_t colon = line.find(':');
    std::string name = line.substr(0, colon);
    std::transform(name.begin(), name.end(), name.begin(), [](unsigned char c) { return char(std::tolower(c)); });
    if (colon != std::string::npos && name == "host") {
      std::string value = line.substr(colon + 1);
      value.erase(0, value.find_first_not_of(" \t"));
      value.erase(value.find_last_not_of(" \t") + 1);
      return value;
    }
    at = end;
  }
  return "";
}

/// Sends all of `data`; false when the peer went away or timed out.
bool send_all(int fd, const char* data, std::size_t size) {
  while (size > 0) {
    const ssize_t n = ::send(fd, data, size, MSG_NOSIGNAL);
    if (n < 0 && errno == EINTR) continue;
    if (n <= 0) return false;
    data += n, size -= std::size_t(n);
  }
  return true;
}

bool send_header(int fd, const std::string& status, const std::string& type, std::uintmax_t length) {
  const std::string head = "HTTP/1.1 " + status + "\r\nContent-Type: " + type +
                           "\r\nContent-Length: " + std::to_string(length) +
                           "\r\nCache-Control: no-store\r\nConnection: close\r\n\r\n";
  return send_all(fd, head.data(), head.size());
}

/// A whole answer: the header, then the body unless `with_body` is false (HEAD).
void reply(int fd, const std::string& status, const std::string& type, std::string_view body, bool with_body = true) {
  if (send_header(fd, status, type, body.size()) && with_body) send_all(fd, body.data(), body.size());
}

/// Answers one request on `fd`, made to 127.0.0.1:`port` (only a Host header naming it is served: a page of another
/// site whose name resolves to 127.0.0.1 does not get the run's files).
void serve_one(int fd, std::string_view page, const fs::path& run, const std::string& node, int port) {
  const timeval request_timeout{kRequestSeconds, 0}, send_timeout{10, 0};
  ::setsockopt(fd, SOL_SOCKET, SO_RCVTIMEO, &request_timeout, sizeof request_timeout);
  ::setsockopt(fd, SOL_SOCKET, SO_SNDTIMEO, &send_timeout, sizeof send_timeout);
  std::string request;
  char buffer[4096];
  while (request.find("\r\n\r\n") == std::string::npos && request.size() < 16384) {
    const ssize_t n = ::recv(fd, buffer, sizeof buffer, 0);
    if (n < 0 && errno == EINTR) continue;
    if (n <= 0) return;
    request.append(buffer, std::size_t(n));
  }
  const std::string line = request.substr(0, request.find("\r\n"));
  const std::size_t a = line.find(' '), b = line.find(' ', a == std::string::npos ? a : a + 1);
  const std::string method = line.substr(0, a);
  std::string target = a == std::string::npos ? "" : line.substr(a + 1, b == std::string::npos ? b : b - a - 1);
  target = target.substr(0, target.find('?'));
  const bool head = method == "HEAD";
  const std::string host = host_of(request), p = std::to_string(port);
  if (host != "127.0.0.1:" + p && host != "localhost:" + p) {
    reply(fd, "403 Forbidden", "text/plain",
          (host.empty() ? std::string("no Host header") : "Host '" + host + "'") +
              " refused (twosq view answers only Host: 127.0.0.1:" + p + " or localhost:" + p + ")\n");
    return;
  }
  if (method != "GET" && !head) {
    reply(fd, "405 Method Not Allowed", "text/plain", "only GET and HEAD\n");
    return;
  }
  if (target == "/" || target == "/index.html" || target == "/view.html") {
    reply(fd, "200 OK", "text/html; charset=utf-8", page, !head);
    return;
  }
  if (target == "/animation.glb") {
    std::uintmax_t size = 0;
    const int file = open_animation(run, node, size);
    if (file < 0 || size > kMaxGlbBytes) {
      if (file >= 0) ::close(file);
      reply(fd, "404 Not Found", "text/plain",
            (run / node / "animation.glb").string() + ": not a regular file of the run, or too large\n");
      return;
    }
    if (!send_header(fd, "200 OK", "model/gltf-binary", size) || head) {
      ::close(file);
      return;
    }
    std::vector<char> chunk(1 << 16);
    for (std::uintmax_t left = size; left > 0;) {
      const ssize_t n = ::read(file, chunk.data(), std::size_t(std::min<std::uintmax_t>(left, chunk.size())));
      if (n < 0 && errno == EINTR) continue;
      if (n <= 0 || !send_all(fd, chunk.data(), std::size_t(n))) break;
      left -= std::uintmax_t(n);
    }
    ::close(file);
    return;
  }
  if (target == "/favicon.ico") {  // none: an empty answer instead of a 404 in the browser's console
    reply(fd, "204 No Content", "image/x-icon", "");
    return;
  }
  reply(fd, "404 Not Found", "text/plain", "not found: " + target + "\n");
}

}  // namespace

int cmd_view(const std::vector<std::string>& args) {
  po::options_description options("twosq view RUN_DIR [options]");
  options.add_options()("run", po::value<std::string>(), "the run directory")(
      "node", po::value<std::string>(), "the gltf exporter node to show (default: the only one, else the first)")(
      "port", po::value<int>()->default_value(0), "port on 127.0.0.1 (0: a free one)")(
      "no-serve",
      "write RUN_DIR/view.html and stop (it loads animation.glb from the server, so open it through twosq "
      "view)")("help,h", "this help");
  po::positional_options_description positional;
  positional.add("run", 1);
  po::variables_map vm;
  try {
    po::store(po::command_line_parser(args).options(options).positional(positional).run(), vm);
    po::notify(vm);
  } catch (const po::error& e) {
    throw UsageError("twosq view: " + std::string(e.what()));
  }
  if (vm.count("help")) return std::cout << options, 0;
  if (viewer_page().empty())
    throw UsageError(
        "twosq view: this twosq was built without the viewer (configured with TWOSQ_WITH_VIEWER=OFF); configure "
        "with -DTWOSQ_WITH_VIEWER=ON, which needs three.js from scripts/install-deps");
  if (!vm.count("run"))
    throw UsageError(
        "twosq view: missing the RUN_DIR argument (usage: twosq view RUN_DIR [--port N]; see twosq view "
        "--help)");
  const int port = vm["port"].as<int>();
  if (port < 0 || port > 65535)
    throw UsageError("twosq view: --port " + std::to_string(port) +
                     " is not a port (accepted: 0 … 65535, 0 = a free "
                     "one)");
  const fs::path run = vm["run"].as<std::string>();
  std::error_code ec;
  if (!fs::is_directory(run, ec))
    throw InputError(run.string() + ": the run directory is " + file_kind(run) + ", not a directory");
  const std::string node = find_animation(run, vm.count("node") ? vm["node"].as<std::string>() : "");
  const fs::path glb = run / node / "animation.glb";
  const std::string_view page = viewer_page();
  const fs::file_status html = fs::symlink_status(run / "view.html", ec);
  if (fs::exists(html) && !fs::is_regular_file(html) && !fs::is_symlink(html))
    throw InputError((run / "view.html").string() + ": is " + file_kind(run / "view.html") +
                     ", not a regular file (twosq view writes the page there: move it away)");
  write_file_atomically(run / "view.html", std::string(page));
  if (vm.count("no-serve")) {
    std::cout << "twosq view: wrote " << (run / "view.html").string() << "\n";
    return 0;
  }

  const int listener = ::socket(AF_INET, SOCK_STREAM | SOCK_CLOEXEC, 0);
  if (listener < 0) throw Error("twosq view: cannot open a socket: " + std::string(std::strerror(errno)));
  const int on = 1;
  ::setsockopt(listener, SOL_SOCKET, SO_REUSEADDR, &on, sizeof on);
  sockaddr_in address{};
  address.sin_family = AF_INET;
  address.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  address.sin_port = htons(std::uint16_t(port));
  if (::bind(listener, reinterpret_cast<const sockaddr*>(&address), sizeof address) != 0 ||
      ::listen(listener, 16) != 0) {
    const std::string why = std::strerror(errno);
    ::close(listener);
    throw InputError("twosq view: cannot listen on 127.0.0.1:" + std::to_string(port) + ": " + why);
  }
  socklen_t length = sizeof address;
  ::getsockname(listener, reinterpret_cast<sockaddr*>(&address), &length);
  std::cout << "twosq view: http://127.0.0.1:" << ntohs(address.sin_port) << "/ shows " << glb.string()
            << " (Ctrl-C stops)" << std::endl;
  for (;;) {
    const int fd = ::accept4(listener, nullptr, nullptr, SOCK_CLOEXEC);
    if (fd < 0) {
      if (errno == EINTR || errno == ECONNABORTED) continue;
      if (errno == EMFILE || errno == ENFILE) {  // out of descriptors for now: wait instead of spinning
        ::usleep(100000);
        continue;
      }
      const std::string why = std::strerror(errno);
      ::close(listener);
      throw Error("twosq view: accept failed: " + why);
    }
    static std::atomic<int> connections{0};
    if (connections.load() >= kMaxConnections) {  // too many at once: drop this one
      ::close(fd);
      continue;
    }
    ++connections;
    const int bound = ntohs(address.sin_port);
    std::thread([fd, page, run, node, bound] {
      serve_one(fd, page, run, node, bound);
      ::close(fd);
      --connections;
    }).detach();
  }
}

}  // namespace twosq::cli
