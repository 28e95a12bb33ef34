#pragma once
// The Last-Event-ID request header of GET /v1/jobs/{id}/events (WHATWG HTML, server-sent events:
// a reconnecting EventSource sends the id of the last event it saw), or ?last_event_id= for
// polyfills that cannot set headers. A parser of its own so fuzz/ can reach it without a daemon.
#include <cstdint>
#include <optional>
#include <string_view>

namespace nbflip::server {

/// The event sequence number to replay after: 0 for "" (no header), the value for a decimal
/// integer of at most 18 digits, nullopt for anything else (a sign, spaces, other characters).
std::optional<std::int64_t> parseLastEventId(std::string_view text);

}  // namespace nbflip::server
