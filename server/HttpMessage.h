#pragma once
// The request and the response the API handlers see: the project's own types (as llama.cpp's
// server keeps its HTTP library out of its handlers), so cpp-httplib and its 0.11.4 quirks stay
// in HttpApi.cpp, and the handler files need not include <httplib.h> (whose <resolv.h> `_res`
// macro breaks Eigen in every file that also includes the solver).
#include <cstdint>
#include <functional>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include <nlohmann/json_fwd.hpp>

namespace httplib {
struct Request;
}

namespace nbflip::server {

class ApiError;

/// One part of a multipart/form-data body.
struct FormPart {
  const std::string& name;
  const std::string& filename;  ///< "" when the part has none
  const std::string& content;
};

/// A read-only view of the library's request, valid while the handler runs.
class HttpRequest {
 public:
  explicit HttpRequest(const httplib::Request& req) : req_(req) {}

  const std::string& method() const;
  const std::string& path() const;
  /// The route pattern's n-th capture (1 = the first), "" when there is none.
  std::string pathParam(int n) const;
  /// "" when the header is absent.
  std::string header(const std::string& name) const;
  bool hasHeader(const std::string& name) const;
  std::optional<std::string> query(const std::string& name) const;
  /// The media type of the body, lower case, without parameters ("multipart/form-data").
  std::string mediaType() const;
  const std::string& body() const;
  /// The parts of a multipart/form-data body, sorted by name.
  std::vector<FormPart> parts() const;

 private:
  const httplib::Request& req_;
};

/// Where a streamed body goes. write returns false once the client is gone.
class BodySink {
 public:
  virtual ~BodySink() = default;
  virtual bool write(const char* data, std::size_t size) = 0;
  /// Ends a stream of unknown length.
  virtual void done() = 0;
};

/// A body produced while it is sent: a file range, or an event stream.
struct BodyStream {
  /// The body's length, or nullopt for a chunked stream that ends with sink.done().
  std::optional<std::uint64_t> length;
  /// Writes what follows `offset` (at most `want` bytes when the length is known); returns false
  /// to abort the response.
  std::function<bool(std::uint64_t offset, std::size_t want, BodySink& sink)> next;
  /// After the last call, whether the client stayed or not.
  std::function<void()> finished;
};

struct HttpResponse {
  int status = 200;
  std::vector<std::pair<std::string, std::string>> headers;
  std::string contentType;
  std::string body;
  std::optional<BodyStream> stream;  ///< instead of body

  void setHeader(std::string name, std::string value);
  void sendJson(int status, const nlohmann::json& body);
  /// The RFC 9457 problem body of `e`, with its headers.
  void sendProblem(const ApiError& e);
};

}  // namespace nbflip::server
