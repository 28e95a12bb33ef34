#pragma once
// Structured logging for nbflipd: one JSON object per line on stderr, so log shippers and tests
// can parse it without guessing at a format.
#include <string_view>

#include <nlohmann/json.hpp>

namespace nbflip::server {

/// Writes {"ts": RFC 3339 UTC, "level", "msg", ...fields} as one line; safe from any thread.
void logLine(std::string_view level, std::string_view msg,
             const nlohmann::json& fields = nlohmann::json::object());

/// RFC 3339 UTC with milliseconds for a Unix time in seconds.
std::string formatTimestamp(double unixSeconds);
/// Seconds since the Unix epoch, wall clock.
double nowSeconds();

}  // namespace nbflip::server
