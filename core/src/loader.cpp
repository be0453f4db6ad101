#include "twosq/core/loader.hpp"

#include <dlfcn.h>
#include <elf.h>
#include <link.h>
#include <sys/stat.h>

#include <algorithm>
#include <boost/dll/runtime_symbol_info.hpp>
#include <boost/dll/shared_library.hpp>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <map>
#include <mutex>
#include <nlohmann/json.hpp>

#include "twosq/error.hpp"
#include "twosq/format.hpp"
#include "twosq/io.hpp"

namespace fs = std::filesystem;
using nlohmann::json;

namespace twosq::core {

namespace {

// ---- loaded libraries (process-wide, never unloaded) ------------------------------------------------------

/// A library whose handshake passed, with the types its register function registered.
struct LoadedLibrary {
  const PluginInfo* info = nullptr;
  std::map<std::string, StageType, std::less<>> types;
  std::vector<std::string> order;  // registration order
};

std::mutex& loader_mutex() {
  static auto* m = new std::mutex();
  return *m;
}

// Plugin objects, their vtables and their std::function factories point into the libraries: deliberately
// never destroyed.
std::vector<boost::dll::shared_library>& handles() {
  static auto* h = new std::vector<boost::dll::shared_library>();
  return *h;
}

std::map<fs::path, LoadedLibrary>& loaded() {
  static auto* l = new std::map<fs::path, LoadedLibrary>();
  return *l;
}

class CollectingRegistrar final : public Registrar {
 public:
  CollectingRegistrar(LoadedLibrary& library, const fs::path& path) : library_(library), path_(path) {}
  void add_type(StageType type) override {
    if (library_.types.count(type.name))
      throw PluginError(path_.string() + ": registers plugin type '" + type.name + "' twice");
    library_.order.push_back(type.name);
    const std::string name = type.name;
    library_.types.emplace(name, std::move(type));
  }

