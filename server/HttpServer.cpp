#include "server/HttpServer.h"

#include <fcntl.h>

#include <boost/asio.hpp>
#include <boost/beast/core.hpp>
#include <boost/beast/http.hpp>

#include <algorithm>
#include <array>
#include <atomic>
#include <condition_variable>
#include <cstring>
#include <limits>
#include <map>
#include <mutex>
#include <set>
#include <thread>

#include "server/ApiError.h"
#include "server/Log.h"

namespace nbflip::server {

namespace asio = boost::asio;
namespace beast = boost::beast;
namespace http = beast::http;
using tcp = asio::ip::tcp;
using error_code = boost::system::error_code;

namespace {

class Connection;

/// An event stream between the pump (which polls it) and its connection (which writes it).
struct LiveSlot {
  std::weak_ptr<Connection> connection;
  LiveStream stream;
  std::atomic<bool> writing{false};  ///< a chunk is on its way: do not poll until it is sent
  std::atomic<bool> gone{false};     ///< the connection closed
};

void setCloseOnExec(int fd) {
  // Jobs run in child processes: they must not inherit the listening socket or a client's.
  const int flags = ::fcntl(fd, F_GETFD);
  if (flags >= 0) ::fcntl(fd, F_SETFD, flags | FD_CLOEXEC);
}

std::string seconds(std::chrono::milliseconds ms) {
  const auto whole = ms.count() / 1000;
  const auto tenths = (ms.count() % 1000) / 100;
  return std::to_string(whole) + (tenths ? "." + std::to_string(tenths) : "") + " s";
}

/// A header value without CR or LF, so no value can start a header line of its own.
std::string headerSafe(std::string value) {
  value.erase(
      std::remove_if(value.begin(), value.end(), [](char c) { return c == '\r' || c == '\n'; }),
      value.end());
  return value;
}

}  // namespace

struct HttpServer::Impl {
  Impl(HttpLimits l, HttpService s) : limits(l), service(std::move(s)) {}

  void accept();
  void connectionClosed(const std::shared_ptr<Connection>& c, const std::string& remote);
  void addLive(const std::shared_ptr<LiveSlot>& slot);
  void pump();
  /// One poll of one stream; true when the stream is finished with.
  bool turn(const std::shared_ptr<LiveSlot>& slot);

  HttpLimits limits;
  HttpService service;
  asio::io_context io{1};
  tcp::acceptor acceptor{io};
  asio::steady_timer acceptRetry{io};
  std::optional<asio::thread_pool> pool;
  std::thread ioThread;
  std::thread pumpThread;
  std::atomic<bool> stopping{false};
  bool started = false;
  bool stopped = false;
  std::string address;  ///< "host:port" for messages

  // Touched on the I/O thread only.
  std::map<std::string, int> perClient;
  std::set<std::shared_ptr<Connection>> open;

  std::mutex liveMutex;
  std::condition_variable liveCv;
  std::vector<std::shared_ptr<LiveSlot>> live;
  bool pumpStop = false;
  std::atomic<int> liveWrites{0};  ///< chunks posted to the I/O thread and not yet written
};

namespace {

/// One client connection: reads requests one at a time under the limits and deadlines, hands
/// each to a handler thread, and writes the answer. Everything here runs on the I/O thread
/// except the handler and the file reads, which run on the pool and post their results back.
class Connection : public std::enable_shared_from_this<Connection> {
 public:
  Connection(HttpServer::Impl& server, tcp::socket socket, std::string remote)
      : server_(server),
        limits_(server.limits),
        socket_(std::move(socket)),
        timer_(server.io),
        remote_(std::move(remote)) {}

  void start() { readHead(); }

  /// Answers at once that this address has too many connections.
  void refuseCrowded() {
    refuse(ApiError(503, "too-many-connections",
                    "this address already has " + std::to_string(limits_.maxConnectionsPerClient) +
                        " connections open, the most this server allows; close some and retry")
               .withHeader("Retry-After", "5"));
  }
  void refuseFull() {
    refuse(ApiError(503, "too-many-connections",
                    "the server has " + std::to_string(limits_.maxConnections) +
                        " connections open, the most it allows; retry shortly")
               .withHeader("Retry-After", "5"));
  }

