// The REST API over real HTTP on an ephemeral loopback port, with the real solver on tiny scenes.
#include <arpa/inet.h>
#include <netinet/in.h>
#include <sys/socket.h>

#include <gtest/gtest.h>

#include <algorithm>
#include <map>
#include <set>

#include "RawClient.h"
#include "ServerTestSupport.h"

namespace nbflip::server::test {
namespace {

/// Sends `request` as written on one connection that stays open and returns what arrives within
/// `timeout` up to the end of the first answer's headers (for requests httplib::Client would
/// not send as they are).
std::string rawExchange(int port, const std::string& request, std::chrono::seconds timeout) {
  const int fd = connectFrom(port, "127.0.0.1", timeout);
  std::string answer;
  if (fd >= 0 && sendText(fd, request)) answer = readHead(fd);
  if (fd >= 0) ::close(fd);
  return answer;
}

/// A closed cube of 12 triangles, as an uploaded OBJ.
const std::string kCubeObj =
    "v -1 -1 -1\nv 1 -1 -1\nv 1 1 -1\nv -1 1 -1\nv -1 -1 1\nv 1 -1 1\nv 1 1 1\nv -1 1 1\n"
    "f 1 3 2\nf 1 4 3\nf 5 6 7\nf 5 7 8\nf 1 2 6\nf 1 6 5\nf 4 7 3\nf 4 8 7\nf 1 5 8\n"
    "f 1 8 4\nf 2 3 7\nf 2 7 6\n";

class ApiTest : public ::testing::Test {
 protected:
  void SetUp() override { start(testConfig(dir.path())); }
  void start(DaemonConfig c) {
    api.reset();
    daemon.reset();
    daemon = std::make_unique<LocalDaemon>(std::move(c));
    api = std::make_unique<Api>(daemon->port);
  }
  void expectStillServing() {
    auto r = api->get("/healthz");
    ASSERT_TRUE(r);
    EXPECT_EQ(r->status, 200);
  }
  std::filesystem::path jobDir(const std::string& id) const { return dir.path() / "jobs" / id; }

