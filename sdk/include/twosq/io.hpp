// File formats of the run directory (fixed; other tools read them) and atomic writing.
#pragma once
#include <filesystem>
#include <functional>
#include <string>

#include "twosq/types.hpp"

namespace twosq {

/// Writes a file atomically: `write` fills a temporary file next to `path` (same extension, so
/// format-by-extension writers work), which is renamed onto `path` only if `write` returns normally.
/// On any exception the temporary file is removed and `path` is left as it was.
void write_atomically(const std::filesystem::path& path,
                      const std::function<void(const std::filesystem::path& temporary)>& write);
/// Same, for text or binary content held in memory.
void write_file_atomically(const std::filesystem::path& path, const std::string& content);

/// Features as NumPy .npy (format 1.0, little-endian float32, C order, shape (N, D)).
void write_npy(const std::filesystem::path& path, const FeatureMatrix& values);
FeatureMatrix read_npy(const std::filesystem::path& path);

/// Correspondences as CSV with header `source,target,confidence` and zero-based vertex ids.
void write_correspondences_csv(const std::filesystem::path& path, const Correspondences& c);
/// Reads such a CSV; errors name the file and line. Ids are not range-checked here (see validate()).
Correspondences read_correspondences_csv(const std::filesystem::path& path);

}  // namespace twosq
