#include "solver/shapes/MeshCounts.h"

#include <algorithm>
#include <array>
#include <cctype>
#include <charconv>
#include <cstring>
#include <streambuf>
#include <vector>

namespace nbflip {

namespace {

/// A PLY header is a few hundred bytes; past this the file is not one.
constexpr std::uint64_t kMaxPlyHeaderBytes = 64 * 1024;
/// The longest first word a line test needs ("endfacet").
constexpr std::size_t kWordLength = 16;

bool isSpace(char c) {
  return c == ' ' || c == '\t' || c == '\r' || c == '\v' || c == '\f';
}

/// Calls onLine(firstWord, words) for each line of `in`, read in 64 KiB blocks: its first
/// whitespace-separated word (at most kWordLength characters) and how many words it has. Keeps
/// nothing per line, so a single line of a gigabyte costs no memory. Stops when onLine returns
/// false.
template <class OnLine>
void scanLines(std::istream& in, OnLine&& onLine) {
  std::vector<char> block(64 * 1024);
  std::array<char, kWordLength> first{};
  std::size_t firstLength = 0;
  std::uint64_t words = 0;
  bool inWord = false;
  while (in.read(block.data(), static_cast<std::streamsize>(block.size())), in.gcount() > 0) {
    const auto n = static_cast<std::size_t>(in.gcount());
    for (std::size_t i = 0; i < n; ++i) {
      const char c = block[i];
      if (c == '\n') {
        if (!onLine(std::string_view(first.data(), firstLength), words)) return;
        firstLength = 0;
        words = 0;
        inWord = false;
        continue;
      }
      const bool space = isSpace(c);
      if (!space && !inWord) ++words;
      if (!space && words == 1 && firstLength < first.size()) first[firstLength++] = c;
      inWord = !space;
    }
  }
  if (words > 0) onLine(std::string_view(first.data(), firstLength), words);
}

/// The limits every format shares; empty when the counts are within them. `partial`: the count
/// stopped at the limit, so the file has at least this many.
std::string limitProblem(const MeshCounts& c, std::uint64_t maxTriangles, bool partial = false) {
  const auto tooMany = [partial](std::uint64_t n, const char* what, std::uint64_t limit) {
    return std::string("has ") + (partial ? "at least " : "") + std::to_string(n) + " " + what +
           ", more than the limit " + std::to_string(limit);
  };
  if (c.triangles > maxTriangles) return tooMany(c.triangles, "triangles", maxTriangles);
  const std::uint64_t maxVertices = maxTriangles > UINT64_MAX / 3 ? UINT64_MAX : 3 * maxTriangles;
  if (c.vertices > maxVertices)
    return tooMany(c.vertices, "vertices", maxVertices) +
           " (3 per allowed triangle: more cannot all be corners)";
  return "";
}

/// Whether a count going on could still end within the limits.
bool withinLimits(const MeshCounts& c, std::uint64_t maxTriangles) {
  return c.triangles <= maxTriangles && c.vertices / 3 <= maxTriangles;
}

MeshCounts countObj(std::istream& in, std::uint64_t maxTriangles) {
  MeshCounts c;
  scanLines(in, [&](std::string_view first, std::uint64_t words) {
    if (first == "v") {
      ++c.vertices;
    } else if (first == "f" && words >= 4) {
      c.triangles += words - 3;  // "f" and n corners: a fan of n - 2 triangles
    }
    // Past a limit the answer is known: stop reading.
    return withinLimits(c, maxTriangles);
  });
  c.error = limitProblem(c, maxTriangles, true);
  return c;
}

MeshCounts countStl(std::istream& in, std::uint64_t size, std::uint64_t maxTriangles) {
  MeshCounts c;
  // Binary: an 80-byte header, a little-endian uint32 count, 50 bytes per triangle; the sizes
  // must agree exactly (an ASCII file may start with "solid" and still be this by chance).
  std::array<unsigned char, 84> head{};
  in.read(reinterpret_cast<char*>(head.data()), static_cast<std::streamsize>(head.size()));
  const auto got = static_cast<std::size_t>(in.gcount());
  std::string sizes = "the file has only " + std::to_string(size) + " bytes";
  if (got == head.size()) {
    const std::uint64_t count = std::uint64_t{head[80]} | std::uint64_t{head[81]} << 8 |
                                std::uint64_t{head[82]} << 16 | std::uint64_t{head[83]} << 24;
    if (84 + 50 * count == size) {
      c.triangles = count;
      c.vertices = 3 * count;
      c.error = limitProblem(c, maxTriangles);
      return c;
    }
    sizes = "its count says " + std::to_string(count) + " triangles, the file has " +
            std::to_string(size) + " bytes";
  }
  std::size_t start = 0;
  while (start < got && (isSpace(static_cast<char>(head[start])) || head[start] == '\n'))
    ++start;
  if (got - start < 5 || std::memcmp(head.data() + start, "solid", 5) != 0) {
    c.error = "cannot be read as STL: neither a binary STL of 84 + 50 bytes per triangle (" +
              sizes + ") nor an ASCII STL starting with 'solid'";
    return c;
  }
  in.clear();
  in.seekg(0);
  scanLines(in, [&](std::string_view first, std::uint64_t) {
    if (first == "facet") ++c.triangles;
    if (first == "vertex") ++c.vertices;
    return withinLimits(c, maxTriangles);
  });
  c.error = limitProblem(c, maxTriangles, true);
  return c;
}

/// Bytes of a PLY scalar type; 0 for a name that is none.
unsigned plyTypeSize(std::string_view t) {
  if (t == "char" || t == "uchar" || t == "int8" || t == "uint8") return 1;
  if (t == "short" || t == "ushort" || t == "int16" || t == "uint16") return 2;
  if (t == "int" || t == "uint" || t == "int32" || t == "uint32" || t == "float" || t == "float32")
    return 4;
  if (t == "double" || t == "float64") return 8;
  return 0;
}

std::vector<std::string_view> words(std::string_view line) {
  std::vector<std::string_view> out;
  std::size_t i = 0;
  while (i < line.size()) {
    while (i < line.size() && isSpace(line[i]))
      ++i;
    std::size_t j = i;
    while (j < line.size() && !isSpace(line[j]))
      ++j;
    if (j > i) out.push_back(line.substr(i, j - i));
    i = j;
  }
  return out;
}

struct PlyElement {
  std::string name;
  std::uint64_t count = 0;
  std::uint64_t minBytes = 0;  ///< the least one entry takes in the file's format
  std::size_t properties = 0;
};

MeshCounts countPly(std::istream& in, std::uint64_t size, std::uint64_t maxTriangles) {
  MeshCounts c;
  const auto fail = [&c](std::string reason) {
    c.error = "cannot be read as PLY: " + std::move(reason);
    return c;
  };
  std::string header(static_cast<std::size_t>(std::min(size, kMaxPlyHeaderBytes)), '\0');
  in.read(header.data(), static_cast<std::streamsize>(header.size()));
  header.resize(static_cast<std::size_t>(in.gcount()));

  std::vector<PlyElement> elements;
  bool binary = false, formatSeen = false;
  std::uint64_t headerBytes = 0;
  std::size_t pos = 0, lineNumber = 0;
  while (headerBytes == 0) {
    const std::size_t end = header.find('\n', pos);
    if (end == std::string::npos)
      return fail("no 'end_header' line in the first " + std::to_string(kMaxPlyHeaderBytes) +
                  " bytes");
    std::string_view line(header.data() + pos, end - pos);
    pos = end + 1;
    ++lineNumber;
    const std::vector<std::string_view> w = words(line);
    const std::string at = "header line " + std::to_string(lineNumber) + ": ";
    if (lineNumber == 1) {
      if (w.size() != 1 || w[0] != "ply") return fail("the file does not start with 'ply'");
      continue;
    }
    if (w.empty() || w[0] == "comment" || w[0] == "obj_info") continue;
    if (w[0] == "end_header") {
      headerBytes = pos;
    } else if (w[0] == "format") {
      if (w.size() < 2 ||
          (w[1] != "ascii" && w[1] != "binary_little_endian" && w[1] != "binary_big_endian"))
        return fail(at + "format must be ascii, binary_little_endian or binary_big_endian");
      binary = w[1] != "ascii";
      formatSeen = true;
    } else if (w[0] == "element") {
      PlyElement e;
      if (w.size() != 3) return fail(at + "an element line is 'element NAME COUNT'");
      e.name = std::string(w[1]);
      const auto [p, ec] = std::from_chars(w[2].data(), w[2].data() + w[2].size(), e.count);
      if (ec != std::errc() || p != w[2].data() + w[2].size())
        return fail(at + "the count of element '" + e.name + "' is not a whole number");
      elements.push_back(std::move(e));
    } else if (w[0] == "property") {
      if (elements.empty()) return fail(at + "a property before any element");
      PlyElement& e = elements.back();
      const bool list = w.size() >= 2 && w[1] == "list";
      if (list ? w.size() != 5 : w.size() != 3)
        return fail(at +
                    "a property line is 'property TYPE NAME' or 'property list COUNT_TYPE "
                    "INDEX_TYPE NAME'");
      const unsigned bytes = plyTypeSize(w[list ? 2 : 1]);
      if (bytes == 0 || (list && plyTypeSize(w[3]) == 0)) return fail(at + "unknown property type");
      // At the least: binary, the scalar (or an empty list's count); ASCII, a digit and a
      // separator.
      e.minBytes += binary ? bytes : 2;
      ++e.properties;
    } else {
      return fail(at + "unknown keyword '" + std::string(w[0].substr(0, kWordLength)) + "'");
    }
  }
  if (!formatSeen) return fail("the header has no 'format' line");

  const std::uint64_t body = size > headerBytes ? size - headerBytes : 0;
  std::uint64_t needed = 0;
  bool hasFaces = false;
  for (const PlyElement& e : elements) {
    if (e.count > 0 && e.properties == 0)
      return fail("element '" + e.name + "' declares " + std::to_string(e.count) +
                  " entries but no properties");
    // Against the bytes first: that refuses a lying header whatever the limits.
    if (e.count > 0 && e.count > (body - needed) / e.minBytes)
      return fail("the header declares " + std::to_string(e.count) + " '" + e.name +
                  "' entries of at least " + std::to_string(e.minBytes) + " bytes each (" +
                  (binary ? "binary" : "ascii") + "), more than the " + std::to_string(body) +
                  " bytes after the header can hold");
    needed += e.count * e.minBytes;
    if (e.name == "vertex") c.vertices = e.count;
    if (e.name == "face") {
      c.triangles = e.count;
      hasFaces = true;
    }
  }
  if (!hasFaces) return fail("the header has no 'element face N' line");
  c.error = limitProblem(c, maxTriangles);
  return c;
}

/// A read-only, seekable stream buffer over bytes in memory (no copy of an upload).
class MemoryBuffer : public std::streambuf {
 public:
  explicit MemoryBuffer(std::string_view bytes) {
    char* b = const_cast<char*>(bytes.data());
    setg(b, b, b + bytes.size());
  }

