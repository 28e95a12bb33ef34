#pragma once
// What the fuzz targets share: a failed property aborts (libFuzzer and the regression tests both
// report an abort as a crash, with the message), and inputs that only a file path can reach are
// written to one scratch file per process.
#include <unistd.h>

#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <string>
#include <string_view>

namespace nbflip::fuzz {

[[noreturn]] inline void fail(const std::string& what) {
  std::fprintf(stderr, "fuzz property violated: %s\n", what.c_str());
  std::abort();
}

inline void check(bool ok, const std::string& what) {
  if (!ok) fail(what);
}

inline std::string_view bytes(const std::uint8_t* data, std::size_t size) {
  return {reinterpret_cast<const char*>(data), size};
}

/// A file in the temp directory named after this process, rewritten for every input and removed
/// at exit. The readers under test take paths (assimp picks its importer by the extension, HDF5
/// opens files), so the bytes go through the file system.
class ScratchFile {
 public:
  explicit ScratchFile(const std::string& stem) : stem_(stem) {}
  ~ScratchFile() {
    std::error_code ec;
    if (!path_.empty()) std::filesystem::remove(path_, ec);
  }
  ScratchFile(const ScratchFile&) = delete;
  ScratchFile& operator=(const ScratchFile&) = delete;

  /// Writes `content` under the name STEM-PID.EXT (replacing the previous input) and returns it.
  const std::filesystem::path& write(std::string_view content, const std::string& extension) {
    std::error_code ec;
    if (!path_.empty()) std::filesystem::remove(path_, ec);
    path_ = std::filesystem::temp_directory_path() /
            (stem_ + "-" + std::to_string(::getpid()) + "." + extension);
    std::ofstream out(path_, std::ios::binary | std::ios::trunc);
    out.write(content.data(), static_cast<std::streamsize>(content.size()));
    out.close();
    check(static_cast<bool>(out), "cannot write the scratch file " + path_.string());
    return path_;
  }

 private:
  std::string stem_;
  std::filesystem::path path_;
};

/// The file name extension a mesh upload of these bytes would carry, from its content, so that
/// corpus and regression files are plain mesh files: "ply" when it starts like PLY, "stl" for an
/// ASCII STL ("solid") or anything binary, "obj" for other text.
inline std::string meshExtensionFor(std::string_view content) {
  if (content.substr(0, 3) == "ply") return "ply";
  if (content.substr(0, 5) == "solid") return "stl";
  for (unsigned char c : content.substr(0, 128))
    if (c < 0x09 || (c > 0x0d && c < 0x20) || c >= 0x7f) return "stl";
  return "obj";
}

}  // namespace nbflip::fuzz
