#include "server/Log.h"

#include <chrono>
#include <cmath>
#include <cstdio>
#include <ctime>
#include <mutex>

namespace nbflip::server {

double nowSeconds() {
  using namespace std::chrono;
  return duration<double>(system_clock::now().time_since_epoch()).count();
}

std::string formatTimestamp(double unixSeconds) {
  const double whole = std::floor(unixSeconds);
  const auto t = static_cast<std::time_t>(whole);
  const int millis = std::min(999, static_cast<int>(std::lround((unixSeconds - whole) * 1000.0)));
  std::tm tm{};
  gmtime_r(&t, &tm);
  char buf[64];
  std::snprintf(buf, sizeof buf, "%04d-%02d-%02dT%02d:%02d:%02d.%03dZ", tm.tm_year + 1900,
                tm.tm_mon + 1, tm.tm_mday, tm.tm_hour, tm.tm_min, tm.tm_sec, millis);
  return buf;
}

void logLine(std::string_view level, std::string_view msg, const nlohmann::json& fields) {
  nlohmann::json line = {{"ts", formatTimestamp(nowSeconds())}, {"level", level}, {"msg", msg}};
  if (fields.is_object()) {
    for (const auto& [key, value] : fields.items())
      line[key] = value;
  }
  // Invalid UTF-8 from a request (a hostile path) must not make the logger throw.
  const std::string text = line.dump(-1, ' ', false, nlohmann::json::error_handler_t::replace);
  static std::mutex mutex;
  const std::lock_guard lock(mutex);
  std::fprintf(stderr, "%s\n", text.c_str());
  std::fflush(stderr);
}

}  // namespace nbflip::server
