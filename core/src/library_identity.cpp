#include "twosq/core/library_identity.hpp"

#include <elf.h>
#include <link.h>

#include <algorithm>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <map>
#include <mutex>
#include <set>

#include "twosq/core/node_cache.hpp"
#include "twosq/error.hpp"
#include "twosq/format.hpp"

namespace fs = std::filesystem;

namespace twosq::core {

namespace {

constexpr std::uintmax_t kMaxLibraryBytes = std::uintmax_t(1) << 30;

/// What is read of one library file: its content hash and the names it needs.
struct FileFacts {
  std::string hash;
  std::vector<std::string> needed;
};

std::string hex128(const std::string& bytes) {
  const std::uint64_t a = fnv1a(bytes.data(), bytes.size()),
                      b = fnv1a(bytes.data(), bytes.size(), kFnv1aOffset ^ 0x9e3779b97f4a7c15ull);
  char digits[33];
  std::snprintf(digits, sizeof digits, "%016llx%016llx", static_cast<unsigned long long>(a),
                static_cast<unsigned long long>(b));
  return digits;
}

/// The DT_NEEDED names of the ELF64 shared object in `bytes`; none when it is not one or its headers do not fit it.
std::vector<std::string> needed_names(const std::string& bytes) {
  std::vector<std::string> out;
  const auto fits = [&](std::uint64_t offset, std::uint64_t length) {
    return offset <= bytes.size() && length <= bytes.size() - offset;
  };
  Elf64_Ehdr h{};
  if (!fits(0, sizeof h)) return out;
  std::memcpy(&h, bytes.data(), sizeof h);
  if (std::memcmp(h.e_ident, ELFMAG, SELFMAG) != 0 || h.e_ident[EI_CLASS] != ELFCLASS64 ||
      h.e_phentsize != sizeof(Elf64_Phdr) || !fits(h.e_phoff, std::uint64_t(h.e_phnum) * sizeof(Elf64_Phdr)))
    return out;
  std::vector<Elf64_Phdr> segments(h.e_phnum);
  std::memcpy(segments.data(), bytes.data() + h.e_phoff, segments.size() * sizeof(Elf64_Phdr));
  const auto dynamic =
      std::find_if(segments.begin(), segments.end(), [](const Elf64_Phdr& p) { return p.p_type == PT_DYNAMIC; });
  if (dynamic == segments.end() || !fits(dynamic->p_offset, dynamic->p_filesz)) return out;
  std::uint64_t strtab = 0, strsz = 0;
  std::vector<std::uint64_t> names;
  for (std::uint64_t at = 0; at + sizeof(Elf64_Dyn) <= dynamic->p_filesz; at += sizeof(Elf64_Dyn)) {
    Elf64_Dyn d{};
    std::memcpy(&d, bytes.data() + dynamic->p_offset + at, sizeof d);
    if (d.d_tag == DT_NULL) break;
    if (d.d_tag == DT_NEEDED) names.push_back(d.d_un.d_val);
    if (d.d_tag == DT_STRTAB) strtab = d.d_un.d_ptr;
    if (d.d_tag == DT_STRSZ) strsz = d.d_un.d_val;
  }
  // DT_STRTAB is an address: in the file it lies where the loadable segment holding that address does.
  for (const Elf64_Phdr& p : segments) {
    if (p.p_type != PT_LOAD || strtab < p.p_vaddr || strtab - p.p_vaddr >= p.p_filesz) continue;
    const std::uint64_t offset = p.p_offset + (strtab - p.p_vaddr);
    if (!fits(offset, strsz)) return out;
    for (const std::uint64_t name : names)
      if (name < strsz) {
        const char* s = bytes.data() + offset + name;
        out.emplace_back(s, ::strnlen(s, std::size_t(strsz - name)));
      }
    break;
  }
  return out;
}

/// Reads a library once per process (by canonical path).
const FileFacts& facts(const fs::path& canonical) {
  static std::mutex mutex;
  static std::map<fs::path, FileFacts> known;
  const std::lock_guard<std::mutex> lock(mutex);
  if (const auto it = known.find(canonical); it != known.end()) return it->second;
  std::error_code ec;
  const std::uintmax_t size = fs::file_size(canonical, ec);
  if (ec || !fs::is_regular_file(canonical, ec))
    throw Error(canonical.string() + ": cannot read the library to fingerprint it for the node cache");
  if (size > kMaxLibraryBytes)
    throw Error(canonical.string() + ": " + std::to_string(size) + " bytes; a library over 1 GiB is not fingerprinted");
  std::string bytes(std::size_t(size), '\0');
  std::ifstream in(canonical, std::ios::binary);
  if (!in.read(bytes.data(), std::streamsize(size)))
    throw Error(canonical.string() + ": cannot read the library to fingerprint it for the node cache");
  return known.emplace(canonical, FileFacts{hex128(bytes), needed_names(bytes)}).first->second;
}

/// The libraries this process has loaded, by file name.
std::map<std::string, fs::path> loaded_by_name() {
  std::map<std::string, fs::path> out;
  ::dl_iterate_phdr(
      [](dl_phdr_info* info, std::size_t, void* data) {
        if (info->dlpi_name && *info->dlpi_name) {
          const fs::path path(info->dlpi_name);
          static_cast<std::map<std::string, fs::path>*>(data)->emplace(path.filename().string(), path);
        }
        return 0;
      },
      &out);
  return out;
}

bool is_system_library(const fs::path& canonical) {
  if (canonical.filename().string().rfind("libtwosq_", 0) == 0) return false;
  const std::string s = canonical.string();
  for (const char* dir : {"/lib/", "/lib64/", "/usr/lib/", "/usr/lib64/"})
    if (s.rfind(dir, 0) == 0) return true;
  return false;
}

/// `library` first, then the non-system libraries it needs (sorted), and the needed names this process has not
/// loaded.
std::vector<fs::path> walk(const fs::path& library, std::set<std::string>& unloaded) {
  const fs::path first = fs::weakly_canonical(library);
  const auto loaded = loaded_by_name();
  std::set<fs::path> found;
  std::vector<fs::path> queue{first};
  while (!queue.empty()) {
    const fs::path at = queue.back();
    queue.pop_back();
    for (const std::string& name : facts(at).needed) {
      const auto it = loaded.find(name);
      if (it == loaded.end()) {
        unloaded.insert(name);
        continue;
      }
      std::error_code ec;
      const fs::path canonical = fs::weakly_canonical(it->second, ec);
      if (ec || canonical == first || is_system_library(canonical) || !found.insert(canonical).second) continue;
      queue.push_back(canonical);
    }
  }
  std::vector<fs::path> out{first};
  out.insert(out.end(), found.begin(), found.end());
  return out;
}

}  // namespace

std::string library_fingerprint(const fs::path& library) {
  std::set<std::string> unloaded;
  std::string text = "twosq library fingerprint 1\n";
  for (const fs::path& file : walk(library, unloaded))
    text += file.filename().string() + " " + facts(file).hash + "\n";  // names, not places: a moved build is the same
  for (const std::string& name : unloaded) text += name + " (not loaded)\n";
  return hex128(text);
}

}  // namespace twosq::core
