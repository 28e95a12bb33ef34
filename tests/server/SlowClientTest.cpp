// Slow clients cannot keep the daemon from answering (issue 13, problem 4): cpp-httplib held a
// thread per connection, so connections dribbling their headers and open event streams kept
// /healthz waiting for 20-30 s. Each test here failed on that transport.
#include <gtest/gtest.h>

#include <atomic>

#include "RawClient.h"
#include "ServerTestSupport.h"

namespace nbflip::server::test {
namespace {

/// Connections that send a request head one byte at a time, forever, from a thread of their own.
class Dribblers {
 public:
  Dribblers(int port, int count) {
    for (int i = 0; i < count; ++i) {
      const int fd = connectFrom(port);
      EXPECT_GE(fd, 0);
      if (fd >= 0) fds_.push_back(fd);
    }
    thread_ = std::thread([this] {
      const std::string head = "GET /healthz HTTP/1.1\r\nHost: 127.0.0.1\r\nX-Slow: ";
      std::size_t at = 0;
      while (!stop_) {
        const char byte = at < head.size() ? head[at] : 'a';
        ++at;
        for (int fd : fds_)
          ::send(fd, &byte, 1, MSG_NOSIGNAL);
        std::this_thread::sleep_for(50ms);
      }
    });
  }
  ~Dribblers() {
    stop_ = true;
    thread_.join();
    for (int fd : fds_)
      ::close(fd);
  }
  std::size_t size() const { return fds_.size(); }

