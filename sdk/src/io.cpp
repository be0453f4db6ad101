#include "twosq/io.hpp"

#include <unistd.h>

#include <atomic>
#include <charconv>
#include <cstring>
#include <fstream>
#include <regex>
#include <sstream>

#include "twosq/error.hpp"

namespace fs = std::filesystem;

namespace twosq {

void write_atomically(const fs::path& path, const std::function<void(const fs::path&)>& write) {
  static std::atomic<unsigned> counter{0};
  if (path.has_parent_path()) fs::create_directories(path.parent_path());
  const fs::path temporary = path.parent_path() / (path.stem().string() + ".tmp-" + std::to_string(::getpid()) + "-" +
                                                   std::to_string(counter++) + path.extension().string());
  try {
    write(temporary);
    if (!fs::exists(temporary)) throw Error(path.string() + ": writer produced no file");
    fs::rename(temporary, path);
  } catch (...) {
    std::error_code ignored;
    fs::remove(temporary, ignored);
    throw;
  }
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
  const Index rows = std::stol(m[1]);
  const Index cols = m[2].length() ? std::stol(m[2]) : 1;
  FeatureMatrix values(rows, cols);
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
  if (line != "source,target,confidence")
    throw InputError(where() + "expected header 'source,target,confidence', got '" + line + "'");
  std::vector<int> s, t;
  std::vector<float> conf;
  while (std::getline(in, line)) {
    ++line_no;
    strip(line);
    if (line.empty()) continue;
    const auto c1 = line.find(','), c2 = line.find(',', c1 == std::string::npos ? c1 : c1 + 1);
    if (c1 == std::string::npos || c2 == std::string::npos || line.find(',', c2 + 1) != std::string::npos)
      throw InputError(where() + "expected 3 fields 'source,target,confidence', got '" + line + "'");
    auto parse_id = [&](std::string_view field, const char* name) {
      int v = 0;
      auto [p, ec] = std::from_chars(field.data(), field.data() + field.size(), v);
      if (ec != std::errc() || p != field.data() + field.size())
        throw InputError(where() + name + " id '" + std::string(field) + "' is not an integer");
      return v;
    };
    const std::string_view sv(line);
    s.push_back(parse_id(sv.substr(0, c1), "source"));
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
