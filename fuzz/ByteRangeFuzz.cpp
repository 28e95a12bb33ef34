// Fuzz target: the Range request header (server/ByteRange). The first 8 bytes are the file size
// (little endian; shorter inputs use a small file), the rest the header value. Properties: a
// partial answer lies inside the file and is not empty; a refusal says why; no header, no range.
#include <cstdint>
#include <cstring>
#include <string>

#include "fuzz/FuzzSupport.h"
#include "server/ByteRange.h"

using namespace nbflip;

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  std::uint64_t fileSize = 1000;
  if (size >= 8) {
    std::memcpy(&fileSize, data, 8);
    data += 8;
    size -= 8;
  }
  const std::string_view header = fuzz::bytes(data, size);
  const server::ByteRange r = server::parseByteRange(header, fileSize);
  switch (r.kind) {
    case server::ByteRange::Kind::Whole:
      fuzz::check(header.find_first_not_of(" \t") == std::string_view::npos,
                  "a Range header was ignored");
      break;
    case server::ByteRange::Kind::Partial:
      fuzz::check(r.first <= r.last && r.last < fileSize,
                  "range " + std::to_string(r.first) + "-" + std::to_string(r.last) +
                      " is outside a file of " + std::to_string(fileSize) + " bytes");
      fuzz::check(r.length() >= 1 && r.length() <= fileSize, "the range length is wrong");
      break;
    case server::ByteRange::Kind::Unsatisfiable:
      fuzz::check(r.reason != nullptr && std::strlen(r.reason) > 0, "a refusal has no reason");
      break;
  }
  return 0;
}
