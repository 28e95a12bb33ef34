#include "server/ApiError.h"

#include <algorithm>

namespace nbflip::server {

const char* statusTitle(int status) {
  switch (status) {
    case 400:
      return "Bad Request";
    case 401:
      return "Unauthorized";
    case 403:
      return "Forbidden";
    case 404:
      return "Not Found";
    case 405:
      return "Method Not Allowed";
    case 408:
      return "Request Timeout";
    case 409:
      return "Conflict";
    case 411:
      return "Length Required";
    case 413:
      return "Content Too Large";
    case 414:
      return "URI Too Long";
    case 415:
      return "Unsupported Media Type";
    case 416:
      return "Range Not Satisfiable";
    case 422:
      return "Unprocessable Content";
    case 429:
      return "Too Many Requests";
    case 431:
      return "Request Header Fields Too Large";
    case 500:
      return "Internal Server Error";
    case 503:
      return "Service Unavailable";
    default:
      return status >= 500 ? "Server Error" : "Client Error";
  }
}

const char* defaultSlug(int status) {
  switch (status) {
    case 400:
      return "bad-request";
    case 401:
      return "unauthorized";
    case 404:
      return "not-found";
    case 405:
      return "method-not-allowed";
    case 413:
      return "body-too-large";
    case 414:
      return "uri-too-long";
    case 416:
      return "range-not-satisfiable";
    case 503:
      return "unavailable";
    default:
      return status >= 500 ? "internal-error" : "client-error";
  }
}

nlohmann::json problemBody(int status, const std::string& slug, const std::string& detail,
                           const std::vector<FieldError>& errors) {
  nlohmann::json body = {{"type", "urn:nbflip:problem:" + slug},
                         {"title", statusTitle(status)},
                         {"status", status},
                         {"detail", detail}};
  if (!errors.empty()) {
    // A body of a million unknown keys has a million problems; the answer lists the first ones
    // (enough to act on) and the count, so its size does not grow with the request's.
    nlohmann::json list = nlohmann::json::array();
    for (std::size_t i = 0; i < std::min(errors.size(), kMaxListedErrors); ++i)
      list.push_back({{"pointer", errors[i].pointer}, {"reason", errors[i].reason}});
    body["errors"] = std::move(list);
    body["error_count"] = errors.size();
  }
  return body;
}

}  // namespace nbflip::server