  void close() {
    if (closed_) return;
    closed_ = true;
    auto self = shared_from_this();
    disarm();
    error_code ignored;
    socket_.shutdown(tcp::socket::shutdown_both, ignored);
    socket_.close(ignored);
    if (liveSlot_) liveSlot_->gone = true;
    server_.connectionClosed(self, remote_);
  }

  /// Sends a chunk of a live stream (and its end when `more` is false).
  void writeLive(const std::shared_ptr<LiveSlot>& slot, const std::string& data, bool more) {
    if (closed_) {
      slot->gone = true;
      --server_.liveWrites;
      return;
    }
    auto text = std::make_shared<std::string>();
    if (!data.empty()) *text += chunk(data);
    if (!more) *text += "0\r\n\r\n";
    arm(limits_.writeTimeout, false);
    asio::async_write(socket_, asio::buffer(*text),
                      [self = shared_from_this(), slot, text, more](error_code ec, std::size_t) {
                        --self->server_.liveWrites;
                        self->disarm();
                        slot->writing = false;
                        if (ec || !more) self->close();
                      });
  }

 private:
  // -- deadlines ---------------------------------------------------------------------------

  /// After `after`, either cancels the pending read (`interrupt`: the completion sees
  /// timedOut_ and answers 408) or closes the connection.
  void arm(std::chrono::milliseconds after, bool interrupt) {
    const std::uint64_t generation = ++timerGeneration_;
    timedOut_ = false;
    timer_.expires_after(after);
    timer_.async_wait([self = shared_from_this(), generation, interrupt](error_code ec) {
      if (ec || generation != self->timerGeneration_ || self->closed_) return;
      if (!interrupt) return self->close();
      self->timedOut_ = true;
      error_code ignored;
      self->socket_.cancel(ignored);
    });
  }
  void disarm() {
    ++timerGeneration_;
    timer_.cancel();
  }

  // -- reading -----------------------------------------------------------------------------

  void readHead() {
    request_ = HttpRequest();
    receivedHead_ = false;
    parser_.emplace();
    parser_->header_limit(static_cast<std::uint32_t>(
        std::min<std::size_t>(limits_.maxHeaderBytes, std::numeric_limits<std::uint32_t>::max())));
    // The body limit is checked after the screen (a 401 before a 413), in onHead. Not
    // boost::none: Beast 1.74 compares a Content-Length against the optional, and none is
    // smaller than every length.
    parser_->body_limit(std::numeric_limits<std::uint64_t>::max());
    // From the first byte of the head, or from the connection's start for its first request
    // (a client that connects and says nothing is closed without an answer).
    arm(limits_.headerTimeout, true);
    lineEnded_ = false;
    feedHead();
  }

  /// Reads the head piece by piece into the parser (rather than Beast's async_read_header), so
  /// a request line without its end is seen and refused as soon as it passes its limit.
  void feedHead() {
    if (buffer_.size() > 0) {
      if (!lineEnded_) {
        const auto data = buffer_.data();
        const std::string_view text(static_cast<const char*>(data.data()), data.size());
        const auto end = text.find("\r\n");
        if (end == std::string_view::npos ? text.size() > limits_.maxRequestLineBytes
                                          : end > limits_.maxRequestLineBytes) {
          disarm();
          return refuseLongLine();
        }
        lineEnded_ = end != std::string_view::npos;
      }
      error_code ec;
      const std::size_t used = parser_->put(buffer_.data(), ec);
      buffer_.consume(used);
      if (!ec && parser_->is_header_done()) return onHead({});
      if (ec && ec != http::error::need_more) return onHead(ec);
    }
    const auto space = buffer_.prepare(16 * 1024);
    socket_.async_read_some(space, [self = shared_from_this()](error_code ec, std::size_t n) {
      self->buffer_.commit(n);
      self->receivedHead_ = self->receivedHead_ || n > 0;
      if (ec) return self->onHead(ec);
      self->feedHead();
    });
  }

