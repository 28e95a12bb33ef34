#include "server/ByteRange.h"

#include <charconv>
#include <optional>

#include "server/HeaderText.h"

namespace nbflip::server {

namespace {

std::optional<std::uint64_t> parseDigits(std::string_view s) {
  if (s.empty() || s.size() > 19) return std::nullopt;
  std::uint64_t v = 0;
  auto [ptr, ec] = std::from_chars(s.data(), s.data() + s.size(), v);
  if (ec != std::errc() || ptr != s.data() + s.size()) return std::nullopt;
  return v;
}

ByteRange refuse(const char* reason) {
  ByteRange r;
  r.kind = ByteRange::Kind::Unsatisfiable;
  r.reason = reason;
  return r;
}

}  // namespace

ByteRange parseByteRange(std::string_view header, std::uint64_t size) {
  header = trimOws(header);
  if (header.empty()) return {};
  constexpr std::string_view unit = "bytes=";
  if (header.substr(0, unit.size()) != unit) return refuse("only the 'bytes' range unit is served");
  const std::string_view spec = trimOws(header.substr(unit.size()));
  if (spec.find(',') != std::string_view::npos) return refuse("only a single range is served");
  const auto dash = spec.find('-');
  if (dash == std::string_view::npos) return refuse("a range needs the form first-last");
  const std::string_view a = trimOws(spec.substr(0, dash));
  const std::string_view b = trimOws(spec.substr(dash + 1));
  if (size == 0) return refuse("the file is empty");

  ByteRange r;
  r.kind = ByteRange::Kind::Partial;
  if (a.empty()) {  // suffix range: the last N bytes
    const auto n = parseDigits(b);
    if (!n) return refuse("a suffix range needs a byte count");
    if (*n == 0) return refuse("a suffix range of zero bytes is empty");
    r.first = *n >= size ? 0 : size - *n;
    r.last = size - 1;
    return r;
  }
  const auto first = parseDigits(a);
  if (!first) return refuse("the first byte position is not a number");
  if (*first >= size) return refuse("the first byte position is past the end of the file");
  r.first = *first;
  if (b.empty()) {
    r.last = size - 1;
    return r;
  }
  const auto last = parseDigits(b);
  if (!last) return refuse("the last byte position is not a number");
  if (*last < *first) return refuse("the last byte position is before the first");
  r.last = *last >= size ? size - 1 : *last;
  return r;
}

}  // namespace nbflip::server
