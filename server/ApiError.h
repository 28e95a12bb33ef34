#pragma once
// The one exception type HTTP handlers throw. HttpApi's dispatch turns it (and any other
// exception) into an RFC 9457 application/problem+json response in a single place.
#include <stdexcept>
#include <string>
#include <utility>
#include <vector>

#include <nlohmann/json.hpp>

namespace nbflip::server {

/// A problem detail of an invalid scene: RFC 6901 pointer into the submitted document + reason.
struct FieldError {
  std::string pointer;
  std::string reason;
};

class ApiError : public std::runtime_error {
 public:
  /// `slug` names the problem type (it becomes the `type` URI); `detail` is for a person.
  ApiError(int status, std::string slug, std::string detail)
      : std::runtime_error(detail),
        status(status),
        slug(std::move(slug)),
        detail(std::move(detail)) {}

  ApiError& withErrors(std::vector<FieldError> e) {
    errors = std::move(e);
    return *this;
  }
  ApiError& withHeader(std::string name, std::string value) {
    headers.emplace_back(std::move(name), std::move(value));
    return *this;
  }

  int status;
  std::string slug;
  std::string detail;
  std::vector<FieldError> errors;
  std::vector<std::pair<std::string, std::string>> headers;
};

inline constexpr const char* kProblemMediaType = "application/problem+json";

/// A problem body lists at most this many field errors (error_count has them all).
inline constexpr std::size_t kMaxListedErrors = 100;

/// The RFC 9457 body: {type, title, status, detail[, errors, error_count]}.
nlohmann::json problemBody(int status, const std::string& slug, const std::string& detail,
                           const std::vector<FieldError>& errors = {});
/// The standard reason phrase of an HTTP status ("Not Found").
const char* statusTitle(int status);
/// The problem type slug used when a status arrives without an ApiError (httplib's own 413 etc.).
const char* defaultSlug(int status);

}  // namespace nbflip::server
