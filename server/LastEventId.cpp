#include "server/LastEventId.h"

#include <charconv>

namespace nbflip::server {

std::optional<std::int64_t> parseLastEventId(std::string_view text) {
  if (text.empty()) return 0;
  // 18 digits always fit in int64; from_chars would accept a leading '-'.
  if (text.size() > 18 || text.front() < '0' || text.front() > '9') return std::nullopt;
  std::int64_t n = 0;
  const auto [ptr, ec] = std::from_chars(text.data(), text.data() + text.size(), n);
  if (ec != std::errc() || ptr != text.data() + text.size()) return std::nullopt;
  return n;
}

}  // namespace nbflip::server
