// Request heads are bounded before anything else happens (issue 13, problem 3): cpp-httplib
// 0.11.4 accepted 80 MB of header lines, and read a 200 MB header line or request line whole
// before refusing it. The daemon runs as a child so its resident memory can be watched.
#include <gtest/gtest.h>

#include <atomic>

#include "RawClient.h"
#include "ServerTestSupport.h"

namespace nbflip::server::test {
namespace {

constexpr long long kMiB = 1 << 20;

/// Sends `prefix`, then `total` bytes made by repeating `unit` from another thread (stopping when
/// the daemon closes), and returns the head of the answer.
std::string flood(int port, const std::string& prefix, const std::string& unit, long long total) {
  const int fd = connectFrom(port, "127.0.0.1", 20s);
  EXPECT_GE(fd, 0);
  if (fd < 0) return "";
  std::atomic<bool> done{false};
  std::thread sender([&] {
    if (!sendText(fd, prefix)) return;
    std::string block;
    while (block.size() < 64 * 1024)
      block += unit;
    for (long long sent = 0; sent < total && !done; sent += static_cast<long long>(block.size()))
      if (!sendText(fd, block)) return;
  });
  const std::string answer = readHead(fd);
  done = true;
  ::shutdown(fd, SHUT_RDWR);
  sender.join();
  ::close(fd);
  return answer;
}

class HeaderLimits : public ::testing::Test {
 protected:
  void SetUp() override {
    daemon = std::make_unique<ChildDaemon>(dir.path() / "data", dir.path() / "nbflipd.log");
    Api api(daemon->port());
    ASSERT_EQ(api.get("/healthz")->status, 200);
    before = static_cast<long long>(residentBytes(daemon->pid()));
  }
  /// The daemon still answers, and its memory did not grow by anything like the flood.
  void expectBoundedAndServing() {
    Api api(daemon->port());
    EXPECT_EQ(api.get("/healthz")->status, 200);
    const auto after = static_cast<long long>(residentBytes(daemon->pid()));
    EXPECT_LT(after - before, 16 * kMiB)
        << "RSS " << before / kMiB << " -> " << after / kMiB << " MiB";
  }

  TempDir dir;
  std::unique_ptr<ChildDaemon> daemon;
  long long before = 0;
};

TEST_F(HeaderLimits, MoreHeaderLinesThanTheLimitAre431) {
  std::string head = "GET /healthz HTTP/1.1\r\nHost: 127.0.0.1\r\n";
  for (int i = 0; i < 120; ++i)
    head += "X-H" + std::to_string(i) + ": v\r\n";
  const int fd = connectFrom(daemon->port());
  ASSERT_TRUE(sendText(fd, head + "\r\n"));
  const std::string answer = readHead(fd) + readAvailable(fd, 500ms);
  ::close(fd);
  EXPECT_EQ(answer.rfind("HTTP/1.1 431", 0), 0u) << answer;
  EXPECT_NE(answer.find("application/problem+json"), std::string::npos) << answer;
  EXPECT_NE(answer.find("100 header lines"), std::string::npos) << answer;
  expectBoundedAndServing();
}

TEST_F(HeaderLimits, EightyMegabytesOfHeaderLinesAre431WithoutBeingRead) {
  const auto asked = std::chrono::steady_clock::now();
  const std::string answer =
      flood(daemon->port(), "GET /healthz HTTP/1.1\r\nHost: 127.0.0.1\r\n",
            "X-Padding: aaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaa\r\n", 80 * kMiB);
  EXPECT_EQ(answer.rfind("HTTP/1.1 431", 0), 0u) << answer.substr(0, 300);
  EXPECT_LT(std::chrono::steady_clock::now() - asked, 10s);
  expectBoundedAndServing();
}

TEST_F(HeaderLimits, AHeaderLineOf200MegabytesIs431WithoutBeingRead) {
  const std::string answer =
      flood(daemon->port(), "GET /healthz HTTP/1.1\r\nHost: 127.0.0.1\r\nX-Big: ", "a", 200 * kMiB);
  EXPECT_EQ(answer.rfind("HTTP/1.1 431", 0), 0u) << answer.substr(0, 300);
  expectBoundedAndServing();
}

TEST_F(HeaderLimits, ARequestLineOf200MegabytesIs414WithoutBeingRead) {
  const auto asked = std::chrono::steady_clock::now();
  const std::string answer = flood(daemon->port(), "GET /", "a", 200 * kMiB);
  EXPECT_EQ(answer.rfind("HTTP/1.1 414", 0), 0u) << answer.substr(0, 300);
  EXPECT_NE(answer.find("application/problem+json"), std::string::npos);
  EXPECT_LT(std::chrono::steady_clock::now() - asked, 10s);
  expectBoundedAndServing();
}

TEST_F(HeaderLimits, ACompleteRequestLinePastTheLimitIs414) {
  // 10 KB: under the head limit, over the request line limit (8 KB).
  Api api(daemon->port());
  const auto r = api.get("/v1/jobs/" + std::string(10 * 1024, 'a'));
  expectProblem(r, 414, "uri-too-long");
  expectBoundedAndServing();
}

}  // namespace
}  // namespace nbflip::server::test
