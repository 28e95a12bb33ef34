// Pure functions of the daemon: byte ranges, mesh upload checks, command-line parsing and the
// problem body.
#include <gtest/gtest.h>

#include <cstring>
#include <fstream>

#include "server/ApiError.h"
#include "server/ByteRange.h"
#include "server/DaemonConfig.h"
#include "server/JobId.h"
#include "server/MeshUpload.h"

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

TEST(MeshUpload, CountsTrianglesFromEachFormat) {
  // A quad and a triangle: 2 + 1 triangles.
  const std::string obj = "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nf 1 2 3 4\nf 1 2 3\n# f 9 9 9\n";
  MeshUploadCheck c = checkMeshUpload("quad.OBJ", obj);
  EXPECT_TRUE(c.error.empty()) << c.error;
  EXPECT_EQ(c.extension, "obj");
  EXPECT_EQ(c.triangles, 3u);

  std::string stl(84 + 2 * 50, '\0');
  const std::uint32_t two = 2;
  std::memcpy(stl.data() + 80, &two, 4);
  c = checkMeshUpload("part.stl", stl);
  EXPECT_TRUE(c.error.empty()) << c.error;
  EXPECT_EQ(c.triangles, 2u);

  const std::string ascii =
      "solid x\n facet normal 0 0 1\n outer loop\n endloop\n endfacet\nendsolid\n";
  EXPECT_EQ(checkMeshUpload("a.stl", ascii).triangles, 1u);

  const std::string ply = "ply\nformat ascii 1.0\nelement vertex 3\nelement face 1\nend_header\n";
  EXPECT_EQ(checkMeshUpload("a.ply", ply).triangles, 1u);
}

TEST(MeshUpload, RejectsUnknownFormatsAndEmptyMeshes) {
  EXPECT_FALSE(checkMeshUpload("mesh.fbx", "x").error.empty());
  EXPECT_FALSE(checkMeshUpload("noext", "x").error.empty());
  EXPECT_FALSE(checkMeshUpload("a.obj", "").error.empty());
  EXPECT_FALSE(checkMeshUpload("a.obj", "v 0 0 0\n").error.empty());  // no faces
  EXPECT_FALSE(checkMeshUpload("a.stl", "garbage that is not an stl").error.empty());
  EXPECT_FALSE(checkMeshUpload("a.ply", "ply\nend_header\n").error.empty());
}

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

  // Each bad argument is refused with a message naming its option (CLI11 stops at the first).
  for (const std::vector<std::string>& bad : {std::vector<std::string>{"--listen", "nohost"},
                                              {"--workers", "0"},
                                              {"--bogus"},
                                              {"--max-frames"},
                                              {"--max-cells=12"},
                                              {"--listen", "h:70000"}}) {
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

  const std::string empty = testing::TempDir() + "/empty-token";
  std::ofstream(empty) << "  \n";
  a = parseDaemonArgs({"--token-file", empty}, nullptr);
  EXPECT_FALSE(a.config);
  EXPECT_TRUE(parseDaemonArgs({"--help"}, nullptr).help);
  EXPECT_TRUE(parseDaemonArgs({"-h"}, nullptr).help);
}

TEST(DaemonConfig, UsageListsEveryOptionWithTheDefaultsOfDaemonConfig) {
  const std::string usage = daemonUsage();
  for (const char* option :
       {"--listen", "--data-dir", "--workers", "--threads-per-job", "--http-threads",
        "--token-file", "--max-body-bytes", "--max-mesh-triangles", "--max-cells",
        "--max-resolution", "--max-frames", "--max-queued", "--max-event-streams",
        "--keep-alive-seconds", "--help"})
    EXPECT_NE(usage.find(option), std::string::npos) << option << " missing in\n" << usage;
  const DaemonConfig defaults;
  EXPECT_NE(usage.find("127.0.0.1:8080"), std::string::npos) << usage;
  EXPECT_NE(usage.find(std::to_string(defaults.maxBodyBytes)), std::string::npos) << usage;
  EXPECT_NE(usage.find(std::to_string(defaults.keepAliveSeconds)), std::string::npos) << usage;
}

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
