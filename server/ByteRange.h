#pragma once
// The Range request header (RFC 9110 section 14.2), single range only. cpp-httplib 0.11.4 applies
// ranges itself without clamping them to the file (it sends bytes past the end), so the daemon
// parses and answers ranges here and hides them from the library.
#include <cstdint>
#include <string_view>

namespace nbflip::server {

struct ByteRange {
  enum class Kind {
    Whole,          ///< no Range header: send everything (200)
    Partial,        ///< one satisfiable range: send [first, last] (206)
    Unsatisfiable,  ///< 416 with Content-Range: bytes */size
  };
  Kind kind = Kind::Whole;
  std::uint64_t first = 0;
  std::uint64_t last = 0;   ///< inclusive
  const char* reason = "";  ///< why a range was refused, for the problem detail

  std::uint64_t length() const { return last - first + 1; }
};

/// `header` is the Range value ("" when absent) and `size` the file's length. Malformed syntax,
/// more than one range, a start past the end and an empty file all give Unsatisfiable: a client
/// that asks for a range it cannot have must not silently get something else.
ByteRange parseByteRange(std::string_view header, std::uint64_t size);

}  // namespace nbflip::server
