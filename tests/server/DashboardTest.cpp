// The dashboard's static files (server/Dashboard.cpp): served with their types and the page
// security headers, public even when the API needs a token, and nothing outside the web folder
// is reachable whatever the path says. The page itself is tested in a browser (tests/browser).
#include <filesystem>

#include "tests/server/ServerTestSupport.h"

namespace nbflip::server::test {
namespace {

namespace fs = std::filesystem;

class DashboardTest : public ::testing::Test {
 protected:
  void SetUp() override {
    web = dir.path() / "web";
    fs::create_directories(web / "js");
    nbflip::testing::writeFile(web / "index.html", "<!doctype html><title>nbflip</title>");
    nbflip::testing::writeFile(web / "js" / "app.js", "export const answer = 42;\n");
    nbflip::testing::writeFile(web / "notes.txt", "not a served type");
    nbflip::testing::writeFile(web / ".hidden.js", "hidden");
    fs::create_directories(dir.path() / "outside");
    nbflip::testing::writeFile(dir.path() / "outside" / "secret.js", "SECRET");
    fs::create_directory_symlink(dir.path() / "outside", web / "link");
  }
  void start(const std::string& token = "") {
    DaemonConfig c = testConfig(dir.path() / "data");
    c.webDir = web;
    c.token = token;
    daemon = std::make_unique<LocalDaemon>(std::move(c));
    api = std::make_unique<Api>(daemon->port);
  }

  TempDir dir;
  fs::path web;
  std::unique_ptr<LocalDaemon> daemon;
  std::unique_ptr<Api> api;
};

/// GET `path`, expecting 200 with this Content-Type.
httplib::Result expectServed(Api& api, const std::string& path, const std::string& type) {
  auto r = api.get(path);
  EXPECT_TRUE(r) << path;
  if (!r) return r;
  EXPECT_EQ(r->status, 200) << path;
  EXPECT_EQ(r->get_header_value("Content-Type"), type) << path;
  return r;
}

void expectPageHeaders(const httplib::Result& r) {
  const std::string csp = r->get_header_value("Content-Security-Policy");
  EXPECT_NE(csp.find("default-src 'self'"), std::string::npos) << csp;
  EXPECT_NE(csp.find("script-src 'self'"), std::string::npos) << csp;
  EXPECT_NE(csp.find("connect-src 'self'"), std::string::npos) << csp;
  EXPECT_NE(csp.find("frame-ancestors 'none'"), std::string::npos) << csp;
  EXPECT_EQ(csp.find("unsafe-inline"), std::string::npos) << csp;
  EXPECT_EQ(r->get_header_value("X-Content-Type-Options"), "nosniff");
  EXPECT_EQ(r->get_header_value("X-Frame-Options"), "DENY");
  EXPECT_EQ(r->get_header_value("Referrer-Policy"), "no-referrer");
}

TEST_F(DashboardTest, ServesTheIndexAndModulesWithTypesAndSecurityHeaders) {
  start();
  auto index = expectServed(*api, "/", "text/html; charset=utf-8");
  ASSERT_TRUE(index);
  EXPECT_EQ(index->body, "<!doctype html><title>nbflip</title>");
  expectPageHeaders(index);

  // ES modules load only with a JavaScript type (and nosniff makes browsers insist).
  auto js = expectServed(*api, "/ui/js/app.js", "text/javascript; charset=utf-8");
  ASSERT_TRUE(js);
  EXPECT_EQ(js->body, "export const answer = 42;\n");
  expectPageHeaders(js);
  const std::string etag = js->get_header_value("ETag");
  ASSERT_FALSE(etag.empty());
  auto again = api->get("/ui/js/app.js", {{"If-None-Match", etag}});
  ASSERT_TRUE(again);
  EXPECT_EQ(again->status, 304);
  EXPECT_TRUE(again->body.empty());
}

TEST_F(DashboardTest, NothingOutsideTheWebFolderIsReachable) {
  start();
  for (const std::string path : {"/ui/../outside/secret.js", "/ui/%2e%2e/outside/secret.js",
                                 "/ui/js/..%2f..%2foutside/secret.js", "/ui/link/secret.js",
                                 "/ui/.hidden.js", "/ui/notes.txt", "/ui/js/", "/ui/js//app.js",
                                 "/ui/%2fetc/passwd", "/ui/js/app.js%00.png", "/ui/no-such.js"}) {
    auto r = api->get(path);
    ASSERT_TRUE(r) << path;
    EXPECT_EQ(r->status, 404) << path << ": " << r->body;
    EXPECT_EQ(r->body.find("SECRET"), std::string::npos) << path;
  }
  auto post = api->post("/ui/js/app.js", "{}");
  ASSERT_TRUE(post);
  EXPECT_EQ(post->status, 405);
}

TEST_F(DashboardTest, ThePageIsPublicWhileTheApiNeedsTheToken) {
  start("s3cret-token");
  expectServed(*api, "/", "text/html; charset=utf-8");
  expectServed(*api, "/ui/js/app.js", "text/javascript; charset=utf-8");
  expectProblem(api->get("/v1/jobs"), 401, "unauthorized");
  Api withToken(daemon->port, "s3cret-token");
  auto jobs = withToken.get("/v1/jobs");
  ASSERT_TRUE(jobs);
  EXPECT_EQ(jobs->status, 200);
}

TEST_F(DashboardTest, AMissingWebFolderSaysWhereItLooked) {
  fs::remove_all(web);
  start();
  auto r = api->get("/");
  expectProblem(r, 404, "dashboard-not-installed");
  EXPECT_NE(body(r).value("detail", "").find(web.string()), std::string::npos) << r->body;
}

TEST_F(DashboardTest, ServesTheShippedMeshesForThe3dView) {
  start();
  auto r = expectServed(*api, "/ui/builtin/bunny.obj", "model/obj");
  ASSERT_TRUE(r);
  EXPECT_NE(r->body.find("\nv "), std::string::npos);
  auto unknown = api->get("/ui/builtin/teapot.obj");
  ASSERT_TRUE(unknown);
  EXPECT_EQ(unknown->status, 404);
}

TEST_F(DashboardTest, TheSceneRouteReturnsTheNormalisedScene) {
  start();
  const std::string id = api->submit(tinyScene(2, 8, "scene_route"));
  auto r = api->get("/v1/jobs/" + id + "/scene");
  ASSERT_TRUE(r);
  EXPECT_EQ(r->status, 200);
  const json scene = body(r);
  EXPECT_EQ(scene.value("name", ""), "scene_route");
  // Defaults filled in: the submitted scene named no solver.
  EXPECT_TRUE(scene.contains("solver")) << r->body;
  expectProblem(api->get("/v1/jobs/0123456789abcdef0123456789abcdef/scene"), 404, "job-not-found");
}

}  // namespace
}  // namespace nbflip::server::test