 protected:
  pos_type seekoff(off_type off, std::ios_base::seekdir dir, std::ios_base::openmode) override {
    const off_type base = dir == std::ios_base::beg   ? 0
                          : dir == std::ios_base::cur ? gptr() - eback()
                                                      : egptr() - eback();
    return seekpos(pos_type(base + off), std::ios_base::in);
  }
  pos_type seekpos(pos_type pos, std::ios_base::openmode) override {
    const off_type p = pos;
    if (p < 0 || p > egptr() - eback()) return pos_type(off_type(-1));
    setg(eback(), eback() + p, egptr());
    return pos;
  }
};

}  // namespace

std::optional<MeshFileFormat> meshFormatOf(std::string_view fileName) {
  const auto dot = fileName.rfind('.');
  if (dot == std::string_view::npos) return std::nullopt;
  std::string ext(fileName.substr(dot + 1));
  std::transform(ext.begin(), ext.end(), ext.begin(),
                 [](unsigned char ch) { return static_cast<char>(std::tolower(ch)); });
  if (ext == "obj") return MeshFileFormat::Obj;
  if (ext == "stl") return MeshFileFormat::Stl;
  if (ext == "ply") return MeshFileFormat::Ply;
  return std::nullopt;
}

MeshCounts countMeshElements(MeshFileFormat format, std::istream& in, std::uint64_t size,
                             std::uint64_t maxTriangles) {
  switch (format) {
    case MeshFileFormat::Obj:
      return countObj(in, maxTriangles);
    case MeshFileFormat::Stl:
      return countStl(in, size, maxTriangles);
    case MeshFileFormat::Ply:
      return countPly(in, size, maxTriangles);
  }
  return {};
}

MeshCounts countMeshElements(MeshFileFormat format, std::string_view bytes,
                             std::uint64_t maxTriangles) {
  MemoryBuffer buffer(bytes);
  std::istream in(&buffer);
  return countMeshElements(format, in, bytes.size(), maxTriangles);
}

}  // namespace nbflip