  /// Keep-alive: wait (idleTimeout) for the next request's first byte, then read its head.
  void awaitNext() {
    if (buffer_.size() > 0) return readHead();  // pipelined
    arm(limits_.idleTimeout, false);
    socket_.async_wait(tcp::socket::wait_read, [self = shared_from_this()](error_code ec) {
      self->disarm();
      if (ec || self->closed_) return self->close();
      self->readHead();
    });
  }

  void onHead(error_code ec) {
    const bool timedOut = timedOut_;
    disarm();
    if (closed_) return;
    const bool gotSome = receivedHead_ || buffer_.size() > 0 || parser_->got_some();
    if (ec) {
      if (!gotSome) return close();  // nothing asked: an idle or vanished client
      if (timedOut)
        return refuse(
            ApiError(408, "request-timeout",
                     "the request head did not arrive within " + seconds(limits_.headerTimeout)));
      if (ec == http::error::header_limit)
        return refuse(ApiError(431, "header-fields-too-large",
                               "the request head is larger than this server's limit of " +
                                   std::to_string(limits_.maxHeaderBytes) + " bytes"));
      if (ec == http::error::end_of_stream || ec == asio::error::eof ||
          ec == asio::error::connection_reset)
        return close();
      return refuse(
          ApiError(400, "bad-request", "the request head is malformed (" + ec.message() + ")"));
    }
    const auto& message = parser_->get();
    if (message.target().size() > limits_.maxRequestLineBytes) return refuseLongLine();
    std::vector<std::pair<std::string, std::string>> headers;
    for (const auto& field : message) {
      if (headers.size() == limits_.maxHeaderCount)
        return refuse(ApiError(431, "header-fields-too-large",
                               "the request has more than " +
                                   std::to_string(limits_.maxHeaderCount) +
                                   " header lines, this server's limit"));
      headers.emplace_back(std::string(field.name_string()), std::string(field.value()));
    }
    version_ = message.version();
    keepAlive_ = message.keep_alive();
    headOnly_ = message.method() == http::verb::head;
    request_ = HttpRequest();
    request_.setHead(std::string(message.method_string()), std::string(message.target()),
                     std::move(headers), remote_);
    if (auto refusal = server_.service.screen(request_)) return respond(std::move(*refusal), true);
    if (parser_->content_length() && *parser_->content_length() > limits_.maxBodyBytes)
      return refuse(bodyTooLarge());
    if (parser_->is_done()) return handle();
    if (beast::iequals(message[http::field::expect], "100-continue")) {
      static const std::string proceed = "HTTP/1.1 100 Continue\r\n\r\n";
      arm(limits_.writeTimeout, false);
      return asio::async_write(socket_, asio::buffer(proceed),
                               [self = shared_from_this()](error_code ec2, std::size_t) {
                                 self->disarm();
                                 if (ec2) return self->close();
                                 self->readBody();
                               });
    }
    readBody();
  }

  void readBody() {
    parser_->body_limit(limits_.maxBodyBytes);
    arm(limits_.bodyTimeout, true);
    http::async_read(socket_, buffer_, *parser_,
                     [self = shared_from_this()](error_code ec, std::size_t) { self->onBody(ec); });
  }

  void onBody(error_code ec) {
    const bool timedOut = timedOut_;
    disarm();
    if (closed_) return;
    if (ec) {
      if (timedOut)
        return refuse(
            ApiError(408, "request-timeout",
                     "the request body did not arrive within " + seconds(limits_.bodyTimeout)));
      if (ec == http::error::body_limit) return refuse(bodyTooLarge());
      if (ec == http::error::partial_message || ec == asio::error::eof ||
          ec == asio::error::connection_reset)
        return close();
      return refuse(
          ApiError(400, "bad-request", "the request body is malformed (" + ec.message() + ")"));
    }
    request_.setBody(std::move(parser_->get().body()));
    handle();
  }

  ApiError bodyTooLarge() const {
    return ApiError(413, "body-too-large",
                    "the body is larger than this server's limit of " +
                        std::to_string(limits_.maxBodyBytes) + " bytes");
  }

