// The multipart/form-data parser of uploads: what browsers and curl send, and the refusals that
// keep a hostile body from costing more than the body itself.
#include <gtest/gtest.h>

#include <array>

#include "server/ApiError.h"
#include "server/MultipartForm.h"

namespace nbflip::server {
namespace {

std::string part(const std::string& disposition, const std::string& content) {
  return "--XyZ\r\nContent-Disposition: " + disposition + "\r\nContent-Type: text/plain\r\n\r\n" +
         content + "\r\n";
}

/// The slug of the ApiError that parsing `body` throws, or "" when it parses.
std::string refusal(const std::string& body, const std::string& boundary = "XyZ") {
  try {
    parseMultipart(body, boundary);
  } catch (const ApiError& e) {
    EXPECT_EQ(e.status, 400);
    return e.slug;
  }
  return "";
}

TEST(MultipartForm, ReadsNamesFilenamesAndContentsExactly) {
  const std::string body = "preamble to ignore\r\n" +
                           part("form-data; name=\"scene\"; filename=\"s.json\"", "{\"a\":1}") +
                           part("form-data; name=mesh", "v 1 2 3\r\n--XyNot a boundary\r\n") +
                           "--XyZ--\r\nepilogue";
  using Fields = std::array<std::string, 4>;  // name, filename, content type, content
  const std::vector<Fields> expected = {
      {"scene", "s.json", "text/plain", "{\"a\":1}"},
      {"mesh", "", "text/plain", "v 1 2 3\r\n--XyNot a boundary\r\n"}};
  std::vector<Fields> got;
  for (const StoredFormPart& p : parseMultipart(body, "XyZ"))
    got.push_back({p.name, p.filename, p.contentType, p.content});
  EXPECT_EQ(got, expected);
  EXPECT_TRUE(parseMultipart("--XyZ--\r\n", "XyZ").empty());
}

TEST(MultipartForm, BoundaryComesFromTheContentType) {
  EXPECT_EQ(multipartBoundary("multipart/form-data; boundary=abc"), "abc");
  EXPECT_EQ(multipartBoundary("multipart/form-data; charset=x; boundary=\"a b\""), "a b");
  EXPECT_EQ(multipartBoundary("multipart/form-data"), "");
  EXPECT_EQ(multipartBoundary("multipart/form-data; boundary="), "");
  EXPECT_EQ(multipartBoundary("multipart/form-data; boundary=" + std::string(71, 'b')), "");
}

TEST(MultipartForm, MalformedBodiesAreRefusedNamingTheProblem) {
  EXPECT_EQ(refusal("no delimiter at all"), "malformed-multipart");
  EXPECT_EQ(refusal(part("form-data; name=\"a\"", "x")), "malformed-multipart");  // never closed
  EXPECT_EQ(refusal(part("form-data; filename=\"a\"", "x") + "--XyZ--"), "malformed-multipart");
  EXPECT_EQ(refusal(part("attachment; name=\"a\"", "x") + "--XyZ--"), "malformed-multipart");
  EXPECT_EQ(refusal("--XyZ\r\nContent-Disposition: form-data; name=a\r\n"), "malformed-multipart");
  EXPECT_EQ(refusal("--XyZjunk\r\n"), "malformed-multipart");
  const std::string longHeader =
      "--XyZ\r\nX: " + std::string(kMaxPartHeaderBytes, 'h') + "\r\n\r\nx\r\n--XyZ--";
  EXPECT_EQ(refusal(longHeader), "malformed-multipart");
  std::string many;
  for (std::size_t i = 0; i <= kMaxFormParts; ++i)
    many += part("form-data; name=\"p" + std::to_string(i) + "\"", "");
  EXPECT_EQ(refusal(many + "--XyZ--"), "malformed-multipart");
  // Exactly the limit is fine.
  many.clear();
  for (std::size_t i = 0; i < kMaxFormParts; ++i)
    many += part("form-data; name=\"p" + std::to_string(i) + "\"", "");
  EXPECT_EQ(refusal(many + "--XyZ--"), "");
}

}  // namespace
}  // namespace nbflip::server
