#pragma once
// nbflipd's HTTP/1.1 transport on Boost.Beast/Asio (docs/ARCHITECTURE.md section 5, "Transport").
//
// Why not cpp-httplib any more (issue 13, problem 4): 0.11.4 holds a thread per connection for as
// long as the connection lives, so slow clients and event streams exhaust its pool and /healthz
// stops answering; it has no limit on the number or total size of header lines, reads a whole
// request line or header line before refusing it, has no deadline for a whole request, and
// brings quirks the API had to work around (Range slicing, POST bodies read until close,
// chunked bodies past the payload limit, a const_cast of its request). A front process in
// front of it would have to parse HTTP itself to bound the head, at which point it is the
// transport. Beast parses with explicit header and body limits, and Asio's asynchronous I/O
// lets a waiting connection cost a socket and a buffer, not a thread.
//
// Threads: one I/O thread runs every socket operation and the parser; a pool of handler
// threads runs the (blocking: SQLite, files) API handlers; one pump thread drives the
// LiveStreams (event streams), so an open stream holds no thread at all.
#include <chrono>
#include <cstddef>
#include <functional>
#include <memory>
#include <optional>
#include <string>

#include "server/HttpMessage.h"

namespace nbflip::server {

/// What one client may cost. DaemonConfig carries them as flags with the same defaults.
struct HttpLimits {
  std::size_t maxRequestLineBytes = 8 * 1024;       ///< longer: 414
  std::size_t maxHeaderBytes = 64 * 1024;           ///< request line + header lines; more: 431
  std::size_t maxHeaderCount = 100;                 ///< more header lines: 431
  std::size_t maxBodyBytes = 64u << 20;             ///< more: 413
  std::chrono::milliseconds headerTimeout{10'000};  ///< whole head from its first byte: else 408
  std::chrono::milliseconds bodyTimeout{60'000};    ///< whole body after the head: else 408
  std::chrono::milliseconds idleTimeout{5'000};     ///< keep-alive wait for the next request
  std::chrono::milliseconds writeTimeout{10'000};   ///< one write (a response, a chunk) completes
  int maxConnectionsPerClient = 256;                ///< open connections per remote address: 503
  int handlerThreads = 16;                          ///< threads running handlers
  std::chrono::milliseconds pumpInterval{20};       ///< how often live streams are polled
  /// Open connections in all, from every address: 503 beyond, and past a quarter more (the
  /// refusals' own, each held until its answer is out) closed unanswered, so a crowd of
  /// addresses cannot take the descriptors the daemon needs for its store and its jobs.
  int maxConnections = 1024;
};

/// The application on top of the transport (HttpApi.cpp).
struct HttpService {
  /// Runs on the I/O thread when the head is read, before any body byte is: a refusal (401,
  /// 411 ...) or nothing. Must not block.
  std::function<std::optional<HttpResponse>(const HttpRequest& head)> screen;
  /// Runs on a handler thread with the complete request.
  std::function<HttpResponse(HttpRequest& request)> handle;
  /// The transport refused a request itself (400, 408, 413, 414, 431, 503) before routing.
  std::function<void(const std::string& method, int status)> refused;
  /// Every answer sent, for the log: method and path are "" when the head was unreadable.
  std::function<void(const std::string& method, const std::string& path, const std::string& remote,
                     int status)>
      answered;
};

class HttpServer {
 public:
  HttpServer(HttpLimits limits, HttpService service);
  ~HttpServer();
  HttpServer(const HttpServer&) = delete;
  HttpServer& operator=(const HttpServer&) = delete;

  /// Binds host:port for this process alone (SO_REUSEADDR, never SO_REUSEPORT) and listens;
  /// returns the bound port. Throws std::runtime_error naming the address on failure.
  int bind(const std::string& host, int port);
  /// After bind: whether only this machine can connect (a loopback address).
  bool listensOnLoopbackOnly() const;
  /// Starts accepting and the threads.
  void start();
  /// Stops accepting, lets live streams send their last words (they see the service stop),
  /// closes every connection and joins the threads. Idempotent.
  void stop();

  struct Impl;  ///< HttpServer.cpp's (its connections need it by name)

 private:
  std::unique_ptr<Impl> impl_;
};

}  // namespace nbflip::server
