#pragma once
// Reading and writing whole files in tests.
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>

namespace nbflip::testing {

/// The bytes of a file; "" when it cannot be read.
inline std::string readFile(const std::filesystem::path& p) {
  std::ifstream in(p, std::ios::binary);
  std::stringstream s;
  s << in.rdbuf();
  return s.str();
}

inline void writeFile(const std::filesystem::path& p, const std::string& bytes) {
  std::ofstream(p, std::ios::binary) << bytes;
}

}  // namespace nbflip::testing
