// File formats of the run directory (fixed; other tools read them) and atomic writing.
#pragma once
#include <cstdint>
#include <filesystem>
#include <functional>
#include <string>

#include "twosq/types.hpp"

namespace twosq {

/// What a path names, for messages: "a regular file", "a directory", "a FIFO", "a socket", "a block device",
/// "a character device", "a broken symbolic link", "a symbolic link loop", "a path too long", "missing" (or
/// "not readable (<reason>)"). Never throws.
std::string file_kind(const std::filesystem::path& path);
/// True when the path names a regular file (symbolic links followed). Never throws.
bool is_regular(const std::filesystem::path& path);
/// Why `path` cannot be read as a `what` ("mesh file '<path>' not found", "mesh file '<path>' is a FIFO, not a
/// regular file"), or "" when it names a regular file: FIFOs, devices and link loops would hang a reader or feed
/// it without end. For checks at configure time (params.error).
std::string regular_file_problem(const std::filesystem::path& path, const std::string& what);
/// Throws InputError "<path>: <what> is <kind>, not a regular file" (or "<path>: no such <what>") unless the
/// path names a regular file.
void require_regular_file(const std::filesystem::path& path, const std::string& what);
/// The whole of a regular file (require_regular_file first); InputError when it holds more than max_bytes,
/// naming both sizes.
std::string read_whole_file(const std::filesystem::path& path, const std::string& what, std::uintmax_t max_bytes);

/// Writes a file atomically: `write` fills a temporary file next to `path`, which is renamed onto `path` only if
/// `write` returns normally. On any exception the temporary file is removed and `path` is left as it was. The
/// temporary is hidden and ends in no output's extension (".frame_0001.ply.tmp-<pid>-<n>"), so no output
/// pattern (*.ply) matches a file a killed run left behind; is_temporary() recognises them, and an interrupt
/// removes the live ones (remove_temporaries_on_interrupt).
void write_atomically(const std::filesystem::path& path,
                      const std::function<void(const std::filesystem::path& temporary)>& write);
/// True for the name of a temporary write_atomically makes.
bool is_temporary(const std::filesystem::path& path);
/// Installs handlers for SIGINT, SIGTERM and SIGHUP that remove the temporaries being written at that moment and
/// end the process with exit code 128 + the signal (130, 143, 129). For programs (the twosq CLI), not plugins.
void remove_temporaries_on_interrupt();
/// Calls `observer(path)` after every file write_atomically completes (nullptr: none). The runner records
/// what a run wrote with it.
void observe_writes(std::function<void(const std::filesystem::path&)> observer);
/// Same, for text or binary content held in memory.
void write_file_atomically(const std::filesystem::path& path, const std::string& content);

/// Features as NumPy .npy (format 1.0, little-endian float32, C order, shape (N, D)).
void write_npy(const std::filesystem::path& path, const FeatureMatrix& values);
FeatureMatrix read_npy(const std::filesystem::path& path);

/// Correspondences as CSV with header `source,target,confidence` and zero-based vertex ids.
void write_correspondences_csv(const std::filesystem::path& path, const Correspondences& c);
/// Reads such a CSV (or one with the header `source,target` and two columns: confidence 1; a UTF-8 byte-order
/// mark before the header is skipped); errors name the file and line. Ids are not range-checked against the
/// meshes here (see validate()).
Correspondences read_correspondences_csv(const std::filesystem::path& path);

}  // namespace twosq