  void refuseLongLine() {
    refuse(ApiError(414, "uri-too-long",
                    "the request line is longer than this server's limit of " +
                        std::to_string(limits_.maxRequestLineBytes) + " bytes"));
  }

  // -- handling ----------------------------------------------------------------------------

  void handle() {
    asio::post(*server_.pool, [self = shared_from_this()] {
      HttpResponse res;
      try {
        res = self->server_.service.handle(self->request_);
      } catch (const std::exception& e) {
        // The service turns errors into problems itself; this is the last line.
        logLine("error", "handler failed", {{"error", e.what()}});
        res = HttpResponse();
        res.sendProblem(ApiError(500, "internal-error", "unexpected failure"));
      }
      auto answer = std::make_shared<HttpResponse>(std::move(res));
      asio::post(self->server_.io, [self, answer] { self->respond(std::move(*answer), false); });
    });
  }

  /// A transport-level refusal: a problem answer, then the connection closes.
  void refuse(const ApiError& e) {
    HttpResponse res;
    res.sendProblem(e);
    if (server_.service.refused) server_.service.refused(request_.method(), e.status);
    respond(std::move(res), true);
  }

  // -- writing -----------------------------------------------------------------------------

  /// The status line and header lines of `res` (the body's framing is the caller's).
  std::string headText(const HttpResponse& res, const std::string& framing, bool keepAlive) {
    const auto status = static_cast<unsigned>(res.status);
    std::string text = version_ == 10 ? "HTTP/1.0 " : "HTTP/1.1 ";
    text += std::to_string(status) + " " +
            std::string(http::obsolete_reason(http::int_to_status(status))) + "\r\n";
    for (const auto& [name, value] : res.headers) {
      if (beast::iequals(name, "Connection") || beast::iequals(name, "Content-Length") ||
          beast::iequals(name, "Transfer-Encoding"))
        continue;
      text += headerSafe(name) + ": " + headerSafe(value) + "\r\n";
    }
    if (!res.contentType.empty()) text += "Content-Type: " + headerSafe(res.contentType) + "\r\n";
    text += framing;
    if (!keepAlive)
      text += "Connection: close\r\n";
    else if (version_ == 10)
      text += "Connection: keep-alive\r\n";
    return text + "\r\n";
  }

  static std::string chunk(const std::string& data) {
    char size[32];
    std::snprintf(size, sizeof size, "%zx\r\n", data.size());
    return size + data + "\r\n";
  }

  void respond(HttpResponse res, bool closeAfter) {
    if (closed_) {
      if (res.live && res.live->finished) res.live->finished();
      return;
    }
    const bool keepAlive =
        keepAlive_ && !closeAfter && !res.hasHeader("Connection") && !server_.stopping && !res.live;
    if (server_.service.answered)
      server_.service.answered(request_.method(), request_.path(), remote_, res.status);
    if (res.live && !headOnly_ && version_ >= 11) return startLive(std::move(res));
    if (res.live && res.live->finished) res.live->finished();
    if (res.stream && !headOnly_) return startFile(std::move(res), keepAlive);
    const bool bodiless = res.status == 204 || res.status == 304 || res.status < 200;
    const std::uint64_t length = res.stream ? res.stream->length : res.body.size();
    auto text = std::make_shared<std::string>(headText(
        res, bodiless ? "" : "Content-Length: " + std::to_string(length) + "\r\n", keepAlive));
    if (!bodiless && !headOnly_) *text += res.body;
    arm(limits_.writeTimeout, false);
    asio::async_write(socket_, asio::buffer(*text),
                      [self = shared_from_this(), text, keepAlive](error_code ec, std::size_t) {
                        self->disarm();
                        if (ec) return self->close();
                        self->finishExchange(keepAlive);
                      });
  }

  void finishExchange(bool keepAlive) {
    if (keepAlive && !server_.stopping) return awaitNext();
    lingeringClose();
  }

