// Last-Event-ID (GET /v1/jobs/{id}/events): where a reconnecting client's replay starts.
#include <gtest/gtest.h>

#include "server/LastEventId.h"

namespace nbflip::server {
namespace {

TEST(LastEventId, AbsentIsZeroAndDecimalsAreRead) {
  EXPECT_EQ(parseLastEventId(""), 0);
  EXPECT_EQ(parseLastEventId("0"), 0);
  EXPECT_EQ(parseLastEventId("42"), 42);
  EXPECT_EQ(parseLastEventId("007"), 7);
  EXPECT_EQ(parseLastEventId("999999999999999999"), 999999999999999999);  // 18 digits
}

TEST(LastEventId, AnythingButDigitsIsRefused) {
  for (const char* bad : {"-1", "+1", " 1", "1 ", "1a", "0x10", "1e3", "1.0", "-",
                          "9999999999999999999" /* 19 digits */}) {
    EXPECT_FALSE(parseLastEventId(bad).has_value()) << bad;
  }
}

}  // namespace
}  // namespace nbflip::server
