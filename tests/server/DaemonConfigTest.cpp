// nbflipd's command line (CLI11): defaults, values, refusals, token sources and the usage.
#include <gtest/gtest.h>

#include <fstream>
#include <string>
#include <vector>

#include "server/DaemonConfig.h"
#include "tests/support/TempDir.h"

namespace nbflip::server {
namespace {

TEST(DaemonConfig, DefaultsAreLoopbackWithoutToken) {
  const DaemonArgs a = parseDaemonArgs({}, nullptr);
  ASSERT_TRUE(a.config);
  EXPECT_EQ(a.config->host, "127.0.0.1");
  EXPECT_EQ(a.config->port, 8080);
  EXPECT_TRUE(a.config->token.empty());
}

TEST(DaemonConfig, ParsesFlagsAndReportsEveryError) {
  DaemonArgs a = parseDaemonArgs({"--listen", "0.0.0.0:0", "--workers=3", "--threads-per-job", "2"},
                                 "secret\n");
  ASSERT_TRUE(a.config);
  EXPECT_EQ(a.config->host, "0.0.0.0");
  EXPECT_EQ(a.config->port, 0);
  EXPECT_EQ(a.config->workers, 3);
  EXPECT_EQ(a.config->threadsPerJob, 2);
  EXPECT_EQ(a.config->token, "secret");

  // The transport's limits reach HttpLimits unchanged (seconds become milliseconds).
  a = parseDaemonArgs(
      {"--max-header-count", "7", "--max-header-bytes", "4096", "--max-request-line-bytes", "512",
       "--header-timeout-seconds", "0.5", "--body-timeout-seconds", "3",
       "--max-connections-per-client", "9", "--max-connections", "33", "--http-threads", "4"},
      nullptr);
  ASSERT_TRUE(a.config);
  const HttpLimits limits = a.config->httpLimits();
  EXPECT_EQ(limits.maxHeaderCount, 7u);
  EXPECT_EQ(limits.maxHeaderBytes, 4096u);
  EXPECT_EQ(limits.maxRequestLineBytes, 512u);
  EXPECT_EQ(limits.headerTimeout, std::chrono::milliseconds(500));
  EXPECT_EQ(limits.bodyTimeout, std::chrono::milliseconds(3000));
  EXPECT_EQ(limits.maxConnectionsPerClient, 9);
  EXPECT_EQ(limits.maxConnections, 33);
  EXPECT_EQ(limits.handlerThreads, 4);

  // Each bad argument is refused with a message naming its option (CLI11 stops at the first).
  for (const std::vector<std::string>& bad : {std::vector<std::string>{"--listen", "nohost"},
                                              {"--workers", "0"},
                                              {"--bogus"},
                                              {"--max-frames"},
                                              {"--max-cells=12"},
                                              {"--listen", "h:70000"},
                                              {"--header-timeout-seconds", "0"},
                                              {"--max-header-count", "0"},
                                              {"--max-connections", "0"},
                                              {"--store-wait-seconds", "-1"},
                                              {"--store-wait-seconds", "1e12"}}) {
    a = parseDaemonArgs(bad, nullptr);
    EXPECT_FALSE(a.config) << bad[0];
    ASSERT_EQ(a.errors.size(), 1u) << bad[0];
    EXPECT_NE(a.errors[0].find(bad[0].substr(0, bad[0].find('='))), std::string::npos)
        << a.errors[0];
  }

  a = parseDaemonArgs({"--token-file", "/nonexistent/token"}, nullptr);
  EXPECT_FALSE(a.config);
  ASSERT_EQ(a.errors.size(), 1u);
  EXPECT_NE(a.errors[0].find("cannot be read"), std::string::npos);

  const nbflip::testing::TempDir dir;
  const std::string empty = (dir / "empty-token").string();
  std::ofstream(empty) << "  \n";
  a = parseDaemonArgs({"--token-file", empty}, nullptr);
  EXPECT_FALSE(a.config);
  EXPECT_TRUE(parseDaemonArgs({"--help"}, nullptr).help);
  EXPECT_TRUE(parseDaemonArgs({"-h"}, nullptr).help);
}

TEST(DaemonConfig, UsageListsEveryOptionWithTheDefaultsOfDaemonConfig) {
  const std::string usage = daemonUsage();
  for (const char* option : {"--listen",
                             "--data-dir",
                             "--workers",
                             "--threads-per-job",
                             "--http-threads",
                             "--token-file",
                             "--max-body-bytes",
                             "--max-mesh-triangles",
                             "--max-cells",
                             "--max-resolution",
                             "--max-frames",
                             "--max-queued",
                             "--max-event-streams",
                             "--keep-alive-seconds",
                             "--allow-unauthenticated",
                             "--max-request-line-bytes",
                             "--max-header-bytes",
                             "--max-header-count",
                             "--header-timeout-seconds",
                             "--body-timeout-seconds",
                             "--idle-timeout-seconds",
                             "--write-timeout-seconds",
                             "--max-connections-per-client",
                             "--help"})
    EXPECT_NE(usage.find(option), std::string::npos) << option << " missing in\n" << usage;
  const DaemonConfig defaults;
  EXPECT_NE(usage.find("127.0.0.1:8080"), std::string::npos) << usage;
  EXPECT_NE(usage.find(std::to_string(defaults.maxBodyBytes)), std::string::npos) << usage;
  EXPECT_NE(usage.find(std::to_string(defaults.keepAliveSeconds)), std::string::npos) << usage;
}

}  // namespace
}  // namespace nbflip::server