 private:
  LoadedLibrary& library_;
  const fs::path& path_;
};

#if defined(__x86_64__)
constexpr int kMachine = EM_X86_64;
#elif defined(__aarch64__)
constexpr int kMachine = EM_AARCH64;
#else
constexpr int kMachine = EM_NONE;  // not checked
#endif

/// Why the file cannot be a shared library for this process, or "": dlopen maps what the ELF headers
/// describe, and a truncated or foreign file makes it fault (SIGBUS) instead of failing.
std::string elf_problem(const fs::path& path) {
  std::ifstream in(path, std::ios::binary);
  std::error_code ec;
  const std::uintmax_t size = fs::file_size(path, ec);
  if (!in || ec) return "cannot read the file";
  Elf64_Ehdr h{};
  if (size < sizeof h || !in.read(reinterpret_cast<char*>(&h), sizeof h)) return "not an ELF file (too short)";
  if (std::memcmp(h.e_ident, ELFMAG, SELFMAG) != 0) return "not an ELF file";
  if (h.e_ident[EI_CLASS] != ELFCLASS64 || h.e_ident[EI_DATA] != ELFDATA2LSB)
    return "an ELF file of another class or byte order";
  if (h.e_type != ET_DYN) return "not a shared library (ELF type " + std::to_string(h.e_type) + ")";
  if (kMachine != EM_NONE && h.e_machine != kMachine)
    return "a library for another machine (ELF machine " + std::to_string(h.e_machine) + ")";
  auto beyond = [&](std::uint64_t offset, std::uint64_t bytes) { return offset > size || bytes > size - offset; };
  if (h.e_phentsize != sizeof(Elf64_Phdr) || h.e_phnum == 0 ||
      beyond(h.e_phoff, std::uint64_t(h.e_phnum) * h.e_phentsize))
    return "a damaged ELF file (its program headers lie outside it)";
  if (h.e_shoff != 0 && beyond(h.e_shoff, std::uint64_t(h.e_shnum) * h.e_shentsize))
    return "truncated (" + std::to_string(size) + " bytes; its section headers end at " +
           std::to_string(h.e_shoff + std::uint64_t(h.e_shnum) * h.e_shentsize) + ")";
  in.seekg(std::streamoff(h.e_phoff));
  for (int i = 0; i < h.e_phnum; ++i) {
    Elf64_Phdr p{};
    if (!in.read(reinterpret_cast<char*>(&p), sizeof p)) return "a damaged ELF file (unreadable program header)";
    if ((p.p_type == PT_LOAD || p.p_type == PT_DYNAMIC) && beyond(p.p_offset, p.p_filesz))
      return "truncated (" + std::to_string(size) + " bytes; a segment ends at " +
             std::to_string(p.p_offset + p.p_filesz) + ")";
  }
  return "";
}

/// The handshake symbol, checked: present, not at address 0, a data object at least as large as PluginInfo.
const PluginInfo& entry_point(const boost::dll::shared_library& lib, const fs::path& library) {
  if (!lib.has(TWOSQ_PLUGIN_SYMBOL))
    throw PluginError(library.string() + ": not a twosquared plugin: it exports no entry point '" TWOSQ_PLUGIN_SYMBOL
                                         "' (define one with TWOSQ_PLUGIN)");
  void* address = ::dlsym(lib.native(), TWOSQ_PLUGIN_SYMBOL);
  Dl_info info{};
  void* entry = nullptr;  // the ElfW(Sym) of the symbol
  const bool found = address && ::dladdr1(address, &info, &entry, RTLD_DL_SYMENT) && entry;
  const auto* symbol = static_cast<const ElfW(Sym)*>(entry);
  if (!found)
    throw PluginError(library.string() + ": its entry point '" TWOSQ_PLUGIN_SYMBOL "' is not an object in the library");
  if (ELF64_ST_TYPE(symbol->st_info) != STT_OBJECT || symbol->st_size < sizeof(PluginInfo))
    throw PluginError(library.string() + ": its entry point '" TWOSQ_PLUGIN_SYMBOL "' is " +
                      (ELF64_ST_TYPE(symbol->st_info) == STT_FUNC ? std::string("a function")
                                                                  : std::to_string(symbol->st_size) + " bytes") +
                      ", not a PluginInfo (" + std::to_string(sizeof(PluginInfo)) +
                      " bytes; define it with TWOSQ_PLUGIN)");
  return *static_cast<const PluginInfo*>(address);
}

/// Why a plugin built against SDK `version` cannot be loaded by this twosq, or "": another major version, or a newer
/// minor one (its headers may declare what this twosq does not provide). A patch level never matters.
std::string sdk_version_problem(const char* version) {
  const std::string here = "this twosq's SDK is " TWOSQ_SDK_VERSION;
  unsigned major = 0, minor = 0, patch = 0;
  int used = 0;
  const std::string text = version ? std::string(version, ::strnlen(version, 64)) : std::string();
  if (!version || std::sscanf(text.c_str(), "%u.%u.%u%n", &major, &minor, &patch, &used) != 3 ||
      std::size_t(used) != text.size())
    return "plugin names no SDK version of the form major.minor.patch ('" + text + "'; " + here +
           "); rebuild the plugin against this SDK";
  if (major != TWOSQ_SDK_VERSION_MAJOR || minor > TWOSQ_SDK_VERSION_MINOR)
    return "plugin built against twosquared SDK " + text + ", " + here +
           " (a plugin needs the same major version and a minor one no newer); rebuild the plugin against this SDK";
  return "";
}

/// Opens the library once per process (handshake, then its register function). `library` is the path as
/// named (for messages), `canonical` its canonical form.
const LoadedLibrary& open(const fs::path& library, const fs::path& canonical) {
  std::lock_guard<std::mutex> lock(loader_mutex());
  if (auto it = loaded().find(canonical); it != loaded().end()) return it->second;
  if (const std::string problem = elf_problem(canonical); !problem.empty())
    throw PluginError(library.string() + ": cannot load plugin: " + problem);
  boost::dll::shared_library lib;
  try {
    lib.load(canonical, boost::dll::load_mode::rtld_now | boost::dll::load_mode::rtld_local);
  } catch (const std::exception& e) {
    throw PluginError(library.string() + ": cannot load plugin: " + e.what());
  }
  const PluginInfo& info = entry_point(lib, library);
  // abi_version first: nothing else of a foreign layout may be read.
  if (info.abi_version != TWOSQ_ABI_VERSION)
    throw PluginError(library.string() + ": plugin ABI version " + std::to_string(info.abi_version) +
                      " does not match this twosq (ABI version " + std::to_string(TWOSQ_ABI_VERSION) +
                      ", SDK " TWOSQ_SDK_VERSION "); rebuild the plugin against this SDK");
  if (const std::string problem = sdk_version_problem(info.sdk_version); !problem.empty())
    throw PluginError(library.string() + ": " + problem);
  if (!info.register_types) throw PluginError(library.string() + ": plugin has no register function");
  // Keep the library before registering: even a registration that fails half-way leaves factories
  // that point into it.
  handles().push_back(std::move(lib));
  LoadedLibrary entry;
  entry.info = &info;
  CollectingRegistrar registrar(entry, library);
  info.register_types(registrar);
  return loaded().emplace(canonical, std::move(entry)).first->second;
}

// ---- descriptions -----------------------------------------------------------------------------------------

/// What a library provides, as the registry needs it.
struct Description {
  std::string plugin, version;
  std::vector<RegisteredType> types;  // library and factory not set
};

Description describe(const fs::path& library, const fs::path& canonical) {
  const LoadedLibrary& lib = open(library, canonical);
  Description d{lib.info->name ? lib.info->name : "", lib.info->version ? lib.info->version : "", {}};
  for (const std::string& name : lib.order) {
    const StageType& t = lib.types.at(name);
    std::unique_ptr<Stage> stage = t.create ? t.create() : nullptr;
    if (!stage || stage->kind() != t.kind)
      throw PluginError(library.string() + ": plugin type '" + name + "' created no stage or one of the wrong kind");
    RegisteredType r;
    r.kind = t.kind;
    r.name = t.name;
    r.doc = t.doc;
    r.params = stage->parameters();
    d.types.push_back(std::move(r));
  }
  return d;
}

void register_description(const Description& d, const fs::path& library, Registry& registry) {
  for (RegisteredType t : d.types) {
    t.library = library;
    t.plugin = d.plugin;
    t.plugin_version = d.version;
    registry.add(std::move(t));
  }
}

// ---- the registry cache -----------------------------------------------------------------------------------

/// What identifies a file's contents without reading it.
struct Stamp {
  std::uintmax_t size = 0;
  std::int64_t mtime_ns = 0;
  std::uint64_t inode = 0;
  bool operator==(const Stamp&) const = default;
};

std::optional<Stamp> stamp_of(const fs::path& path) {
  struct stat st {};
  if (::stat(path.c_str(), &st) != 0) return std::nullopt;
  return Stamp{std::uintmax_t(st.st_size), std::int64_t(st.st_mtim.tv_sec) * 1000000000 + st.st_mtim.tv_nsec,
               std::uint64_t(st.st_ino)};
}

json to_json(const Stamp& s) { return {{"size", s.size}, {"mtime_ns", s.mtime_ns}, {"inode", s.inode}}; }
Stamp stamp_from_json(const json& j) {
  return {j.at("size").get<std::uintmax_t>(), j.at("mtime_ns").get<std::int64_t>(), j.at("inode").get<std::uint64_t>()};
}

/// The twosquared libraries of this process (SDK and core): plugin descriptions are made with their code,
/// so the cache is valid only for the same files.
json host_stamp() {
  json host = json::array();
  for (const fs::path& p : {boost::dll::symbol_location_ptr(&twosq::format_value), boost::dll::this_line_location()}) {
    std::error_code ec;
    const fs::path canonical = fs::canonical(p, ec);
    const auto s = ec ? std::nullopt : stamp_of(canonical);
    host.push_back({{"file", canonical.string()}, {"stamp", s ? to_json(*s) : json()}});
  }
  return host;
}

json spec_to_json(const ParamSpec& s) {
  json j = {{"name", s.name},
            {"type", std::string(to_string(s.type))},
            {"doc", s.doc},
            {"min_exclusive", s.min_exclusive},
            {"max_exclusive", s.max_exclusive},
            {"integer_min", s.integer_min},
            {"integer_max", s.integer_max},
            {"choices", s.choices}};
  if (s.default_value) std::visit([&](const auto& v) { j["default"] = v; }, *s.default_value);
  if (s.min) j["min"] = *s.min;
  if (s.max) j["max"] = *s.max;
  if (s.list_size) j["list_size"] = *s.list_size;
  if (!s.renamed_from.empty()) j["renamed_from"] = s.renamed_from;
  return j;
}

ParamSpec spec_from_json(const json& j) {
  ParamSpec s;
  s.name = j.at("name").get<std::string>();
  const std::string type = j.at("type").get<std::string>();
  bool known = false;
  for (ParamType t : {ParamType::boolean, ParamType::integer, ParamType::real, ParamType::string, ParamType::path,
                      ParamType::choice, ParamType::real_list, ParamType::path_list})
    if (to_string(t) == type) s.type = t, known = true;
  if (!known) throw std::runtime_error("unknown parameter type " + type);
  s.doc = j.at("doc").get<std::string>();
  s.min_exclusive = j.at("min_exclusive").get<bool>();
  s.max_exclusive = j.at("max_exclusive").get<bool>();
  s.integer_min = j.at("integer_min").get<std::int64_t>();
  s.integer_max = j.at("integer_max").get<std::int64_t>();
  s.choices = j.at("choices").get<std::vector<std::string>>();
  if (j.contains("min")) s.min = j["min"].get<double>();
  if (j.contains("max")) s.max = j["max"].get<double>();
  if (j.contains("list_size")) s.list_size = j["list_size"].get<std::size_t>();
  if (j.contains("renamed_from")) s.renamed_from = j["renamed_from"].get<std::vector<std::string>>();
  if (j.contains("default")) {
    const json& d = j["default"];
    switch (s.type) {
      case ParamType::boolean:
        s.default_value = d.get<bool>();
        break;
      case ParamType::integer:
        s.default_value = d.get<std::int64_t>();
        break;
      case ParamType::real:
        s.default_value = d.get<double>();
        break;
      case ParamType::string:
      case ParamType::path:
      case ParamType::choice:
        s.default_value = d.get<std::string>();
        break;
      case ParamType::real_list:
        s.default_value = d.get<std::vector<double>>();
        break;
      case ParamType::path_list:
        s.default_value = d.get<std::vector<std::string>>();
        break;
    }
  }
  return s;
}

json description_to_json(const Description& d, const Stamp& stamp) {
  json types = json::array();
  for (const RegisteredType& t : d.types) {
    json params = json::array();
    for (const ParamSpec& s : t.params.specs()) params.push_back(spec_to_json(s));
    types.push_back({{"kind", to_string(t.kind)}, {"name", t.name}, {"doc", t.doc}, {"params", params}});
  }
  return {{"stamp", to_json(stamp)}, {"plugin", d.plugin}, {"version", d.version}, {"types", types}};
}

Description description_from_json(const json& j) {
  Description d{j.at("plugin").get<std::string>(), j.at("version").get<std::string>(), {}};
  for (const json& t : j.at("types")) {
    RegisteredType r;
    const auto kind = enum_from_string<StageKind>(t.at("kind").get<std::string>());
    if (!kind) throw std::runtime_error("unknown stage kind");
    r.kind = *kind;
    r.name = t.at("name").get<std::string>();
    r.doc = t.at("doc").get<std::string>();
    for (const json& p : t.at("params")) r.params.add(spec_from_json(p));
    d.types.push_back(std::move(r));
  }
  return d;
}

constexpr int kCacheFormat = 1;

/// The cache's libraries (canonical path → entry), or an empty object when the file is missing, unreadable,
/// of another format or made by other twosquared libraries.
json read_cache(const fs::path& path, const json& host) {
  std::error_code ec;
  if (!fs::is_regular_file(path, ec)) return json::object();
  try {
    std::ifstream in(path);
    const json j = json::parse(in);
    if (j.at("format") != kCacheFormat || j.at("abi") != TWOSQ_ABI_VERSION || j.at("host") != host)
      return json::object();
    return j.at("libraries");
  } catch (const std::exception&) {
    return json::object();  // damaged or half-written by a foreign writer: describe again
  }
}

void write_cache(const fs::path& path, const json& host, json libraries) {
  // Entries of files that no longer exist are dropped.
  for (auto it = libraries.begin(); it != libraries.end();) {
    std::error_code ec;
    if (!fs::exists(fs::path(it.key()), ec))
      it = libraries.erase(it);
    else
      ++it;
  }
  const json j = {{"format", kCacheFormat}, {"abi", TWOSQ_ABI_VERSION}, {"host", host}, {"libraries", libraries}};
  try {
    write_file_atomically(path, j.dump(1) + "\n");
  } catch (const std::exception&) {
    // A read-only or full cache location costs speed, never correctness: nothing to report.
  }
}

/// A library to register, and whether it was named itself (an error if bad) or found in a directory (skipped
/// with a warning if bad).
struct Candidate {
  fs::path path;
  bool named;
};

std::vector<Candidate> libraries_in(const std::vector<fs::path>& search_path, const Warn& warn) {
  std::vector<Candidate> out;
  for (const auto& entry : search_path) {
    std::error_code ec;
    if (is_regular(entry)) {
      out.push_back({entry, true});
      continue;
    }
    if (!fs::is_directory(entry, ec)) {
      if (warn) warn("plugin path entry " + entry.string() + " is " + file_kind(entry) + "; skipped");
      continue;
    }
    std::vector<fs::path> libraries;
    for (auto it = fs::directory_iterator(entry, ec); !ec && it != fs::directory_iterator(); it.increment(ec))
      if (it->path().extension() != ".so")
        continue;
      else if (is_regular(it->path()))
        libraries.push_back(it->path());
      else if (warn)
        warn(it->path().string() + " is " + file_kind(it->path()) + ", not a plugin library; skipped");
    if (ec && warn) warn("plugin directory " + entry.string() + ": " + ec.message() + "; the rest of it skipped");
    std::sort(libraries.begin(), libraries.end());
    for (auto& l : libraries) out.push_back({std::move(l), false});
  }
  return out;
}

}  // namespace

std::unique_ptr<Stage> RegisteredType::create() const {
  if (factory) return factory();
  std::error_code ec;
  const fs::path canonical = fs::canonical(library, ec);
  if (ec) throw PluginError(library.string() + ": cannot load plugin: no such file");
  const LoadedLibrary& lib = open(library, canonical);
  auto it = lib.types.find(name);
  if (it == lib.types.end() || it->second.kind != kind)
    throw PluginError(library.string() + ": no longer registers the " + to_string(kind) + " '" + name +
                      "' it was described with (it changed while twosq ran); run again");
  return it->second.create();
}

std::vector<fs::path> plugin_search_path() {
  std::vector<fs::path> path;
  // This function lives in libtwosq_core, which sits in <prefix>/lib (build tree or install prefix).
  path.push_back(boost::dll::this_line_location().parent_path() / "twosquared" / "plugins");
  if (const char* env = std::getenv("TWOSQ_PLUGIN_PATH")) {
    std::string_view rest(env);
    while (!rest.empty()) {
      const auto colon = rest.find(':');
      const std::string_view entry = rest.substr(0, colon);
      if (!entry.empty()) path.emplace_back(std::string(entry));
      if (colon == std::string_view::npos) break;
      rest.remove_prefix(colon + 1);
    }
  }
  return path;
}

fs::path twosq_executable() {
  return (boost::dll::this_line_location().parent_path() / TWOSQ_LIBDIR_TO_BINDIR / "twosq").lexically_normal();
}

std::optional<fs::path> registry_cache_path() {
  // One file per twosquared installation (build tree or prefix), so two of them never overwrite each other's
  // descriptions: named after the location of libtwosq_core (FNV-1a of its path).
  const std::string location = boost::dll::this_line_location().string();
  const std::uint64_t hash = fnv1a(location.data(), location.size());
  char hex[17];
  std::snprintf(hex, sizeof hex, "%016llx", static_cast<unsigned long long>(hash));
  const std::string file = "registry-abi" + std::to_string(TWOSQ_ABI_VERSION) + "-" + hex + ".json";
  if (const char* env = std::getenv("TWOSQ_REGISTRY_CACHE"))
    return *env ? std::optional<fs::path>(fs::path(env)) : std::nullopt;
  if (const char* xdg = std::getenv("XDG_CACHE_HOME"); xdg && *xdg) return fs::path(xdg) / "twosquared" / file;
  if (const char* home = std::getenv("HOME"); home && *home) return fs::path(home) / ".cache" / "twosquared" / file;
  return std::nullopt;
}

void load_plugin(const fs::path& library, Registry& registry) {
  std::error_code ec;
  const fs::path canonical = fs::canonical(library, ec);
  if (ec) throw PluginError(library.string() + ": cannot load plugin: no such file");
  if (registry.has_library(canonical)) return;  // the same file reached twice
  register_description(describe(library, canonical), library, registry);
}

void load_plugins(const std::vector<fs::path>& search_path, Registry& registry, const std::optional<fs::path>& cache,
                  const Warn& warn) {
  const json host = cache ? host_stamp() : json();
  json entries = cache ? read_cache(*cache, host) : json::object();
  bool changed = false;
  for (const auto& [library, named] : libraries_in(search_path, warn)) {
    std::error_code ec;
    const fs::path canonical = fs::canonical(library, ec);
    if (ec) throw PluginError(library.string() + ": cannot load plugin: no such file");
    if (registry.has_library(canonical)) continue;  // the same file reached twice
    const auto stamp = stamp_of(canonical);
    std::optional<Description> d;
    if (cache && stamp && entries.contains(canonical.string())) {
      try {
        const json& e = entries[canonical.string()];
        if (stamp_from_json(e.at("stamp")) == *stamp) d = description_from_json(e);
      } catch (const std::exception&) {
        d.reset();  // a damaged entry: describe again
      }
    }
    if (!d) {
      try {
        d = describe(library, canonical);
      } catch (const PluginError& e) {
        if (named) throw;
        if (warn) warn(std::string(e.what()) + "; skipped");
        continue;
      }
      if (cache && stamp) {
        entries[canonical.string()] = description_to_json(*d, *stamp);
        changed = true;
      }
    }
    register_description(*d, library, registry);
  }
  if (changed) write_cache(*cache, host, std::move(entries));
}

bool is_loaded(const fs::path& library) {
  std::lock_guard<std::mutex> lock(loader_mutex());
  std::error_code ec;
  return loaded().count(fs::canonical(library, ec)) > 0;
}

}  // namespace twosq::core
