// What nbflipd does with scenes and meshes that would hurt the solver or the daemon (issue 13,
// problems 1 and 2): out-of-range numbers and lying mesh headers are 422 at once, with the field
// named, and a refused upload leaves the daemon's memory where it was.
#include <gtest/gtest.h>

#include <fstream>
#include <string>

#include "ServerTestSupport.h"

namespace nbflip::server::test {
namespace {

/// 226 bytes: a binary PLY header claiming 300 million vertices, and 41 bytes of body.
std::string lyingPly() {
  std::string ply =
      "ply\nformat binary_little_endian 1.0\ncomment crafted\nelement vertex 300000000\nproperty "
      "float x\nproperty float y\nproperty float z\nelement face 1\nproperty list uchar int "
      "vertex_indices\nend_header\n";
  ply.resize(226, '\0');
  return ply;
}

json sceneWithMesh() {
  json scene = tinyScene(1);
  scene["obstacles"] = {{{"shape", "mesh"},
                         {"mesh", "lie"},
                         {"transform", {{"translate", {0.75, 0.2, 0.5}}, {"scale", 0.1}}}}};
  return scene;
}

/// The daemon's resident memory (kB), from /proc/PID/status.
long residentKb(pid_t pid) {
  std::ifstream in("/proc/" + std::to_string(pid) + "/status");
  std::string line;
  while (std::getline(in, line)) {
    if (line.rfind("VmRSS:", 0) == 0) return std::stol(line.substr(6));
  }
  return -1;
}

double secondsSince(std::chrono::steady_clock::time_point start) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
}

TEST(SceneInput, NumbersBeyondTheBoundsAre422NamingTheField) {
  TempDir dir;
  LocalDaemon d(testConfig(dir.path()));
  Api api(d.port);
  for (const double speed : {4e38, 1e100}) {
    json scene = tinyScene(1);
    scene["fluids"][0]["velocity"] = {speed, 0, 0};
    const auto r = api.post("/v1/jobs", scene.dump());
    expectProblem(r, 422, "invalid-scene");
    ASSERT_EQ(body(r)["errors"].size(), 1u) << r->body;
    EXPECT_EQ(body(r)["errors"][0]["pointer"], "/fluids/0/velocity/0");
    EXPECT_NE(body(r)["errors"][0]["reason"].get<std::string>().find("between -1000 and 1000"),
              std::string::npos)
        << r->body;
  }
  json gravity = tinyScene(1);
  gravity["gravity"] = {0, -1e308, 0};
  const auto r = api.post("/v1/jobs", gravity.dump());
  expectProblem(r, 422, "invalid-scene");
  EXPECT_EQ(body(r)["errors"][0]["pointer"], "/gravity/1");
  EXPECT_EQ(body(api.get("/v1/jobs"))["count"], 0);
}

TEST(SceneInput, LyingMeshHeadersAre422AtOnce) {
  TempDir dir;
  LocalDaemon d(testConfig(dir.path()));
  Api api(d.port);
  std::string stl(84, '\0');
  for (int b = 80; b < 84; ++b)
    stl[b] = '\xff';
  const std::string asciiPly =
      "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty "
      "float z\nelement face 10000000\nproperty list uchar int vertex_indices\nend_header\n0 0 "
      "0\n1 0 0\n0 1 0\n3 0 1 2\n";
  const std::pair<std::string, std::string> meshes[] = {
      {"lie.ply", lyingPly()}, {"faces.ply", asciiPly}, {"count.stl", stl}};
  for (const auto& [file, bytes] : meshes) {
    SCOPED_TRACE(file);
    const auto start = std::chrono::steady_clock::now();
    const auto r = api.postMultipart(
        "/v1/jobs", {{"scene", sceneWithMesh().dump(), "", ""}, {"lie", bytes, file, ""}});
    EXPECT_LT(secondsSince(start), 1.0);
    expectProblem(r, 422, "invalid-scene");
    EXPECT_EQ(body(r)["errors"][0]["pointer"], "/obstacles/0/mesh");
    const std::string reason = body(r)["errors"][0]["reason"];
    EXPECT_NE(reason.find("part 'lie': cannot be read as"), std::string::npos) << reason;
  }
}

// The measurement: each upload of the 226-byte PLY cost the daemon 3.5 GB for good.
TEST(SceneInput, RefusedUploadsLeaveTheDaemonsMemoryAsItWas) {
  TempDir dir;
  ChildDaemon d(dir.path() / "data", dir.path() / "nbflipd.log");
  Api api(d.port());
  ASSERT_EQ(api.get("/healthz")->status, 200);  // every lazily built structure in place
  const long before = residentKb(d.pid());
  ASSERT_GT(before, 0);
  for (int i = 0; i < 5; ++i) {
    const auto start = std::chrono::steady_clock::now();
    const auto r = api.postMultipart("/v1/jobs", {{"scene", sceneWithMesh().dump(), "", ""},
                                                  {"lie", lyingPly(), "lie.ply", ""}});
    EXPECT_LT(secondsSince(start), 1.0) << "upload " << i;
    expectProblem(r, 422, "invalid-scene");
  }
  const long after = residentKb(d.pid());
  std::cout << "nbflipd VmRSS before " << before << " kB, after 5 refused uploads " << after
            << " kB\n";
  EXPECT_LT(after - before, 50 * 1024) << "before " << before << " kB, after " << after << " kB";
  EXPECT_EQ(body(api.get("/v1/jobs"))["count"], 0);
}

}  // namespace
}  // namespace nbflip::server::test
