// The RFC 9457 problem body every error response carries.
#include <gtest/gtest.h>

#include "server/ApiError.h"

namespace nbflip::server {
namespace {

TEST(Problem, BodyFollowsRfc9457) {
  const auto p = problemBody(422, "invalid-scene", "2 problems", {{"/domain", "missing"}});
  EXPECT_EQ(p["type"], "urn:nbflip:problem:invalid-scene");
  EXPECT_EQ(p["title"], "Unprocessable Content");
  EXPECT_EQ(p["status"], 422);
  EXPECT_EQ(p["errors"][0]["pointer"], "/domain");
  EXPECT_FALSE(problemBody(404, "x", "y").contains("errors"));
}

}  // namespace
}  // namespace nbflip::server
