// Job ids: random 128-bit hex, and nothing else passes the check.
#include <gtest/gtest.h>

#include <string>

#include "server/JobId.h"

namespace nbflip::server {
namespace {

TEST(JobIds, AreRandom128BitHex) {
  const std::string a = newJobId();
  const std::string b = newJobId();
  EXPECT_EQ(a.size(), 32u);
  EXPECT_NE(a, b);
  EXPECT_TRUE(isValidJobId(a));
  EXPECT_FALSE(isValidJobId("../../etc/passwd"));
  EXPECT_FALSE(isValidJobId(a.substr(1)));
  EXPECT_FALSE(isValidJobId("ABCDEF0123456789ABCDEF0123456789"));
}

}  // namespace
}  // namespace nbflip::server