  /// Closes after the client has had the answer: stop sending, read (and drop) what it still
  /// sends for a moment, so a close with unread data does not reset the connection before the
  /// client has read a refusal.
  void lingeringClose() {
    if (closed_) return;
    error_code ignored;
    socket_.shutdown(tcp::socket::shutdown_send, ignored);
    arm(std::chrono::milliseconds(1000), false);
    drain();
  }
  void drain() {
    socket_.async_read_some(asio::buffer(scratch_),
                            [self = shared_from_this()](error_code ec, std::size_t n) {
                              self->drained_ += n;
                              if (ec || self->drained_ > (1u << 20)) return self->close();
                              self->drain();
                            });
  }

  /// A body of known length, read on a handler thread a piece at a time and written here.
  void startFile(HttpResponse res, bool keepAlive) {
    auto text = std::make_shared<std::string>(
        headText(res, "Content-Length: " + std::to_string(res.stream->length) + "\r\n", keepAlive));
    auto body = std::make_shared<BodyStream>(std::move(*res.stream));
    arm(limits_.writeTimeout, false);
    asio::async_write(
        socket_, asio::buffer(*text),
        [self = shared_from_this(), text, body, keepAlive](error_code ec, std::size_t) {
          self->disarm();
          if (ec) return self->close();
          self->sendFilePiece(body, 0, keepAlive);
        });
  }

  void sendFilePiece(const std::shared_ptr<BodyStream>& body, std::uint64_t offset,
                     bool keepAlive) {
    if (offset >= body->length) return finishExchange(keepAlive);
    if (server_.stopping) return close();
    asio::post(*server_.pool, [self = shared_from_this(), body, offset, keepAlive] {
      class Collect : public BodySink {
       public:
        bool write(const char* data, std::size_t size) override {
          text.append(data, size);
          return true;
        }
        std::string text;
      };
      auto piece = std::make_shared<Collect>();
      const std::size_t want =
          static_cast<std::size_t>(std::min<std::uint64_t>(body->length - offset, 256 * 1024));
      bool ok = true;
      try {
        while (ok && piece->text.size() < want)
          ok = body->next(offset + piece->text.size(), want - piece->text.size(), *piece) &&
               !piece->text.empty();
      } catch (const std::exception& e) {
        logLine("error", "response body failed", {{"error", e.what()}});
        ok = false;
      }
      asio::post(self->server_.io, [self, body, offset, keepAlive, piece, ok] {
        if (!ok || self->closed_) return self->close();  // the length cannot be kept: abort
        self->arm(self->limits_.writeTimeout, false);
        asio::async_write(self->socket_, asio::buffer(piece->text),
                          [self, body, offset, keepAlive, piece](error_code ec, std::size_t n) {
                            self->disarm();
                            if (ec) return self->close();
                            self->sendFilePiece(body, offset + n, keepAlive);
                          });
      });
    });
  }

  /// An event stream: the head now, then chunks whenever the pump finds some.
  void startLive(HttpResponse res) {
    auto slot = std::make_shared<LiveSlot>();
    slot->connection = weak_from_this();
    slot->stream = std::move(*res.live);
    liveSlot_ = slot;
    auto text =
        std::make_shared<std::string>(headText(res, "Transfer-Encoding: chunked\r\n", false));
    arm(limits_.writeTimeout, false);
    asio::async_write(socket_, asio::buffer(*text),
                      [self = shared_from_this(), text, slot](error_code ec, std::size_t) {
                        self->disarm();
                        if (ec) {
                          // The pump still owns the stream: it sees `gone` and finishes it.
                          self->close();
                        }
                        self->server_.addLive(slot);
                        if (!ec) self->watchForHangUp();
                      });
  }

  /// While a stream is open the client sends nothing; a read that ends means it has gone, and
  /// the stream is dropped at once rather than at its next keep-alive.
  void watchForHangUp() {
    socket_.async_read_some(asio::buffer(scratch_),
                            [self = shared_from_this()](error_code ec, std::size_t) {
                              if (ec || self->closed_) return self->close();
                              self->watchForHangUp();
                            });
  }

