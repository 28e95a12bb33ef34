// The daemon owns its address alone (issue 13, problem 5): cpp-httplib's default SO_REUSEPORT
// let a second nbflipd bind the same port and take part of the traffic, tokens included.
#include <gtest/gtest.h>

#include "ServerTestSupport.h"

namespace nbflip::server::test {
namespace {

TEST(ExclusiveBind, SecondDaemonOnATakenPortExitsNamingTheAddress) {
  TempDir dir;
  ChildDaemon first(dir.path() / "first", dir.path() / "first.log");
  const std::string address = "127.0.0.1:" + std::to_string(first.port());

  ChildDaemon second(dir.path() / "second", dir.path() / "second.log", address, false);
  const std::optional<int> exit = second.exitWithin(20s);
  ASSERT_TRUE(exit) << "the second daemon is still running on " << address << ":\n"
                    << readFile(dir.path() / "second.log");
  EXPECT_EQ(*exit, 1);
  const std::string log = readFile(dir.path() / "second.log");
  EXPECT_NE(log.find("cannot listen on " + address), std::string::npos) << log;
  EXPECT_NE(log.find("in use"), std::string::npos) << log;

  // The first one still answers every request itself.
  Api api(first.port());
  for (int i = 0; i < 10; ++i)
    EXPECT_EQ(api.get("/healthz")->status, 200);
}

}  // namespace
}  // namespace nbflip::server::test
