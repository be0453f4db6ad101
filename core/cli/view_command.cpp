// `twosq view RUN_DIR [--node ID] [--port N] [--no-serve]`: writes RUN_DIR/view.html, the viewer page (three.js
// inlined at build time: no network at view time), and serves it and the run's animation.glb (what a gltf exporter
// node wrote into its folder) on 127.0.0.1 only — a free port unless --port — until interrupted. The server answers
// GET and HEAD of / (the page) and /animation.glb, 404 to anything else; each connection on its own thread (at most
// 32 at once: a browser's idle preconnections must not hold up the page), one request each, a 10 s timeout; the
// .glb is read anew for every request (a rerun shows at the next reload).
#include <arpa/inet.h>
#include <netinet/in.h>
#include <sys/socket.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <boost/program_options.hpp>
#include <cerrno>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <string>
#include <thread>
#include <vector>

#include "commands.hpp"
#include "twosq/io.hpp"

namespace po = boost::program_options;
namespace fs = std::filesystem;

namespace twosq::cli {

namespace {

constexpr std::uintmax_t kMaxGlbBytes = std::uintmax_t(4) << 30;  // what the page could load in a browser

/// The .glb to show: RUN_DIR/<node>/animation.glb, the node given or the only (else the first by name) one found.
fs::path find_animation(const fs::path& run, const std::string& node) {
  if (!node.empty()) {
    const fs::path glb = run / node / "animation.glb";
    require_regular_file(glb, "animation (a gltf exporter node's output)");
    return glb;
  }
  std::vector<fs::path> found;
  std::error_code ec;
  for (const auto& entry : fs::directory_iterator(run, ec))
    if (entry.is_directory(ec) && is_regular(entry.path() / "animation.glb")) found.push_back(entry.path());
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
  return found.front() / "animation.glb";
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

/// Answers one request on `fd`.
void serve_one(int fd, std::string_view page, const fs::path& glb) {
  const timeval timeout{10, 0};
  ::setsockopt(fd, SOL_SOCKET, SO_RCVTIMEO, &timeout, sizeof timeout);
  ::setsockopt(fd, SOL_SOCKET, SO_SNDTIMEO, &timeout, sizeof timeout);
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
  if (method != "GET" && !head) {
    reply(fd, "405 Method Not Allowed", "text/plain", "only GET and HEAD\n");
    return;
  }
  if (target == "/" || target == "/index.html" || target == "/view.html") {
    reply(fd, "200 OK", "text/html; charset=utf-8", page, !head);
    return;
  }
  if (target == "/animation.glb") {
    std::error_code ec;
    const std::string problem = regular_file_problem(glb, "animation");
    const std::uintmax_t size = problem.empty() ? fs::file_size(glb, ec) : 0;
    std::ifstream in(glb, std::ios::binary);
    if (!problem.empty() || ec || size > kMaxGlbBytes || !in) {
      reply(fd, "404 Not Found", "text/plain", (problem.empty() ? glb.string() + ": cannot be read" : problem) + "\n");
      return;
    }
    if (!send_header(fd, "200 OK", "model/gltf-binary", size) || head) return;
    std::vector<char> chunk(1 << 16);
    for (std::uintmax_t left = size; left > 0;) {
      in.read(chunk.data(), std::streamsize(std::min<std::uintmax_t>(left, chunk.size())));
      const auto n = std::size_t(in.gcount());
      if (n == 0 || !send_all(fd, chunk.data(), n)) return;
      left -= n;
    }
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
  const fs::path glb = find_animation(run, vm.count("node") ? vm["node"].as<std::string>() : "");
  const std::string_view page = viewer_page();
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
    if (connections.load() >= 32) {  // too many at once: drop this one
      ::close(fd);
      continue;
    }
    ++connections;
    std::thread([fd, page, glb] {
      serve_one(fd, page, glb);
      ::close(fd);
      --connections;
    }).detach();
  }
}

}  // namespace twosq::cli