  HttpServer::Impl& server_;
  const HttpLimits& limits_;
  tcp::socket socket_;
  asio::steady_timer timer_;
  std::uint64_t timerGeneration_ = 0;
  bool timedOut_ = false;
  bool closed_ = false;
  beast::flat_buffer buffer_;
  std::optional<http::request_parser<http::string_body>> parser_;
  HttpRequest request_;
  std::string remote_;
  unsigned version_ = 11;
  bool keepAlive_ = true;
  bool headOnly_ = false;
  std::shared_ptr<LiveSlot> liveSlot_;
  bool lineEnded_ = false;     ///< the request line's CRLF has arrived
  bool receivedHead_ = false;  ///< a byte of this request has arrived
  std::array<char, 4096> scratch_{};
  std::size_t drained_ = 0;
};

}  // namespace

void HttpServer::Impl::accept() {
  acceptor.async_accept([this](error_code ec, tcp::socket socket) {
    if (stopping || !acceptor.is_open()) return;
    if (ec) {
      // Out of descriptors (EMFILE) and the like: retry shortly rather than spin.
      logLine("warn", "accept failed", {{"error", ec.message()}});
      acceptRetry.expires_after(std::chrono::milliseconds(100));
      acceptRetry.async_wait([this](error_code e) {
        if (!e) accept();
      });
      return;
    }
    setCloseOnExec(socket.native_handle());
    error_code ignored;
    const std::size_t cap = static_cast<std::size_t>(std::max(limits.maxConnections, 1));
    if (open.size() >= cap + cap / 4 + 1) {
      // Even a refusal holds a descriptor until its answer is out: past these, close at once.
      socket.close(ignored);
      accept();
      return;
    }
    // Headers and body go out in one write, but a chunk of an event stream must not wait
    // for the client's delayed ACK.
    socket.set_option(tcp::no_delay(true), ignored);
    const tcp::endpoint peer = socket.remote_endpoint(ignored);
    std::string remote = peer.address().to_string();
    const int count = ++perClient[remote];
    auto connection = std::make_shared<Connection>(*this, std::move(socket), remote);
    open.insert(connection);
    if (count > limits.maxConnectionsPerClient)
      connection->refuseCrowded();
    else if (open.size() > cap)
      connection->refuseFull();
    else
      connection->start();
    accept();
  });
}

void HttpServer::Impl::connectionClosed(const std::shared_ptr<Connection>& c,
                                        const std::string& remote) {
  const auto it = perClient.find(remote);
  if (it != perClient.end() && --it->second <= 0) perClient.erase(it);
  open.erase(c);
}

void HttpServer::Impl::addLive(const std::shared_ptr<LiveSlot>& slot) {
  {
    const std::lock_guard lock(liveMutex);
    live.push_back(slot);
  }
  liveCv.notify_all();
}

bool HttpServer::Impl::turn(const std::shared_ptr<LiveSlot>& slot) {
  if (slot->gone) return true;
  if (slot->writing) return false;
  std::string out;
  bool more = false;
  try {
    more = slot->stream.poll(out);
  } catch (const std::exception& e) {
    logLine("error", "event stream failed", {{"error", e.what()}});
    more = false;
  }
  if (more && out.empty()) return false;
  slot->writing = true;
  ++liveWrites;
  asio::post(io, [this, slot, out = std::move(out), more] {
    if (auto c = slot->connection.lock()) return c->writeLive(slot, out, more);
    --liveWrites;
    slot->gone = true;
    slot->writing = false;
  });
  return !more;
}

void HttpServer::Impl::pump() {
  std::unique_lock lock(liveMutex);
  while (!pumpStop) {
    if (live.empty()) {
      liveCv.wait(lock, [&] { return pumpStop || !live.empty(); });
      continue;
    }
    const std::vector<std::shared_ptr<LiveSlot>> slots = live;
    lock.unlock();
    std::vector<LiveSlot*> done;
    for (const auto& slot : slots) {
      if (!turn(slot)) continue;
      if (slot->stream.finished) slot->stream.finished();
      done.push_back(slot.get());
    }
    lock.lock();
    live.erase(std::remove_if(live.begin(), live.end(),
                              [&](const std::shared_ptr<LiveSlot>& s) {
                                return std::find(done.begin(), done.end(), s.get()) != done.end();
                              }),
               live.end());
    if (live.empty()) liveCv.notify_all();  // stop() may be waiting for the streams to end
    liveCv.wait_for(lock, limits.pumpInterval, [&] { return pumpStop; });
  }
}

HttpServer::HttpServer(HttpLimits limits, HttpService service)
    : impl_(std::make_unique<Impl>(limits, std::move(service))) {}

HttpServer::~HttpServer() {
  stop();
}

int HttpServer::bind(const std::string& host, int port) {
  Impl& s = *impl_;
  s.address = host + ":" + std::to_string(port);
  const auto fail = [&](const std::string& why) {
    throw std::runtime_error("cannot listen on " + s.address + ": " + why);
  };
  error_code ec;
  tcp::resolver resolver(s.io);
  const auto found = resolver.resolve(host, std::to_string(port),
                                      tcp::resolver::passive | tcp::resolver::numeric_service, ec);
  if (ec || found.empty()) fail("cannot resolve '" + host + "' (" + ec.message() + ")");
  const tcp::endpoint endpoint = found.begin()->endpoint();
  s.acceptor.open(endpoint.protocol(), ec);
  if (ec) fail(ec.message());
  setCloseOnExec(s.acceptor.native_handle());
  // SO_REUSEADDR lets a restarted daemon bind over its old TIME_WAIT connections, and on Linux
  // never lets two sockets listen on one address. SO_REUSEPORT (cpp-httplib's default) would:
  // a second daemon (any local user's) would get part of the traffic, tokens included.
  s.acceptor.set_option(tcp::acceptor::reuse_address(true), ec);
  s.acceptor.bind(endpoint, ec);
  if (ec)
    fail(ec.message() + (ec == asio::error::address_in_use
                             ? " (another process, perhaps another nbflipd, listens there)"
                             : ""));
  s.acceptor.listen(asio::socket_base::max_listen_connections, ec);
  if (ec) fail(ec.message());
  const int bound = s.acceptor.local_endpoint().port();
  s.address = host + ":" + std::to_string(bound);
  return bound;
}

bool HttpServer::listensOnLoopbackOnly() const {
  error_code ec;
  const tcp::endpoint local = impl_->acceptor.local_endpoint(ec);
  return !ec && local.address().is_loopback();
}

void HttpServer::start() {
  Impl& s = *impl_;
  if (s.started) return;
  s.started = true;
  s.pool.emplace(static_cast<std::size_t>(std::max(1, s.limits.handlerThreads)));
  s.accept();
  s.ioThread = std::thread([&s] { s.io.run(); });
  s.pumpThread = std::thread([&s] { s.pump(); });
}

void HttpServer::stop() {
  Impl& s = *impl_;
  if (!s.started || s.stopped) return;
  s.stopped = true;
  s.stopping = true;
  asio::post(s.io, [&s] {
    error_code ignored;
    s.acceptor.close(ignored);
    s.acceptRetry.cancel();
  });
  // The service has seen its stop flag: its streams send their last words and end within a
  // turn of the pump or two. Give them a moment, then the pump stops.
  {
    std::unique_lock lock(s.liveMutex);
    s.liveCv.wait_for(lock, std::chrono::seconds(2), [&] { return s.live.empty(); });
    s.pumpStop = true;
  }
  s.liveCv.notify_all();
  s.pumpThread.join();
  for (const auto& slot : s.live)
    if (slot->stream.finished) slot->stream.finished();
  s.live.clear();
  for (int i = 0; i < 100 && s.liveWrites > 0; ++i)
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  // Handlers still running finish (their answers find the connections closed).
  s.pool->join();
  asio::post(s.io, [&s] {
    const auto connections = s.open;
    for (const auto& c : connections)
      c->close();
    s.io.stop();
  });
  s.ioThread.join();
}

}  // namespace nbflip::server
