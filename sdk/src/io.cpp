#include "twosq/io.hpp"

#include <signal.h>
#include <sys/stat.h>
#include <unistd.h>

#include <atomic>
#include <cerrno>
#include <charconv>
#include <cstring>
#include <fstream>
#include <mutex>
#include <regex>
#include <sstream>

#include "twosq/error.hpp"

namespace fs = std::filesystem;

namespace twosq {

std::string file_kind(const fs::path& path) {
  struct stat st {};
  if (::stat(path.c_str(), &st) != 0) {
    const int error = errno;
    struct stat link {};
    if (error == ELOOP) return "a symbolic link loop";
    if (error == ENAMETOOLONG) return "a path too long";
    if (error == ENOENT && ::lstat(path.c_str(), &link) == 0 && S_ISLNK(link.st_mode)) return "a broken symbolic link";
    if (error == ENOENT || error == ENOTDIR) return "missing";
    return "not readable (" + std::string(std::strerror(error)) + ")";
  }
  if (S_ISREG(st.st_mode)) return "a regular file";
  if (S_ISDIR(st.st_mode)) return "a directory";
  if (S_ISFIFO(st.st_mode)) return "a FIFO";
  if (S_ISSOCK(st.st_mode)) return "a socket";
  if (S_ISBLK(st.st_mode)) return "a block device";
  if (S_ISCHR(st.st_mode)) return "a character device";
  return "not a regular file";
}

bool is_regular(const fs::path& path) {
  struct stat st {};
  return ::stat(path.c_str(), &st) == 0 && S_ISREG(st.st_mode);
}

std::string regular_file_problem(const fs::path& path, const std::string& what) {
  if (is_regular(path)) return "";
  const std::string kind = file_kind(path);
  if (kind == "missing") return what + " '" + path.string() + "' not found";
  return what + " '" + path.string() + "' is " + kind + ", not a regular file";
}

void require_regular_file(const fs::path& path, const std::string& what) {
  if (is_regular(path)) return;
  const std::string kind = file_kind(path);
  if (kind == "missing") throw InputError(path.string() + ": no such " + what);
  throw InputError(path.string() + ": " + what + " is " + kind + ", not a regular file");
}

std::string read_whole_file(const fs::path& path, const std::string& what, std::uintmax_t max_bytes) {
  require_regular_file(path, what);
  std::error_code ec;
  const std::uintmax_t size = fs::file_size(path, ec);
  if (!ec && size > max_bytes)
    throw InputError(path.string() + ": " + what + " has " + std::to_string(size) + " bytes; the limit is " +
                     std::to_string(max_bytes));
  std::ifstream in(path, std::ios::binary);
  if (!in) throw InputError(path.string() + ": cannot open the " + what + " (" + std::strerror(errno) + ")");
  std::string content;
  content.resize(std::size_t(ec ? 0 : size));
  in.read(content.data(), std::streamsize(content.size()));
  content.resize(std::size_t(in.gcount()));
  return content;
}

namespace {

// The temporaries being written now, for a signal handler to remove: fixed slots (no allocation, no lock in the
// handler), claimed with an atomic flag. A write that finds every slot taken is simply not listed.
struct TemporarySlot {
  std::atomic<bool> used{false};
  std::atomic<bool> ready{false};
  char path[4096];
};
TemporarySlot temporary_slots[64];

int claim_slot(const fs::path& temporary) {
  const std::string& text = temporary.native();
  if (text.size() >= sizeof(TemporarySlot::path)) return -1;
  for (int i = 0; i < 64; ++i) {
    bool expected = false;
    if (temporary_slots[i].used.compare_exchange_strong(expected, true)) {
      std::memcpy(temporary_slots[i].path, text.c_str(), text.size() + 1);
      temporary_slots[i].ready.store(true);
      return i;
    }
  }
  return -1;
}

void release_slot(int slot) {
  if (slot < 0) return;
  temporary_slots[slot].ready.store(false);
  temporary_slots[slot].used.store(false);
}

extern "C" void on_interrupt(int signal) {
  for (auto& slot : temporary_slots)
    if (slot.ready.load()) ::unlink(slot.path);  // async-signal-safe
  ::_exit(128 + signal);
}

std::mutex& observer_mutex() {
  static std::mutex m;
  return m;
}
std::function<void(const fs::path&)>& observer() {
  static std::function<void(const fs::path&)> o;
  return o;
}

}  // namespace

bool is_temporary(const fs::path& path) {
  static const std::regex pattern(R"(^\..+\.tmp-[0-9]+-[0-9]+$)");
  return std::regex_match(path.filename().string(), pattern);
}

void remove_temporaries_on_interrupt() {
  struct sigaction action {};
  action.sa_handler = on_interrupt;
  sigemptyset(&action.sa_mask);
  for (int signal : {SIGINT, SIGTERM, SIGHUP}) ::sigaction(signal, &action, nullptr);
}

void observe_writes(std::function<void(const fs::path&)> o) {
  std::lock_guard<std::mutex> lock(observer_mutex());
  observer() = std::move(o);
}

void write_atomically(const fs::path& path, const std::function<void(const fs::path&)>& write) {
  static std::atomic<unsigned> counter{0};
  if (path.has_parent_path()) fs::create_directories(path.parent_path());
  std::string name = ".";  // (appended, not "." + …: gcc 12's -Wrestrict false positive)
  name.append(path.filename().string()).append(".tmp-").append(std::to_string(::getpid()));
  name.append("-").append(std::to_string(counter++));
  const fs::path temporary = path.parent_path() / name;
  const int slot = claim_slot(temporary);
  try {
    write(temporary);
    if (!fs::exists(temporary)) throw Error(path.string() + ": writer produced no file");
    fs::rename(temporary, path);
  } catch (...) {
    std::error_code ignored;
    fs::remove(temporary, ignored);
    release_slot(slot);
    throw;
  }
  release_slot(slot);
  std::function<void(const fs::path&)> notify;
  {
    std::lock_guard<std::mutex> lock(observer_mutex());
    notify = observer();
  }
  if (notify) notify(path);  // outside the lock: an observer may write files itself
}

void write_file_atomically(const fs::path& path, const std::string& content) {
  write_atomically(path, [&](const fs::path& tmp) {
    std::ofstream out(tmp, std::ios::binary);
    out.write(content.data(), std::streamsize(content.size()));
    out.close();
    if (!out) throw Error(path.string() + ": cannot write (" + std::strerror(errno) + ")");
  });
}

// ---- .npy -----------------------------------------------------------------------------------------

void write_npy(const fs::path& path, const FeatureMatrix& values) {
  std::string header = "{'descr': '<f4', 'fortran_order': False, 'shape': (" + std::to_string(values.rows()) + ", " +
                       std::to_string(values.cols()) + "), }";
  const std::size_t preamble = 10;  // magic(6) + version(2) + header length(2)
  header.append(64 - (preamble + header.size() + 1) % 64, ' ');
  header += '\n';
  std::string out = "\x93NUMPY";
  out += char(1), out += char(0);
  out += char(header.size() & 0xff), out += char((header.size() >> 8) & 0xff);
  out += header;
  static_assert(sizeof(float) == 4);
  out.append(reinterpret_cast<const char*>(values.data()), std::size_t(values.size()) * sizeof(float));
  write_file_atomically(path, out);
}

FeatureMatrix read_npy(const fs::path& path) {
  require_regular_file(path, "features file");
  std::ifstream in(path, std::ios::binary);
  if (!in) throw InputError(path.string() + ": cannot open");
  char magic[10];
  if (!in.read(magic, 10) || std::memcmp(magic, "\x93NUMPY", 6) != 0 || magic[6] != 1)
    throw InputError(path.string() + ": not a version 1 .npy file");
  const std::size_t header_length = std::uint8_t(magic[8]) | (std::size_t(std::uint8_t(magic[9])) << 8);
  std::string header(header_length, '\0');
  if (!in.read(header.data(), std::streamsize(header_length))) throw InputError(path.string() + ": truncated header");
  std::smatch m;
  if (header.find("'descr': '<f4'") == std::string::npos || header.find("'fortran_order': False") == std::string::npos)
    throw InputError(path.string() + ": expected little-endian float32 in C order, header is " + header);
  static const std::regex shape_re(R"('shape': \((\d+),\s*(\d*)\))");
  if (!std::regex_search(header, m, shape_re)) throw InputError(path.string() + ": expected a 1-D or 2-D shape");
  auto dimension = [&](const std::string& text) {
    std::uint64_t v = 0;
    const auto [end, ec] = std::from_chars(text.data(), text.data() + text.size(), v);
    if (ec != std::errc() || end != text.data() + text.size() || v > (std::uint64_t(1) << 40))
      throw InputError(path.string() + ": shape dimension " + text + " is too large");
    return v;
  };
  const std::uint64_t rows = dimension(m[1]), cols = m[2].length() ? dimension(m[2]) : 1;
  // The data must be exactly what the shape says: never allocate for a shape the file does not hold.
  std::error_code ec;
  const std::uintmax_t size = fs::file_size(path, ec), offset = 10 + header_length;
  const std::uintmax_t data_bytes = !ec && size >= offset ? size - offset : 0;
  const bool exact = cols == 0 ? data_bytes == 0
                               : rows <= data_bytes / sizeof(float) / cols && rows * cols * sizeof(float) == data_bytes;
  if (!exact)
    throw InputError(path.string() + ": the shape (" + std::to_string(rows) + ", " + std::to_string(cols) +
                     ") needs rows × columns × 4 bytes of float32 data, the file has " + std::to_string(data_bytes));
  FeatureMatrix values{Index(rows), Index(cols)};
  if (!in.read(reinterpret_cast<char*>(values.data()), std::streamsize(values.size() * sizeof(float))))
    throw InputError(path.string() + ": truncated data (expected " + std::to_string(rows) + "x" + std::to_string(cols) +
                     " float32)");
  return values;
}

// ---- correspondences.csv ----------------------------------------------------------------------------

void write_correspondences_csv(const fs::path& path, const Correspondences& c) {
  std::ostringstream out;
  out << "source,target,confidence\n";
  out.precision(9);  // enough for float32 confidences to round-trip
  for (Index k = 0; k < c.size(); ++k) out << c.source[k] << ',' << c.target[k] << ',' << c.confidence[k] << '\n';
  write_file_atomically(path, out.str());
}

Correspondences read_correspondences_csv(const fs::path& path) {
  require_regular_file(path, "correspondence file");
  std::ifstream in(path);
  if (!in) throw InputError(path.string() + ": cannot open correspondence file");
  std::string line;
  int line_no = 0;
  auto where = [&] { return path.string() + ":" + std::to_string(line_no) + ": "; };
  auto strip = [](std::string& s) {
    while (!s.empty() && (s.back() == '\r' || s.back() == ' ')) s.pop_back();
  };
  if (!std::getline(in, line))
    throw InputError(path.string() + ": empty file, expected header source,target,confidence");
  ++line_no;
  strip(line);
  if (line.rfind("\xEF\xBB\xBF", 0) == 0) line.erase(0, 3);  // a UTF-8 byte-order mark (spreadsheet exports)
  const bool with_confidence = line == "source,target,confidence";
  if (!with_confidence && line != "source,target")
    throw InputError(where() + "expected header 'source,target,confidence' or 'source,target', got '" + line + "'");
  std::vector<int> s, t;
  std::vector<float> conf;
  while (std::getline(in, line)) {
    ++line_no;
    strip(line);
    if (line.empty()) continue;
    const auto c1 = line.find(',');
    const auto c2 = c1 == std::string::npos ? c1 : line.find(',', c1 + 1);
    const bool fields_ok = with_confidence ? c1 != std::string::npos && c2 != std::string::npos &&
                                                 line.find(',', c2 + 1) == std::string::npos
                                           : c1 != std::string::npos && c2 == std::string::npos;
    if (!fields_ok)
      throw InputError(where() +
                       (with_confidence ? "expected 3 fields 'source,target,confidence', got '"
                                        : "expected 2 fields 'source,target', got '") +
                       line + "'");
    auto parse_id = [&](std::string_view field, const char* name) {
      int v = 0;
      auto [p, ec] = std::from_chars(field.data(), field.data() + field.size(), v);
      if (ec == std::errc::result_out_of_range && p == field.data() + field.size())
        throw InputError(where() + name + " id '" + std::string(field) + "' is out of range (at most 2147483647)");
      if (ec != std::errc() || p != field.data() + field.size())
        throw InputError(where() + name + " id '" + std::string(field) + "' is not an integer");
      return v;
    };
    const std::string_view sv(line);
    s.push_back(parse_id(sv.substr(0, c1), "source"));
    if (!with_confidence) {
      t.push_back(parse_id(sv.substr(c1 + 1), "target"));
      conf.push_back(1.0f);
      continue;
    }
    t.push_back(parse_id(sv.substr(c1 + 1, c2 - c1 - 1), "target"));
    const std::string cf(sv.substr(c2 + 1));
    char* end = nullptr;
    const float v = std::strtof(cf.c_str(), &end);
    if (cf.empty() || end != cf.c_str() + cf.size())
      throw InputError(where() + "confidence '" + cf + "' is not a number");
    conf.push_back(v);
  }
  Correspondences c;
  c.source = Eigen::Map<Eigen::VectorXi>(s.data(), Index(s.size()));
  c.target = Eigen::Map<Eigen::VectorXi>(t.data(), Index(t.size()));
  c.confidence = Eigen::Map<Eigen::VectorXf>(conf.data(), Index(conf.size()));
  return c;
}

}  // namespace twosq
