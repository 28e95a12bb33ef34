// Fuzz target: the Last-Event-ID header (and ?last_event_id=) of GET /v1/jobs/{id}/events
// (server/LastEventId, called by EventStream.cpp). Properties: an accepted value is
// non-negative and is the decimal number the text spells; "" is 0.
#include <cstdint>
#include <string>

#include "fuzz/FuzzSupport.h"
#include "server/LastEventId.h"

using namespace nbflip;

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string_view text = fuzz::bytes(data, size);
  const std::optional<std::int64_t> id = server::parseLastEventId(text);
  if (!id) {
    fuzz::check(!text.empty(), "no Last-Event-ID is not an error");
    return 0;
  }
  fuzz::check(*id >= 0, "a negative event id was accepted");
  const std::size_t digits = text.find_first_not_of('0');
  const std::string expected = digits == std::string::npos ? "0" : std::string(text.substr(digits));
  fuzz::check(std::to_string(*id) == expected,
              std::string("'").append(text).append("' was read as ").append(std::to_string(*id)));
  return 0;
}
