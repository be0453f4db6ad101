#include "twosq/resources.hpp"

#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstdlib>
#include <fstream>
#include <string>
#include <thread>

#include "twosq/error.hpp"
#include "twosq/format.hpp"

namespace twosq {

namespace {

/// MemAvailable from /proc/meminfo, in bytes (0 when unknown).
std::uint64_t mem_available() {
  std::ifstream meminfo("/proc/meminfo");
  std::string key, unit;
  std::uint64_t kb = 0;
  while (meminfo >> key >> kb >> unit)
    if (key == "MemAvailable:") return kb * 1024;
  return 0;
}

/// The cgroup v2 (or v1) memory limit of this process, in bytes (0 when none).
std::uint64_t cgroup_limit() {
  for (const char* file : {"/sys/fs/cgroup/memory.max", "/sys/fs/cgroup/memory/memory.limit_in_bytes"}) {
    std::ifstream in(file);
    std::string text;
    if (in >> text && !text.empty() && std::isdigit(static_cast<unsigned char>(text[0]))) {
      const std::uint64_t v = std::strtoull(text.c_str(), nullptr, 10);
      if (v > 0 && v < (std::uint64_t(1) << 60)) return v;
    }
  }
  return 0;
}

/// "8G", "512M", "1000000" → bytes; 0 when malformed.
std::uint64_t parse_bytes(const std::string& text) {
  char* end = nullptr;
  const double v = std::strtod(text.c_str(), &end);
  if (end == text.c_str() || !(v > 0) || !std::isfinite(v)) return 0;
  double scale = 1;
  switch (std::toupper(static_cast<unsigned char>(*end))) {
    case 'K':
      scale = 1e3;
      break;
    case 'M':
      scale = 1e6;
      break;
    case 'G':
      scale = 1e9;
      break;
    case 'T':
      scale = 1e12;
      break;
    case '\0':
      break;
    default:
      return 0;
  }
  return std::uint64_t(std::min(v * scale, 1e18));
}

}  // namespace

int max_threads() { return int(std::max(4u, 4 * std::max(1u, std::thread::hardware_concurrency()))); }

std::uint64_t memory_budget() {
  if (const char* env = std::getenv("TWOSQ_MEMORY_BUDGET"))
    if (const std::uint64_t v = parse_bytes(env)) return v;
  std::uint64_t available = mem_available();
  if (const std::uint64_t limit = cgroup_limit(); limit && (!available || limit < available)) available = limit;
  return available ? available / 5 * 4 : std::uint64_t(8) << 30;  // unknown: 8 GiB
}

std::string memory_budget_source() {
  if (const char* env = std::getenv("TWOSQ_MEMORY_BUDGET"); env && parse_bytes(env)) return "TWOSQ_MEMORY_BUDGET";
  const std::uint64_t available = mem_available(), limit = cgroup_limit();
  if (limit && (!available || limit < available)) return "80 % of the cgroup's memory limit";
  return available ? "80 % of MemAvailable" : "a default, as MemAvailable is unknown";
}

void check_memory(double bytes, const std::string& who, const std::string& what, const std::string& advice) {
  const double budget = double(memory_budget());
  if (!(bytes > budget)) return;
  throw InputError(who + ": " + what + " needs about " + format_bytes(bytes) + "; the memory budget is " +
                   format_bytes(budget) + " (" + memory_budget_source() + ")" + advice);
}

}  // namespace twosq