  TempDir dir;
  std::unique_ptr<LocalDaemon> daemon;
  std::unique_ptr<Api> api;
};

TEST_F(ApiTest, HealthzAnswersWithoutToken) {
  auto r = api->get("/healthz");
  ASSERT_TRUE(r);
  EXPECT_EQ(r->status, 200);
  EXPECT_EQ(body(r),
            json({{"status", "ok"}, {"store", {{"kind", "sqlite"}, {"reachable", true}}}}));
}

TEST_F(ApiTest, SubmitRunsToSuccessAndServesTheFiles) {
  auto r = api->post("/v1/jobs", tinyScene(3).dump());
  ASSERT_TRUE(r);
  ASSERT_EQ(r->status, 201) << r->body;
  const json created = body(r);
  const std::string id = created["id"];
  EXPECT_EQ(r->get_header_value("Location"), "/v1/jobs/" + id);
  EXPECT_EQ(created["status"], "queued");
  EXPECT_EQ(created["name"], "tiny");
  EXPECT_EQ(created["progress"]["frames"], 3);

  const json done = api->waitFor(id, "succeeded");
  ASSERT_EQ(done["status"], "succeeded") << done.dump();
  EXPECT_EQ(done["progress"]["frame"], 3);
  EXPECT_DOUBLE_EQ(done["progress"]["fraction"].get<double>(), 1.0);
  EXPECT_TRUE(done["started_at"].is_string());
  EXPECT_TRUE(done["finished_at"].is_string());
  EXPECT_TRUE(done["error"].is_null());

  // The event log holds the lifecycle: queued -> running -> succeeded, one event per frame.
  r = api->get("/v1/jobs/" + id + "/events");
  ASSERT_TRUE(r);
  EXPECT_EQ(r->get_header_value("Content-Type"), "text/event-stream");
  std::vector<std::string> statuses;
  std::vector<int> frames;
  for (const SseEvent& e : parseSse(r->body)) {
    if (e.type == "status") statuses.push_back(e.data["status"]);
    if (e.type == "frame") frames.push_back(e.data["frame"]);
  }
  EXPECT_EQ(statuses, (std::vector<std::string>{"queued", "running", "succeeded"}));
  EXPECT_EQ(frames, (std::vector<int>{0, 1, 2, 3}));

  r = api->get("/v1/jobs/" + id + "/frames");
  ASSERT_EQ(r->status, 200);
  const json listing = body(r);
  ASSERT_EQ(listing["count"], 4);
  const json& frame1 = listing["frames"][1];
  EXPECT_EQ(frame1["frame"], 1);
  const std::string url = frame1["files"]["surface.vdb"];
  EXPECT_EQ(url, "/v1/jobs/" + id + "/frames/1/surface.vdb");
  EXPECT_TRUE(frame1["files"].contains("preview.png"));
  EXPECT_TRUE(frame1["files"].contains("surface.obj"));

  const std::string onDisk = readFile(jobDir(id) / "frames" / "surface_0001.vdb");
  ASSERT_GT(onDisk.size(), 20u);
  r = api->get(url);
  ASSERT_EQ(r->status, 200);
  EXPECT_EQ(r->body, onDisk);
  EXPECT_EQ(r->get_header_value("Content-Length"), std::to_string(onDisk.size()));
  const std::string etag = r->get_header_value("ETag");
  EXPECT_FALSE(etag.empty());
  EXPECT_EQ(r->get_header_value("Accept-Ranges"), "bytes");

  r = api->get(url, {{"If-None-Match", etag}});
  EXPECT_EQ(r->status, 304);

  r = api->get(url, {{"Range", "bytes=0-9"}});
  ASSERT_EQ(r->status, 206);
  EXPECT_EQ(r->body, onDisk.substr(0, 10));
  EXPECT_EQ(r->get_header_value("Content-Range"), "bytes 0-9/" + std::to_string(onDisk.size()));

  r = api->get(url, {{"Range", "bytes=-7"}});
  ASSERT_EQ(r->status, 206);
  EXPECT_EQ(r->body, onDisk.substr(onDisk.size() - 7));

  r = api->get(url, {{"Range", "bytes=5-100000000"}});  // clamped to the end
  ASSERT_EQ(r->status, 206);
  EXPECT_EQ(r->body, onDisk.substr(5));

  r = api->get("/v1/jobs/" + id + "/stats");
  ASSERT_EQ(r->status, 200);
  const json stats = body(r);
  ASSERT_EQ(stats.size(), 4u);
  EXPECT_EQ(stats[3]["frame"], 3);
  EXPECT_TRUE(stats[3].contains("pcg_iterations"));

  r = api->get("/metrics");
  ASSERT_EQ(r->status, 200);
  EXPECT_NE(r->body.find("nbflip_jobs{status=\"succeeded\"} 1\n"), std::string::npos) << r->body;
  EXPECT_NE(r->body.find("nbflip_frames_total 4\n"), std::string::npos) << r->body;
  EXPECT_NE(r->body.find("nbflip_http_requests_total{route=\"/v1/jobs/{id}/frames/{n}/{file}\","
                         "method=\"GET\",status=\"206\"} 3"),
            std::string::npos)
      << r->body;
}

TEST_F(ApiTest, BadRangesAre416Problems) {
  const std::string id = api->submit(tinyScene(1));
  ASSERT_EQ(api->waitFor(id, "succeeded")["status"], "succeeded");
  const std::string url = "/v1/jobs/" + id + "/frames/0/surface.vdb";
  const auto size = std::filesystem::file_size(jobDir(id) / "frames" / "surface_0000.vdb");
  const std::vector<std::string> ranges = {"bytes=" + std::to_string(size) + "-", "bytes=0-1,4-5",
                                           "bytes=9-3", "bytes=abc", "lines=1-2"};
  for (const std::string& range : ranges) {
    auto r = api->get(url, {{"Range", range}});
    expectProblem(r, 416);
    // Ranges that parse reach the handler, which names the size; malformed syntax is refused
    // by cpp-httplib before routing (still a problem body, without Content-Range).
    if (range == ranges[0] || range == ranges[1]) {
      EXPECT_EQ(r->get_header_value("Content-Range"), "bytes */" + std::to_string(size)) << range;
    }
  }
  expectStillServing();
}

TEST_F(ApiTest, ListFiltersAndLimits) {
  const std::string first = api->submit(tinyScene(1, 8, "first"));
  ASSERT_EQ(api->waitFor(first, "succeeded")["status"], "succeeded");
  const std::string longJob = api->submit(tinyScene(400, 8, "long"));
  const std::string queued = api->submit(tinyScene(1, 8, "waiting"));
  ASSERT_EQ(api->waitFor(longJob, "running")["status"], "running");

  auto r = api->get("/v1/jobs");
  ASSERT_EQ(r->status, 200);
  json list = body(r);
  ASSERT_EQ(list["count"], 3);
  EXPECT_EQ(list["jobs"][0]["id"], queued);  // newest first
  EXPECT_EQ(list["jobs"][2]["id"], first);

  list = body(api->get("/v1/jobs?status=succeeded"));
  ASSERT_EQ(list["count"], 1);
  EXPECT_EQ(list["jobs"][0]["id"], first);
  list = body(api->get("/v1/jobs?status=queued"));
  ASSERT_EQ(list["count"], 1);
  EXPECT_EQ(list["jobs"][0]["id"], queued);
  list = body(api->get("/v1/jobs?limit=2"));
  EXPECT_EQ(list["count"], 2);

  expectProblem(api->get("/v1/jobs?status=done"), 400, "invalid-parameter");
  expectProblem(api->get("/v1/jobs?limit=0"), 400, "invalid-parameter");
  expectProblem(api->get("/v1/jobs?limit=ten"), 400, "invalid-parameter");
  api->post("/v1/jobs/" + longJob + "/cancel", "");
  api->post("/v1/jobs/" + queued + "/cancel", "");
}

TEST_F(ApiTest, CancelStopsARunningJobAndKeepsItsFrames) {
  const std::string id = api->submit(tinyScene(400));
  const std::string waiting = api->submit(tinyScene(1));
  ASSERT_GE(api->waitForFrames(id, 2), 2);

  // A queued job is cancelled at once.
  auto r = api->post("/v1/jobs/" + waiting + "/cancel", "");
  ASSERT_EQ(r->status, 202) << r->body;
  EXPECT_EQ(body(r)["status"], "cancelled");

  const auto asked = std::chrono::steady_clock::now();
  r = api->post("/v1/jobs/" + id + "/cancel", "");
  ASSERT_EQ(r->status, 202) << r->body;
  EXPECT_TRUE(body(r)["cancel_requested"].get<bool>());
  const json j = api->waitFor(id, "cancelled", 20s);
  EXPECT_EQ(j["status"], "cancelled");
  // Within one substep; a substep at 8^3 cells takes milliseconds.
  EXPECT_LT(std::chrono::steady_clock::now() - asked, 5s);
  EXPECT_LT(j["progress"]["frame"].get<int>(), 400);

  const json frames = body(api->get("/v1/jobs/" + id + "/frames"));
  ASSERT_GE(frames["count"].get<int>(), 2);
  r = api->get(frames["frames"][1]["files"]["surface.vdb"].get<std::string>());
  EXPECT_EQ(r->status, 200);
  expectProblem(api->post("/v1/jobs/" + id + "/cancel", ""), 409, "job-finished");
  // The worker is free again: the next job runs.
  const std::string next = api->submit(tinyScene(1));
  EXPECT_EQ(api->waitFor(next, "succeeded")["status"], "succeeded");
}

// `curl -X POST .../cancel` sends neither a body nor Content-Length: that is an empty body
// (RFC 9112 6.3), not a body that lasts until the connection closes (issue 13, problem 8).
TEST_F(ApiTest, CancelWithoutContentLengthIsAccepted) {
  const std::string id = api->submit(tinyScene(400));
  ASSERT_GE(api->waitForFrames(id, 1), 1);
  const auto asked = std::chrono::steady_clock::now();
  const std::string answer = rawExchange(
      daemon->port, "POST /v1/jobs/" + id + "/cancel HTTP/1.1\r\nHost: 127.0.0.1\r\n\r\n", 20s);
  EXPECT_EQ(answer.rfind("HTTP/1.1 202", 0), 0u) << answer;
  EXPECT_LT(std::chrono::steady_clock::now() - asked, 5s);
  EXPECT_EQ(api->waitFor(id, "cancelled", 20s)["status"], "cancelled");
}

// A job's error names its files relative to the job, never where the server keeps its data.
TEST_F(ApiTest, JobErrorsCarryNoServerPaths) {
  const std::string busy = api->submit(tinyScene(400));
  ASSERT_GE(api->waitForFrames(busy, 1), 1);
  // Queued behind it (one worker): a corrupt checkpoint makes it fail when it resumes.
  const std::string broken = api->submit(tinyScene(2, 8, "broken"));
  std::filesystem::create_directories(jobDir(broken));
  { std::ofstream(jobDir(broken) / "checkpoint.h5") << "not an HDF5 file"; }
  ASSERT_EQ(api->post("/v1/jobs/" + busy + "/cancel", "")->status, 202);
  const json failed = api->waitFor(broken, "failed", 30s);
  ASSERT_EQ(failed["status"], "failed") << failed.dump();
  const std::string error = failed["error"];
  EXPECT_NE(error.find("checkpoint.h5"), std::string::npos) << error;
  EXPECT_EQ(error.find(dir.path().string()), std::string::npos) << error;
  EXPECT_EQ(error.find("/jobs/"), std::string::npos) << error;
}

TEST_F(ApiTest, DeleteRemovesFinishedAndRunningJobs) {
  const std::string done = api->submit(tinyScene(1));
  ASSERT_EQ(api->waitFor(done, "succeeded")["status"], "succeeded");
  ASSERT_TRUE(std::filesystem::exists(jobDir(done)));
  auto r = api->del("/v1/jobs/" + done);
  EXPECT_EQ(r->status, 204);
  expectProblem(api->get("/v1/jobs/" + done), 404, "job-not-found");
  EXPECT_FALSE(std::filesystem::exists(jobDir(done)));
  expectProblem(api->del("/v1/jobs/" + done), 404);

  const std::string running = api->submit(tinyScene(400));
  ASSERT_GE(api->waitForFrames(running, 1), 1);
  r = api->del("/v1/jobs/" + running);
  EXPECT_EQ(r->status, 202);
  // An object like every other answer (issue 13, problem 8; it was [["id",..],["deleted"],..]).
  EXPECT_EQ(body(r), json({{"id", running}, {"deleted", true}, {"pending", true}})) << r->body;
  expectProblem(api->get("/v1/jobs/" + running), 404);
  const auto deadline = std::chrono::steady_clock::now() + 10s;
  while (std::filesystem::exists(jobDir(running)) && std::chrono::steady_clock::now() < deadline)
    std::this_thread::sleep_for(20ms);
  EXPECT_FALSE(std::filesystem::exists(jobDir(running)));
  EXPECT_EQ(body(api->get("/v1/jobs"))["count"], 0);
}

TEST_F(ApiTest, UnknownThingsAre404Problems) {
  const std::string unknown(32, 'a');
  expectProblem(api->get("/v1/jobs/" + unknown), 404, "job-not-found");
  expectProblem(api->get("/v1/jobs/not-an-id"), 404, "job-not-found");
  expectProblem(api->get("/v1/jobs/" + unknown + "/events"), 404);
  expectProblem(api->get("/v1/jobs/" + unknown + "/stats"), 404);
  expectProblem(api->post("/v1/jobs/" + unknown + "/cancel", ""), 404);
  expectProblem(api->get("/v1/nothing"), 404, "not-found");
  auto r = api->del("/v1/jobs");
  expectProblem(r, 405);
  EXPECT_EQ(r->get_header_value("Allow"), "POST, GET");

  const std::string id = api->submit(tinyScene(1));
  ASSERT_EQ(api->waitFor(id, "succeeded")["status"], "succeeded");
  expectProblem(api->get("/v1/jobs/" + id + "/frames/7/surface.vdb"), 404, "frame-not-found");
  expectProblem(api->get("/v1/jobs/" + id + "/frames/x/surface.vdb"), 404, "frame-not-found");
  expectProblem(api->get("/v1/jobs/" + id + "/frames/0/velocity.vdb"), 404, "file-not-found");
  expectProblem(api->get("/v1/jobs/" + id + "/frames/0/scene.json"), 404, "file-not-found");
  expectProblem(api->get("/v1/jobs/" + id + "/frames/0/checkpoint.h5"), 404, "file-not-found");
}

TEST_F(ApiTest, PathTraversalNeverLeavesTheWhitelist) {
  const std::string id = api->submit(tinyScene(1));
  ASSERT_EQ(api->waitFor(id, "succeeded")["status"], "succeeded");
  const std::string base = "/v1/jobs/" + id + "/frames/0/";
  const std::vector<std::string> attempts = {base + "..%2F..%2F..%2Fnbflipd.sqlite",
                                             base + "%2e%2e%2fscene.json",
                                             base + "..",
                                             base + "surface.vdb%00.txt",
                                             "/v1/jobs/..%2F..%2Fetc/frames/0/surface.vdb",
                                             "/v1/jobs/" + id + "/frames/0/../../scene.json"};
  for (const std::string& evil : attempts) {
    auto r = api->get(evil);
    ASSERT_TRUE(r) << evil;
    EXPECT_EQ(r->status, 404) << evil << " " << r->body;
    EXPECT_EQ(r->get_header_value("Content-Type"), "application/problem+json") << evil;
    EXPECT_EQ(r->body.find("\"queued\""), std::string::npos);
  }
  expectStillServing();
}

TEST_F(ApiTest, IdempotencyKeyReturnsTheSameJob) {
  const std::string scene = tinyScene(1).dump();
  auto a = api->post("/v1/jobs", scene, "application/json", {{"Idempotency-Key", "k-1"}});
  ASSERT_EQ(a->status, 201);
  auto b = api->post("/v1/jobs", scene, "application/json", {{"Idempotency-Key", "k-1"}});
  ASSERT_EQ(b->status, 200) << b->body;
  EXPECT_EQ(a->get_header_value("Location"), b->get_header_value("Location"));
  EXPECT_EQ(body(a)["id"], body(b)["id"]);
  auto c =
      api->post("/v1/jobs", tinyScene(2).dump(), "application/json", {{"Idempotency-Key", "k-1"}});
  expectProblem(c, 422, "idempotency-key-reused");
  auto d = api->post("/v1/jobs", scene, "application/json", {{"Idempotency-Key", "k-2"}});
  EXPECT_EQ(d->status, 201);
  EXPECT_NE(body(d)["id"], body(a)["id"]);
  EXPECT_EQ(body(api->get("/v1/jobs"))["count"], 2);
}

TEST_F(ApiTest, TokenIsRequiredWhenConfigured) {
  DaemonConfig c = testConfig(dir.path());
  c.token = "s3cret";
  start(c);
  auto r = api->get("/v1/jobs");
  expectProblem(r, 401, "unauthorized");
  EXPECT_EQ(r->get_header_value("WWW-Authenticate"), "Bearer");
  expectProblem(api->get("/metrics"), 401);
  expectProblem(api->get("/v1/jobs/" + std::string(32, 'a')), 401);  // before any lookup
  expectProblem(api->post("/v1/jobs", tinyScene(1).dump()), 401);
  expectProblem(api->get("/v1/jobs", {{"Authorization", "Bearer wrong"}}), 401);
  expectProblem(api->get("/v1/jobs", {{"Authorization", "Bearer s3cret2"}}), 401);
  EXPECT_EQ(api->get("/v1/jobs", {{"Authorization", "Bearer s3cret"}})->status, 200);
  EXPECT_EQ(api->get("/healthz")->status, 200);
  Api authed(daemon->port, "s3cret");
  EXPECT_EQ(authed.post("/v1/jobs", tinyScene(1).dump())->status, 201);
}

TEST_F(ApiTest, EveryBadRequestGetsAProblemAndTheDaemonKeepsServing) {
  DaemonConfig c = testConfig(dir.path());
  c.maxBodyBytes = 8192;
  start(c);

  expectProblem(api->post("/v1/jobs", "{\"name\": \"x\", "), 400, "malformed-json");
  expectStillServing();
  expectProblem(api->post("/v1/jobs", tinyScene(1).dump(), "text/plain"), 415,
                "unsupported-media-type");
  expectProblem(api->post("/v1/jobs", ""), 400);
  expectProblem(api->post("/v1/jobs", std::string(20000, ' ')), 413, "body-too-large");
  expectStillServing();
  {
    // The daemon answers 411 before reading the chunked body and closes the connection; when the
    // client is still writing then, the close can reset the connection before the answer is
    // read. Either way the daemon must keep serving, and when the answer arrives it is a 411.
    int answered = 0;
    for (int attempt = 0; attempt < 5; ++attempt) {
      const auto chunked = api->postChunked("/v1/jobs", tinyScene(1).dump());
      if (!chunked) continue;
      expectProblem(chunked, 411, "length-required");
      ++answered;
    }
    EXPECT_GT(answered, 0);
  }
  expectStillServing();

  json bad = tinyScene(1);
  bad["domain"]["resolution"] = -3;
  bad["colour"] = "blue";
  auto r = api->post("/v1/jobs", bad.dump());
  expectProblem(r, 422, "invalid-scene");
  std::vector<std::string> pointers;
  const json problem = body(r);
  for (const auto& e : problem["errors"])
    pointers.push_back(e["pointer"]);
  EXPECT_GE(pointers.size(), 2u) << r->body;
  EXPECT_NE(std::find(pointers.begin(), pointers.end(), "/domain/resolution"), pointers.end());
  EXPECT_NE(std::find(pointers.begin(), pointers.end(), "/colour"), pointers.end());

  json absurd = tinyScene(1);
  absurd["domain"]["resolution"] = 100000;
  r = api->post("/v1/jobs", absurd.dump());
  expectProblem(r, 422, "invalid-scene");
  EXPECT_EQ(body(r)["errors"][0]["pointer"], "/domain/resolution");

  json tooLong = tinyScene(1);
  tooLong["time"]["duration"] = 1e6;
  r = api->post("/v1/jobs", tooLong.dump());
  expectProblem(r, 422, "invalid-scene");
  EXPECT_EQ(body(r)["errors"][0]["pointer"].get<std::string>().rfind("/time", 0), 0u);

  json withMesh = tinyScene(1);
  withMesh["obstacles"] = {{{"shape", "mesh"}, {"mesh", "rock.obj"}}};
  r = api->post("/v1/jobs", withMesh.dump());
  expectProblem(r, 422, "invalid-scene");
  EXPECT_EQ(body(r)["errors"][0]["pointer"], "/obstacles/0/mesh");
  EXPECT_NE(body(r)["errors"][0]["reason"].get<std::string>().find("rock.obj"), std::string::npos);

  expectProblem(api->post("/v1/jobs", tinyScene(1).dump(), "application/json",
                          {{"Idempotency-Key", std::string(300, 'k')}}),
                400, "invalid-idempotency-key");
  expectProblem(api->get("/v1/jobs/" + std::string(32, 'b') + "/events", {{"Last-Event-ID", "-4"}}),
                404);
  EXPECT_EQ(body(api->get("/v1/jobs"))["count"], 0);
  expectStillServing();
}

// The API reads a scene as `nbflip validate` does (issue 13, problem 6): a repeated key and a
// number beyond the double range are scene problems at their pointers, never accepted or a 500.
TEST_F(ApiTest, SubmissionsAreReadLikeValidate) {
  std::string text = tinyScene(1).dump();
  const std::string resolution = "\"resolution\":8";
  ASSERT_NE(text.find(resolution), std::string::npos) << text;
  std::string twice = text;
  twice.replace(twice.find(resolution), resolution.size(),
                "\"resolution\":100000,\"resolution\":8");
  auto r = api->post("/v1/jobs", twice);
  expectProblem(r, 422, "invalid-scene");
  ASSERT_EQ(body(r)["errors"].size(), 1u) << r->body;
  EXPECT_EQ(body(r)["errors"][0]["pointer"], "/domain/resolution");
  EXPECT_NE(body(r)["errors"][0]["reason"].get<std::string>().find("appears twice"),
            std::string::npos)
      << r->body;

  const std::string duration = "\"duration\":0.1";
  ASSERT_NE(text.find(duration), std::string::npos) << text;
  std::string huge = text;
  huge.replace(huge.find(duration), duration.size(), "\"duration\":1e400");
  r = api->post("/v1/jobs", huge);
  expectProblem(r, 422, "invalid-scene");
  ASSERT_EQ(body(r)["errors"].size(), 1u) << r->body;
  EXPECT_EQ(body(r)["errors"][0]["pointer"], "/time/duration");
  const std::string reason = body(r)["errors"][0]["reason"];
  EXPECT_EQ(reason.rfind("must be a finite number", 0), 0u) << reason;
  EXPECT_EQ(reason.find("json.exception"), std::string::npos) << reason;

  expectProblem(api->post("/v1/jobs", std::string(100000, '[')), 400, "malformed-json");
  EXPECT_EQ(body(api->get("/v1/jobs"))["count"], 0);
  expectStillServing();
}

// The 422 answer does not grow with the request (issue 13, problem 3): the first 100 problems,
// in document order, and how many there were.
TEST_F(ApiTest, InvalidSceneAnswerListsTheFirstHundredProblems) {
  json scene = tinyScene(1);
  for (int i = 0; i < 300; ++i)
    scene["unknown_" + std::to_string(1000 + i)] = i;
  auto r = api->post("/v1/jobs", scene.dump());
  expectProblem(r, 422, "invalid-scene");
  const json problem = body(r);
  ASSERT_EQ(problem["errors"].size(), 100u);
  EXPECT_EQ(problem["error_count"], 300);
  EXPECT_EQ(problem["errors"][0]["pointer"], "/unknown_1000");
  EXPECT_EQ(problem["errors"][99]["pointer"], "/unknown_1099");
  EXPECT_NE(problem["detail"].get<std::string>().find("300 problem"), std::string::npos);

  json one = tinyScene(1);
  one["colour"] = "blue";
  r = api->post("/v1/jobs", one.dump());
  ASSERT_EQ(body(r)["errors"].size(), 1u) << r->body;
  EXPECT_EQ(body(r)["error_count"], 1);
}

TEST_F(ApiTest, MultipartUploadsAreCheckedAndStoredUnderSafeNames) {
  const std::string cube = kCubeObj;
  json scene = tinyScene(1);
  scene["obstacles"] = {{{"shape", "mesh"},
                         {"mesh", "../../evil/cube.obj"},
                         {"transform", {{"translate", {0.75, 0.2, 0.5}}, {"scale", 0.1}}}}};
  auto r =
      api->postMultipart("/v1/jobs", {{"scene", scene.dump(), "scene.json", "application/json"},
                                      {"../../evil/cube.obj", cube, "cube.obj", "model/obj"}});
  ASSERT_EQ(r->status, 201) << r->body;
  const std::string id = body(r)["id"];
  EXPECT_EQ(readFile(jobDir(id) / "meshes" / "mesh0.obj"), cube);
  EXPECT_FALSE(std::filesystem::exists(dir.path() / "evil"));

  // Missing scene part, unreferenced part, bad mesh format, and a missing mesh.
  r = api->postMultipart("/v1/jobs", {{"mesh", cube, "cube.obj", ""}});
  expectProblem(r, 400, "missing-scene-part");
  r = api->postMultipart("/v1/jobs",
                         {{"scene", tinyScene(1).dump(), "", ""}, {"extra", cube, "cube.obj", ""}});
  expectProblem(r, 422, "invalid-scene");
  EXPECT_NE(body(r)["errors"][0]["reason"].get<std::string>().find("not referenced"),
            std::string::npos);
  r = api->postMultipart(
      "/v1/jobs", {{"scene", scene.dump(), "", ""}, {"../../evil/cube.obj", cube, "cube.fbx", ""}});
  expectProblem(r, 422, "invalid-scene");
  EXPECT_EQ(body(r)["errors"][0]["pointer"], "/obstacles/0/mesh");

  DaemonConfig c = testConfig(dir.path());
  c.maxMeshTriangles = 5;
  start(c);
  r = api->postMultipart(
      "/v1/jobs", {{"scene", scene.dump(), "", ""}, {"../../evil/cube.obj", cube, "cube.obj", ""}});
  expectProblem(r, 422, "invalid-scene");
  EXPECT_NE(
      body(r)["errors"][0]["reason"].get<std::string>().find("triangles, more than the limit 5"),
      std::string::npos);
}

TEST_F(ApiTest, UploadedMeshesAreServedBackByTheirSceneNamesOnly) {
  DaemonConfig c = testConfig(dir.path());
  c.token = "s3cret";
  start(c);
  Api authed(daemon->port, "s3cret");
  const std::string cube = kCubeObj;
  json scene = tinyScene(1);
  scene["obstacles"] = {{{"shape", "mesh"},
                         {"mesh", "parts/block.obj"},
                         {"transform", {{"translate", {0.7, 0.1, 0.4}}, {"scale", 0.1}}}}};
  auto r = authed.postMultipart("/v1/jobs", {{"scene", scene.dump(), "scene.json", ""},
                                             {"parts/block.obj", cube, "block.obj", ""}});
  ASSERT_EQ(r->status, 201) << r->body;
  const std::string base = "/v1/jobs/" + body(r)["id"].get<std::string>() + "/inputs/";

  // By the scene's name, percent-encoded or not; the bytes as uploaded, with their length.
  for (const char* name : {"parts%2Fblock.obj", "parts/block.obj"}) {
    r = authed.get(base + name);
    ASSERT_TRUE(r);
    ASSERT_EQ(r->status, 200) << name << " " << r->body;
    EXPECT_EQ(r->body, cube);
    EXPECT_EQ(r->get_header_value("Content-Type"), "model/obj");
    EXPECT_EQ(r->get_header_value("Content-Length"), std::to_string(cube.size()));
  }
  r = authed.get(base + "parts%2Fblock.obj", {{"Range", "bytes=0-6"}});
  EXPECT_EQ(r->status, 206);
  EXPECT_EQ(r->body, "v -1 -1");

  // The token is needed, as for every /v1 route.
  expectProblem(api->get(base + "parts%2Fblock.obj"), 401, "unauthorized");
  // Only names the scene uploaded: not the stored file's own name, not another job's file,
  // nothing reached by walking out of the meshes folder.
  for (const char* name : {"block.obj", "mesh0.obj", "unknown.stl", "..%2Fscene.json",
                           "..%2F..%2Fnbflipd.sqlite", "..%2Fmeshes%2Fmesh0.obj", "%2e%2e",
                           "parts%2F..%2F..%2Fscene.json", "parts/block.obj%00"}) {
    r = authed.get(base + name);
    ASSERT_TRUE(r) << name;
    expectProblem(r, 404, "input-not-found");
    EXPECT_EQ(r->body.find("v -1 -1"), std::string::npos) << name;
  }
  // A job without uploads has no inputs; an unknown job is not found.
  const std::string plain = authed.submit(tinyScene(1));
  expectProblem(authed.get("/v1/jobs/" + plain + "/inputs/parts%2Fblock.obj"), 404,
                "input-not-found");
  expectProblem(authed.get("/v1/jobs/" + std::string(32, 'a') + "/inputs/parts%2Fblock.obj"), 404,
                "job-not-found");
  // A '..' that the path itself walks (not encoded) never reaches the handler's files either.
  expectProblem(authed.get(base + "../scene"), 404);
}

TEST_F(ApiTest, LateEventStreamReplaysFromLastEventIdAndSeesEachFrameOnce) {
  const std::string id = api->submit(tinyScene(6));
  // First connection: read until the first frame event, then hang up.
  std::string firstText;
  long long lastId = 0;
  httplib::Client client("127.0.0.1", daemon->port);
  client.set_read_timeout(30, 0);
  client.Get(("/v1/jobs/" + id + "/events").c_str(), [&](const char* data, size_t n) {
    firstText.append(data, n);
    const auto events = parseSse(firstText);
    for (const SseEvent& e : events) {
      if (e.type == "frame") {
        lastId = events.back().id;
        return false;
      }
    }
    return true;
  });
  ASSERT_GT(lastId, 0) << firstText;
  std::vector<SseEvent> seen;
  for (const SseEvent& e : parseSse(firstText))
    if (e.id <= lastId) seen.push_back(e);

  // Join again late, after the job has moved on.
  ASSERT_EQ(api->waitFor(id, "succeeded")["status"], "succeeded");
  auto r = api->get("/v1/jobs/" + id + "/events", {{"Last-Event-ID", std::to_string(lastId)}});
  ASSERT_EQ(r->status, 200);
  const auto replay = parseSse(r->body);
  ASSERT_FALSE(replay.empty());
  EXPECT_EQ(replay.front().id, lastId + 1);
  seen.insert(seen.end(), replay.begin(), replay.end());

  std::map<int, int> frameCount;
  std::set<long long> ids;
  for (const SseEvent& e : seen) {
    EXPECT_TRUE(ids.insert(e.id).second) << "event id " << e.id << " twice";
    if (e.type == "frame") ++frameCount[e.data["frame"].get<int>()];
  }
  ASSERT_EQ(frameCount.size(), 7u);
  for (const auto& [frame, n] : frameCount)
    EXPECT_EQ(n, 1) << "frame " << frame;
  EXPECT_EQ(seen.back().type, "status");
  EXPECT_EQ(seen.back().data["status"], "succeeded");

  // The query-parameter form for clients that cannot set headers.
  r = api->get("/v1/jobs/" + id + "/events?last_event_id=" + std::to_string(replay.back().id));
  ASSERT_EQ(r->status, 200);
  EXPECT_TRUE(parseSse(r->body).empty());
  expectProblem(api->get("/v1/jobs/" + id + "/events", {{"Last-Event-ID", "x"}}), 400);
}

}  // namespace
}  // namespace nbflip::server::test
