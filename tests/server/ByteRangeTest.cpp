// The Range request header (RFC 9110 section 14.2): single ranges, clamped, or refused.
#include <gtest/gtest.h>

#include <cstring>

#include "server/ByteRange.h"

namespace nbflip::server {
namespace {

TEST(ByteRange, WholeFileWithoutHeader) {
  EXPECT_EQ(parseByteRange("", 100).kind, ByteRange::Kind::Whole);
}

TEST(ByteRange, ClosedOpenAndSuffixRanges) {
  ByteRange r = parseByteRange("bytes=10-19", 100);
  ASSERT_EQ(r.kind, ByteRange::Kind::Partial);
  EXPECT_EQ(r.first, 10u);
  EXPECT_EQ(r.last, 19u);
  EXPECT_EQ(r.length(), 10u);

  r = parseByteRange("bytes=90-", 100);  // open-ended: to the last byte
  EXPECT_EQ(r.first, 90u);
  EXPECT_EQ(r.last, 99u);

  r = parseByteRange("bytes=90-5000", 100);  // clamped to the file (RFC 9110 14.1.2)
  EXPECT_EQ(r.last, 99u);

  r = parseByteRange("bytes=-5", 100);  // the last 5 bytes
  EXPECT_EQ(r.first, 95u);
  EXPECT_EQ(r.last, 99u);

  r = parseByteRange("bytes=-500", 100);  // a suffix longer than the file is the whole file
  EXPECT_EQ(r.first, 0u);
  EXPECT_EQ(r.length(), 100u);
}

TEST(ByteRange, RefusesWhatCannotBeServedExactly) {
  for (const char* bad : {"bytes=100-", "bytes=200-300", "bytes=5-2", "bytes=0-5,10-15",
                          "bytes=abc", "items=0-5", "bytes=-0", "bytes=", "bytes=1-x"}) {
    const ByteRange r = parseByteRange(bad, 100);
    EXPECT_EQ(r.kind, ByteRange::Kind::Unsatisfiable) << bad;
    EXPECT_GT(std::strlen(r.reason), 0u) << bad;
  }
  EXPECT_EQ(parseByteRange("bytes=0-0", 0).kind, ByteRange::Kind::Unsatisfiable);
}

}  // namespace
}  // namespace nbflip::server
