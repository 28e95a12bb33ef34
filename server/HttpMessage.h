#pragma once
// The request and the response the API handlers see: the project's own types, filled by the
// transport (HttpServer.cpp) and read by the handlers, so no handler depends on an HTTP library.
#include <chrono>
#include <cstdint>
#include <functional>
#include <map>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include <nlohmann/json_fwd.hpp>

namespace nbflip::server {

class ApiError;

/// One part of a multipart/form-data body.
struct FormPart {
  const std::string& name;
  const std::string& filename;  ///< "" when the part has none
  const std::string& content;
};

/// A part as the multipart parser stores it (MultipartForm.h).
struct StoredFormPart {
  std::string name;
  std::string filename;
  std::string contentType;
  std::string content;
};

/// A request: the head as received, the body once read, and what routing found in the path.
class HttpRequest {
 public:
  /// `target` is the request-target as sent: its path is percent-decoded, its query split.
  void setHead(std::string method, const std::string& target,
               std::vector<std::pair<std::string, std::string>> headers, std::string remote);
  void setBody(std::string body) { body_ = std::move(body); }
  void setPathParams(std::vector<std::string> params) { params_ = std::move(params); }
  /// Sorted by name here, so parts() lists them by name.
  void setParts(std::vector<StoredFormPart> parts);

  const std::string& method() const { return method_; }
  const std::string& path() const { return path_; }
  /// The address the connection comes from ("127.0.0.1").
  const std::string& remoteAddress() const { return remote_; }
  /// The route pattern's n-th capture (1 = the first), "" when there is none.
  std::string pathParam(int n) const;
  /// The first value of the header (names compare case-insensitively); "" when it is absent.
  std::string header(const std::string& name) const;
  bool hasHeader(const std::string& name) const;
  /// The first value of the query parameter, percent-decoded ('+' is a space).
  std::optional<std::string> query(const std::string& name) const;
  /// The media type of the body, lower case, without parameters ("multipart/form-data").
  std::string mediaType() const;
  const std::string& body() const { return body_; }
  /// The parts of a multipart/form-data body, sorted by name.
  std::vector<FormPart> parts() const;

 private:
  const std::string* findHeader(const std::string& name) const;

  std::string method_;
  std::string path_;
  std::string remote_;
  std::vector<std::pair<std::string, std::string>> headers_;
  std::multimap<std::string, std::string> query_;
  std::vector<std::string> params_;
  std::string body_;
  std::vector<StoredFormPart> parts_;
};

/// Where a streamed body goes. write returns false once the client is gone.
class BodySink {
 public:
  virtual ~BodySink() = default;
  virtual bool write(const char* data, std::size_t size) = 0;
};

/// A body of known length produced while it is sent (a file range).
struct BodyStream {
  std::uint64_t length = 0;
  /// Writes what follows `offset`, at most `want` bytes; returns false to abort the response.
  std::function<bool(std::uint64_t offset, std::size_t want, BodySink& sink)> next;
};

/// A body of unknown length that grows as things happen (Server-Sent Events). It holds no
/// thread: the transport's pump asks it, often, for what is ready.
struct LiveStream {
  /// Appends what is ready now to `out` without waiting (for long); returns false once the
  /// stream has ended (after appending its last words, if any).
  std::function<bool(std::string& out)> poll;
  /// After the last poll, whether the client stayed or not; called exactly once.
  std::function<void()> finished;
};

struct HttpResponse {
  int status = 200;
  std::vector<std::pair<std::string, std::string>> headers;
  std::string contentType;
  std::string body;
  std::optional<BodyStream> stream;  ///< instead of body
  std::optional<LiveStream> live;    ///< instead of body (chunked, then the connection closes)

  void setHeader(std::string name, std::string value);
  /// Whether a header of this name is set (case-insensitive).
  bool hasHeader(const std::string& name) const;
  void sendJson(int status, const nlohmann::json& body);
  /// The RFC 9457 problem body of `e`, with its headers.
  void sendProblem(const ApiError& e);
};

}  // namespace nbflip::server
