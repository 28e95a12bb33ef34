#pragma once
// Crash-safe file writing: write to a temporary name in the same directory, flush, then rename
// over the final name, so a reader never sees a torn file under a final name.
#include <cstdint>
#include <filesystem>
#include <functional>
#include <string>

namespace nbflip {

/// Calls write(tmpPath) and then renames tmpPath to `path`. If write throws, the temporary file
/// is removed and the error propagates as a std::runtime_error whose message names `path` where
/// it named the temporary file. Returns the size in bytes of the final file.
std::uint64_t writeAtomically(const std::filesystem::path& path,
                              const std::function<void(const std::filesystem::path& tmp)>& write);
/// Creates (or truncates) `path` and writes `contents` to it; throws naming the file and the
/// reason (errno: "No space left on device") if any byte is not written. No rename, no fsync:
/// writeAtomically adds those.
void writeFileBytes(const std::filesystem::path& path, const std::string& contents);
/// writeAtomically for an in-memory string.
std::uint64_t writeFileAtomically(const std::filesystem::path& path, const std::string& contents);
/// Appends one whole line (a '\n' is added) with a single write(2) on an O_APPEND descriptor.
/// A short write (a full disk) throws and takes the partial line off the end again.
void appendLine(const std::filesystem::path& path, const std::string& line);

}  // namespace nbflip
