// Listening beyond loopback without a token needs --allow-unauthenticated (DESIGN.md section 7;
// issue 13, problem 8: the container listened on 0.0.0.0 without a token or a word about it).
#include <gtest/gtest.h>

#include "ServerTestSupport.h"

namespace nbflip::server::test {
namespace {

TEST(AuthBind, BeyondLoopbackWithoutATokenTheDaemonRefusesToStart) {
  TempDir dir;
  ChildDaemon daemon(dir.path() / "data", dir.path() / "nbflipd.log", "0.0.0.0:0", false);
  const std::optional<int> exit = daemon.exitWithin(20s);
  ASSERT_TRUE(exit) << "nbflipd serves 0.0.0.0 without a token";
  EXPECT_EQ(*exit, 1);
  const std::string log = readFile(dir.path() / "nbflipd.log");
  EXPECT_NE(log.find("refusing to listen on 0.0.0.0"), std::string::npos) << log;
  EXPECT_NE(log.find("--allow-unauthenticated"), std::string::npos) << log;
  EXPECT_NE(log.find("NBFLIP_TOKEN"), std::string::npos) << log;
}

TEST(AuthBind, ATokenOrTheExplicitFlagLetsItListenThereAndTheFlagIsLogged) {
  TempDir dir;
  DaemonConfig c = testConfig(dir.path() / "a");
  c.host = "0.0.0.0";
  c.token = "s3cret";
  {
    LocalDaemon withToken(c);
    EXPECT_EQ(Api(withToken.port, "s3cret").get("/v1/jobs")->status, 200);
  }
  c.token.clear();
  c.allowUnauthenticated = true;
  ::testing::internal::CaptureStderr();
  {
    LocalDaemon open(c);
    EXPECT_EQ(Api(open.port).get("/v1/jobs")->status, 200);
  }
  const std::string log = ::testing::internal::GetCapturedStderr();
  EXPECT_NE(log.find("WITHOUT authentication"), std::string::npos) << log;
  EXPECT_TRUE(parseDaemonArgs({"--allow-unauthenticated"}, nullptr).config->allowUnauthenticated);
  EXPECT_FALSE(parseDaemonArgs({}, nullptr).config->allowUnauthenticated);
}

}  // namespace
}  // namespace nbflip::server::test
