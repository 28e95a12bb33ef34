#include "server/MeshUpload.h"

#include <algorithm>
#include <cctype>
#include <charconv>
#include <cstring>
#include <sstream>

namespace nbflip::server {

namespace {

std::string lowerExtension(std::string_view name) {
  const auto dot = name.rfind('.');
  if (dot == std::string_view::npos) return "";
  std::string ext(name.substr(dot + 1));
  std::transform(ext.begin(), ext.end(), ext.begin(),
                 [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  return ext;
}

/// Splits into lines without copying the whole upload.
template <typename F>
void forEachLine(std::string_view text, F&& f) {
  std::size_t start = 0;
  while (start < text.size()) {
    std::size_t end = text.find('\n', start);
    if (end == std::string_view::npos) end = text.size();
    std::string_view line = text.substr(start, end - start);
    if (!line.empty() && line.back() == '\r') line.remove_suffix(1);
    if (!f(line)) return;
    start = end + 1;
  }
}

std::string_view trimLeft(std::string_view s) {
  while (!s.empty() && (s.front() == ' ' || s.front() == '\t'))
    s.remove_prefix(1);
  return s;
}

std::size_t objTriangles(std::string_view text) {
  std::size_t triangles = 0;
  forEachLine(text, [&](std::string_view line) {
    line = trimLeft(line);
    if (line.size() > 2 && line[0] == 'f' && (line[1] == ' ' || line[1] == '\t')) {
      std::size_t corners = 0;
      bool inToken = false;
      for (char c : line.substr(1)) {
        const bool space = c == ' ' || c == '\t';
        if (!space && !inToken) ++corners;
        inToken = !space;
      }
      if (corners >= 3) triangles += corners - 2;  // a polygon fans into corners - 2 triangles
    }
    return true;
  });
  return triangles;
}

}  // namespace

MeshUploadCheck checkMeshUpload(std::string_view fileName, std::string_view content) {
  MeshUploadCheck check;
  const std::string ext = lowerExtension(fileName);
  if (ext != "obj" && ext != "stl" && ext != "ply") {
    check.error = "unknown mesh format: the file name must end in .obj, .stl or .ply";
    return check;
  }
  check.extension = ext;
  if (content.empty()) {
    check.error = "the mesh file is empty";
    return check;
  }
  if (ext == "obj") {
    check.triangles = objTriangles(content);
  } else if (ext == "stl") {
    // Binary STL: 80-byte header, uint32 count, 50 bytes per triangle; the sizes must agree.
    if (content.size() >= 84) {
      std::uint32_t count = 0;
      std::memcpy(&count, content.data() + 80, 4);
      if (84 + 50ull * count == content.size()) check.triangles = count;
    }
    if (!check.triangles) {
      if (trimLeft(content.substr(0, 64)).substr(0, 5) != "solid") {
        check.error = "not an STL file: neither a binary STL of consistent size nor ASCII 'solid'";
        return check;
      }
      std::size_t facets = 0;
      forEachLine(content, [&](std::string_view line) {
        if (trimLeft(line).substr(0, 5) == "facet") ++facets;
        return true;
      });
      check.triangles = facets;
    }
  } else {
    if (content.substr(0, 3) != "ply") {
      check.error = "not a PLY file: it does not start with 'ply'";
      return check;
    }
    forEachLine(content.substr(0, 64 * 1024), [&](std::string_view line) {
      if (line == "end_header") return false;
      constexpr std::string_view key = "element face ";
      if (line.substr(0, key.size()) == key) {
        std::size_t n = 0;
        const std::string_view digits = line.substr(key.size());
        auto [ptr, ec] = std::from_chars(digits.data(), digits.data() + digits.size(), n);
        if (ec == std::errc()) check.triangles = n;
        return false;
      }
      return true;
    });
    if (!check.triangles) {
      check.error = "the PLY header has no 'element face N' line";
      return check;
    }
  }
  if (check.triangles && *check.triangles == 0) check.error = "the mesh has no triangles";
  return check;
}

}  // namespace nbflip::server