 private:
  std::vector<int> fds_;
  std::atomic<bool> stop_{false};
  std::thread thread_;
};

/// The slowest of `count` GET /healthz on fresh connections.
std::chrono::milliseconds slowestHealthz(int port, int count) {
  std::chrono::milliseconds slowest{0};
  for (int i = 0; i < count; ++i) {
    httplib::Client client("127.0.0.1", port);
    client.set_connection_timeout(5, 0);
    client.set_read_timeout(5, 0);
    const auto asked = std::chrono::steady_clock::now();
    const auto r = client.Get("/healthz");
    const auto took = std::chrono::duration_cast<std::chrono::milliseconds>(
        std::chrono::steady_clock::now() - asked);
    EXPECT_TRUE(r && r->status == 200) << "healthz " << i << " failed";
    slowest = std::max(slowest, took);
  }
  return slowest;
}

DaemonConfig slowClientConfig(const std::filesystem::path& dir) {
  DaemonConfig c = testConfig(dir);
  c.maxConnectionsPerClient = 1000;  // every client here is 127.0.0.1
  return c;
}

TEST(SlowClients, HealthzAnswersWithinASecondWhile64ConnectionsDribbleHeaders) {
  TempDir dir;
  LocalDaemon d(slowClientConfig(dir.path()));
  Dribblers dribblers(d.port, 64);
  ASSERT_EQ(dribblers.size(), 64u);
  std::this_thread::sleep_for(500ms);  // every dribbler is connected and mid-head
  EXPECT_LT(slowestHealthz(d.port, 10), 1000ms);
}

TEST(SlowClients, HealthzAndEventsFlowWith300OpenStreamsAndDribblers) {
  TempDir dir;
  LocalDaemon d(slowClientConfig(dir.path()));
  Api api(d.port);
  const std::string id = api.submit(tinyScene(400));
  ASSERT_GE(api.waitForFrames(id, 1), 1);
  const std::string request =
      "GET /v1/jobs/" + id +
      "/events HTTP/1.1\r\nHost: 127.0.0.1\r\nAccept: text/event-stream\r\n\r\n";
  std::vector<int> streams;
  for (int i = 0; i < 300; ++i) {
    const int fd = connectFrom(d.port);
    ASSERT_GE(fd, 0) << i;
    ASSERT_TRUE(sendText(fd, request));
    streams.push_back(fd);
  }
  const std::string first = readHead(streams[0]);
  EXPECT_EQ(first.rfind("HTTP/1.1 200", 0), 0u) << first;
  EXPECT_EQ(readHead(streams[299]).rfind("HTTP/1.1 200", 0), 0u);
  Dribblers dribblers(d.port, 64);
  std::this_thread::sleep_for(500ms);

  EXPECT_LT(slowestHealthz(d.port, 10), 1000ms);

  // The first stream still gets live events: a frame event newer than what it had replayed.
  std::string seen = readAvailable(streams[0], 300ms);
  const auto lastId = [](const std::string& text) {
    long long last = 0;
    for (std::size_t at = text.find("\nid: "); at != std::string::npos;
         at = text.find("\nid: ", at + 1))
      last = std::max(last, std::atoll(text.c_str() + at + 5));
    return last;
  };
  const long long replayed = lastId("\n" + seen);
  long long latest = replayed;
  const auto deadline = std::chrono::steady_clock::now() + 30s;
  while (latest <= replayed && std::chrono::steady_clock::now() < deadline) {
    seen += readAvailable(streams[0], 200ms);
    latest = lastId("\n" + seen);
  }
  EXPECT_GT(latest, replayed) << "no live event within 30 s; got:\n" << seen.substr(0, 2000);
  for (int fd : streams)
    ::close(fd);
  api.post("/v1/jobs/" + id + "/cancel", "");
}

TEST(SlowClients, AHeadNotCompleteWithinTheDeadlineIsAnswered408AndClosed) {
  TempDir dir;
  DaemonConfig c = testConfig(dir.path());
  c.headerTimeoutSeconds = 1;
  LocalDaemon d(c);
  const int fd = connectFrom(d.port);
  ASSERT_GE(fd, 0);
  const auto started = std::chrono::steady_clock::now();
  ASSERT_TRUE(sendText(fd, "GET /healthz HTTP/1.1\r\nHost: 127.0.0.1\r\n"));
  // Keep sending, slowly: each byte would have restarted a per-read timeout.
  std::string answer;
  for (int i = 0; i < 40 && answer.empty(); ++i) {
    ::send(fd, "a", 1, MSG_NOSIGNAL);
    answer = readAvailable(fd, 100ms);
  }
  answer += readHead(fd);
  EXPECT_LT(std::chrono::steady_clock::now() - started, 3s);
  EXPECT_EQ(answer.rfind("HTTP/1.1 408", 0), 0u) << answer;
  EXPECT_NE(answer.find("application/problem+json"), std::string::npos) << answer;
  EXPECT_TRUE(closedWithin(fd, 3000ms));
  ::close(fd);

  // A connection that sends nothing at all is closed without an answer.
  const int idle = connectFrom(d.port);
  EXPECT_TRUE(closedWithin(idle, 3000ms));
  ::close(idle);
  Api api(d.port);
  EXPECT_EQ(api.get("/healthz")->status, 200);
}

/// Asks `ask` on fresh connections from `from` until one is answered 200 (a closed connection's
/// slot is freed on the server's I/O thread a moment later), for up to 2 s; the last answer.
std::string askUntilServed(int port, const char* from, const std::string& ask) {
  std::string answer;
  for (int attempt = 0; attempt < 100 && answer.rfind("HTTP/1.1 200", 0) != 0; ++attempt) {
    std::this_thread::sleep_for(20ms);
    const int fd = connectFrom(port, from);
    sendText(fd, ask);
    answer = readHead(fd);
    ::close(fd);
  }
  return answer;
}

TEST(SlowClients, AClientPastItsConnectionLimitIsRefusedWhileOthersAreServed) {
  TempDir dir;
  DaemonConfig c = testConfig(dir.path());
  c.maxConnectionsPerClient = 4;
  LocalDaemon d(c);
  std::vector<int> held;
  for (int i = 0; i < 4; ++i) {
    held.push_back(connectFrom(d.port));
    ASSERT_GE(held.back(), 0);
  }
  const std::string ask = "GET /healthz HTTP/1.1\r\nHost: 127.0.0.1\r\n\r\n";
  // The fifth from the same address is refused...
  const int fifth = connectFrom(d.port);
  ASSERT_GE(fifth, 0);
  sendText(fifth, ask);
  const std::string refused = readHead(fifth);
  EXPECT_EQ(refused.rfind("HTTP/1.1 503", 0), 0u) << refused;
  EXPECT_NE(refused.find("Retry-After: 5"), std::string::npos) << refused;
  EXPECT_TRUE(closedWithin(fifth, 3000ms));
  ::close(fifth);
  // ...while another address (127.0.0.2 is loopback too) is served.
  const int other = connectFrom(d.port, "127.0.0.2");
  ASSERT_GE(other, 0) << "cannot bind 127.0.0.2";
  sendText(other, ask);
  EXPECT_EQ(readHead(other).rfind("HTTP/1.1 200", 0), 0u);
  ::close(other);
  // Once one of its connections closes, the first address is served again.
  ::close(held.back());
  held.pop_back();
  const std::string again = askUntilServed(d.port, "127.0.0.1", ask);
  EXPECT_EQ(again.rfind("HTTP/1.1 200", 0), 0u) << again;
  for (int fd : held)
    ::close(fd);
}

TEST(SlowClients, PastTheServersConnectionLimitClientsAreRefusedThenClosedUnanswered) {
  TempDir dir;
  DaemonConfig c = testConfig(dir.path());
  c.maxConnectionsPerClient = 1000;  // every client here is loopback: the server-wide cap counts
  c.maxConnections = 4;
  LocalDaemon d(c);
  std::vector<int> held;
  for (int i = 0; i < 4; ++i) {
    held.push_back(connectFrom(d.port, i % 2 == 0 ? "127.0.0.1" : "127.0.0.2"));
    ASSERT_GE(held.back(), 0);
  }
  const std::string ask = "GET /healthz HTTP/1.1\r\nHost: 127.0.0.1\r\n\r\n";
  // A fifth connection, from yet another address, is answered 503, and while refusals still
  // hold their slots (one, a quarter of 4 rounded up, beside the fifth's) more are closed before
  // any answer. A refusal holds its slot for up to a second after its answer: a machine so
  // loaded that the seventh is accepted later than that sees it answered 503, so the round is
  // tried up to three times (without the unanswered close it fails every time).
  bool closedUnanswered = false;
  for (int round = 0; round < 3 && !closedUnanswered; ++round) {
    const int fifth = connectFrom(d.port, "127.0.0.3");
    ASSERT_GE(fifth, 0) << "cannot bind 127.0.0.3";
    sendText(fifth, ask);
    const std::string refused = readHead(fifth);
    EXPECT_EQ(refused.rfind("HTTP/1.1 503", 0), 0u) << refused;
    EXPECT_NE(refused.find("Retry-After: 5"), std::string::npos) << refused;
    const int sixth = connectFrom(d.port, "127.0.0.4");
    ASSERT_GE(sixth, 0);
    const int seventh = connectFrom(d.port, "127.0.0.5");
    ASSERT_GE(seventh, 0);
    // What arrives before the server closes it (within 3 s): nothing.
    std::string answered;
    bool closed = false;
    for (const auto deadline = std::chrono::steady_clock::now() + 3s;
         !closed && std::chrono::steady_clock::now() < deadline;) {
      const std::string got = readAvailable(seventh, 50ms);
      answered += got;
      closed = got.empty() && closedWithin(seventh, 10ms);
    }
    closedUnanswered = closed && answered.empty();
    ::close(seventh);
    ::close(sixth);
    ::close(fifth);
    // The server closes its ends once it reads ours: the next round starts from four again.
    std::this_thread::sleep_for(200ms);
  }
  EXPECT_TRUE(closedUnanswered) << "past the cap plus a quarter, a connection was answered or kept";
  // The held ones are served all along, and once one closes a new client is served again.
  sendText(held[0], ask);
  EXPECT_EQ(readHead(held[0]).rfind("HTTP/1.1 200", 0), 0u);
  ::close(held.back());
  held.pop_back();
  const std::string again = askUntilServed(d.port, "127.0.0.6", ask);
  EXPECT_EQ(again.rfind("HTTP/1.1 200", 0), 0u) << again;
  for (int fd : held)
    ::close(fd);
}

}  // namespace
}  // namespace nbflip::server::test
