// What a plugin library's code is, as the node cache keys on it: the content of the library and of the libraries it
// needs that ship with it. A plugin changed and rebuilt under the same version string has another fingerprint, so
// results its old code computed are not served for it.
#pragma once
#include <filesystem>
#include <string>

namespace twosq::core {

/// 32 hex digits: a 128-bit hash of the content of `library` and of the shared libraries it needs (its DT_NEEDED
/// entries, transitively, as this process has them loaded) that are not system libraries — everything but what
/// lies under /lib, /lib64, /usr/lib or /usr/lib64; twosquared's own libtwosq_* count wherever they lie — with
/// their file names (a needed library this process has not loaded is hashed by name). Each file is read once per
/// process. Throws twosq::Error when a file cannot be read.
std::string library_fingerprint(const std::filesystem::path& library);

}  // namespace twosq::core
