// Many daemons, one queue: three nbflipd processes on one PostgreSQL database (a real server,
// started by the test) and one data dir. Every job runs exactly once, on some node; a node
// killed with SIGKILL loses its job to another, which resumes it from the checkpoint; any node
// streams and cancels a job running on another. Skipped only where PostgreSQL is not installed.
#include <gtest/gtest.h>

#include <map>
#include <set>

#include "tests/server/JobStoreTestSupport.h"
#include "tests/server/ServerTestSupport.h"

namespace nbflip::server::test {
namespace {

/// The takeover test's lease: short, so the test is quick, but renewed every third of it, so a
/// renewal must come more than 1.3 s late (a loaded machine) before a live node loses its job.
constexpr double kLeaseSeconds = 2.0;

class Farm : public ::testing::Test {
 protected:
  static void TearDownTestSuite() { SharedPgCluster::stop(); }

  void SetUp() override {
    std::string why;
    auto* cluster = SharedPgCluster::get(why);
    if (!cluster) GTEST_SKIP() << "skipped: " << why;
    url_ = cluster->freshSchema();
  }
  /// Starts node `name` on the shared database and data dir. Only the takeover test needs a
  /// short lease; the others keep the default, which no late renewal on a loaded machine lapses.
  ChildDaemon& start(const std::string& name, double leaseSeconds = 10.0) {
    nodes_[name] = std::make_unique<ChildDaemon>(
        data(), dir.path() / (name + ".log"), "127.0.0.1:0", true, 1,
        std::vector<std::string>{"--store", url_, "--node-name", name, "--lease-seconds",
                                 std::to_string(leaseSeconds), "--keep-alive-seconds", "1"});
    return *nodes_[name];
  }
  Api api(const std::string& name) { return Api(nodes_.at(name)->port()); }
  /// Of the two nodes a and b, the one that does not run job `id`.
  std::string otherThanRunning(const std::string& id) {
    return api("a").job(id)["node"] == "a" ? "b" : "a";
  }
  std::filesystem::path data() const { return dir.path() / "data"; }

  /// The job's events, as any node replays them (the stream ends at a terminal status).
  std::vector<SseEvent> events(const std::string& node, const std::string& id) {
    return parseSse(api(node).get("/v1/jobs/" + id + "/events")->body);
  }

  TempDir dir;
  std::string url_;
  std::map<std::string, std::unique_ptr<ChildDaemon>> nodes_;
};

TEST_F(Farm, ThreeNodesRunSixtyJobsEachExactlyOnceSpreadOverTheNodes) {
  const std::vector<std::string> names = {"n0", "n1", "n2"};
  for (const auto& n : names)
    start(n);
  std::vector<std::string> ids;
  for (int i = 0; i < 60; ++i) {
    // Submitted round robin: each node's POST wakes its own idle worker.
    ids.push_back(api(names[i % 3]).submit(tinyScene(1, 8, "farm" + std::to_string(i))));
    ASSERT_FALSE(ids.back().empty());
  }
  std::map<std::string, int> perNode;
  for (std::size_t i = 0; i < ids.size(); ++i) {
    // Any node answers for any job.
    Api reader = api(names[(i + 1) % 3]);
    const json job = reader.waitFor(ids[i], "succeeded", 120s);
    ASSERT_EQ(job["status"], "succeeded") << job.dump();
    EXPECT_EQ(job["attempts"], 1) << ids[i];
    ++perNode[job["node"].get<std::string>()];
    int running = 0;
    for (const SseEvent& e : events(names[i % 3], ids[i]))
      if (e.type == "status" && e.data["status"] == "running") ++running;
    EXPECT_EQ(running, 1) << ids[i] << " started more than once";
    EXPECT_EQ(body(reader.get("/v1/jobs/" + ids[i] + "/frames"))["count"], 2);
  }
  EXPECT_EQ(perNode.size(), 3u) << "the jobs did not spread over the nodes";
  int total = 0;
  for (const auto& [node, n] : perNode)
    total += n;
  EXPECT_EQ(total, 60);
  const std::string metrics = api("n0").get("/metrics")->body;
  EXPECT_NE(metrics.find("nbflip_jobs{status=\"succeeded\"} 60\n"), std::string::npos) << metrics;
  const json health = body(api("n1").get("/healthz"));
  EXPECT_EQ(health["store"]["kind"], "postgresql");
  EXPECT_EQ(health["store"]["reachable"], true);
}

TEST_F(Farm, AKilledNodesJobIsTakenOverAndResumesFromItsCheckpoint) {
  constexpr int kFrames = 16;
  ChildDaemon& a = start("a", kLeaseSeconds);
  const std::string id = api("a").submit(tinyScene(kFrames));
  ASSERT_FALSE(id.empty());
  ASSERT_EQ(api("a").waitFor(id, "running")["node"], "a");
  // The other nodes are up before the kill, so the time to takeover is the lease's, not their
  // start-up's (slow on a loaded machine).
  start("b", kLeaseSeconds);
  start("c", kLeaseSeconds);
  ASSERT_GE(api("a").waitForFrames(id, 4), 4);
  a.signal(SIGKILL);
  EXPECT_EQ(a.wait(), 128 + SIGKILL);
  const auto killed = std::chrono::steady_clock::now();
  const auto before = frameFiles(data() / "jobs" / id / "frames");
  int lastBefore = -1;
  for (const auto& [name, bytes] : before)
    lastBefore = std::max(lastBefore, frameOf(name));
  ASSERT_GE(lastBefore, 3);
  ASSERT_LT(lastBefore, kFrames) << "the job finished before the kill; the test proves nothing";

  Api b = api("b");
  // Taken over once the dead node's lease has expired, by b or c.
  json job;
  while (std::chrono::steady_clock::now() - killed < 30s) {
    job = b.job(id);
    if (job.value("node", json()).is_string() && job["node"] != "a") break;
    std::this_thread::sleep_for(20ms);
  }
  const double takeoverSeconds =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - killed).count();
  ASSERT_NE(job["node"], "a") << job.dump();
  // Not before the lease (last renewed at most a third of it before the kill) has run out;
  // soon after it (an idle worker looks for work every second), with room for a loaded machine.
  EXPECT_GE(takeoverSeconds, kLeaseSeconds * 0.5);
  EXPECT_LT(takeoverSeconds, kLeaseSeconds + 8.0);
  std::printf("death to takeover: %.2f s (lease %.1f s)\n", takeoverSeconds, kLeaseSeconds);

  job = b.waitFor(id, "succeeded", 120s);
  ASSERT_EQ(job["status"], "succeeded") << job.dump();
  EXPECT_EQ(job["attempts"], 2);
  EXPECT_EQ(body(b.get("/v1/jobs/" + id + "/frames"))["count"], kFrames + 1);
  // Frames finished before the kill are byte for byte what they were; only the frame being
  // written at the kill may be recomputed.
  const auto after = frameFiles(data() / "jobs" / id / "frames");
  int compared = 0;
  for (const auto& [name, bytes] : before) {
    if (frameOf(name) == lastBefore) continue;
    ASSERT_TRUE(after.count(name)) << name;
    EXPECT_TRUE(after.at(name) == bytes) << name << " changed";
    ++compared;
  }
  EXPECT_GE(compared, 4);
  std::vector<std::string> statuses;
  std::map<int, int> frameEvents;
  for (const SseEvent& e : events("c", id)) {
    if (e.type == "status") statuses.push_back(e.data["status"]);
    if (e.type == "frame") ++frameEvents[e.data["frame"].get<int>()];
  }
  EXPECT_EQ(statuses,
            (std::vector<std::string>{"queued", "running", "queued", "running", "succeeded"}));
  EXPECT_EQ(frameEvents.size(), static_cast<std::size_t>(kFrames + 1));
  for (const auto& [frame, n] : frameEvents)
    EXPECT_EQ(n, 1) << "frame " << frame;
  const std::string metrics = b.get("/metrics")->body + api("c").get("/metrics")->body;
  EXPECT_NE(metrics.find("nbflip_takeovers_total 1\n"), std::string::npos) << metrics;
}

TEST_F(Farm, EventsOnOneNodeStreamEveryFrameOfAJobRunningOnAnother) {
  constexpr int kFrames = 30;
  // Both nodes up first (a node's start-up is slow on a loaded machine, and the job must still
  // be running when the stream opens); either may claim the job, the other one streams it.
  start("a");
  start("b");
  const std::string id = api("a").submit(tinyScene(kFrames, 12));
  ASSERT_EQ(api("a").waitFor(id, "running")["status"], "running");
  const std::string runner = api("a").job(id)["node"], streamer = otherThanRunning(id);
  // Streamed live from the other node while one runs it: the frames arrive in chunks over time.
  httplib::Client client("127.0.0.1", nodes_.at(streamer)->port());
  client.set_read_timeout(120, 0);
  std::string text;
  std::set<int> framesSeenAtChunks;
  int chunks = 0;
  const json progressAtStart = api(streamer).job(id)["progress"];
  const int frameAtStart = progressAtStart.value("frame", json(-1)).is_number()
                               ? progressAtStart["frame"].get<int>()
                               : -1;
  auto r =
      client.Get(("/v1/jobs/" + id + "/events").c_str(), [&](const char* data, std::size_t length) {
        text.append(data, length);
        ++chunks;
        return true;
      });
  ASSERT_TRUE(r);
  EXPECT_LT(frameAtStart, kFrames - 5) << "the job was nearly done before the stream opened";
  EXPECT_GT(chunks, 3);
  std::vector<int> frames;
  long long lastId = 0;
  std::string lastStatus;
  for (const SseEvent& e : parseSse(text)) {
    EXPECT_GT(e.id, lastId);
    lastId = e.id;
    if (e.type == "frame") frames.push_back(e.data["frame"]);
    if (e.type == "status") lastStatus = e.data["status"];
  }
  std::vector<int> expected(kFrames + 1);
  for (int f = 0; f <= kFrames; ++f)
    expected[f] = f;
  EXPECT_EQ(frames, expected);
  EXPECT_EQ(lastStatus, "succeeded");
  EXPECT_EQ(api(streamer).job(id)["node"], runner);
  // Last-Event-ID replays from the other node what came after it.
  const auto replay = parseSse(
      api(streamer)
          .get("/v1/jobs/" + id + "/events", {{"Last-Event-ID", std::to_string(lastId - 1)}})
          ->body);
  ASSERT_EQ(replay.size(), 1u);
  EXPECT_EQ(replay[0].id, lastId);
}

TEST_F(Farm, CancelThroughANodeThatDoesNotRunTheJobStopsIt) {
  start("a");
  start("b");
  const std::string id = api("a").submit(tinyScene(400));
  ASSERT_EQ(api("a").waitFor(id, "running")["status"], "running");
  const std::string runner = api("a").job(id)["node"], other = otherThanRunning(id);
  Api b = api(other);
  const auto asked = std::chrono::steady_clock::now();
  auto r = b.post("/v1/jobs/" + id + "/cancel", "");
  ASSERT_TRUE(r);
  EXPECT_EQ(r->status, 202) << r->body;
  const json job = b.waitFor(id, "cancelled", 30s);
  const double seconds =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - asked).count();
  EXPECT_EQ(job["status"], "cancelled") << job.dump();
  EXPECT_EQ(job["node"], runner);
  // A notification (or the running node's poll, every second) and a substep; the room is for a
  // loaded machine. Without either the job would run its 400 frames.
  EXPECT_LT(seconds, 6.0) << "the cancel took " << seconds << " s to reach the running node";
  EXPECT_LT(job["progress"]["frame"].get<int>(), 400);
  // Delete through the node that does not run the job: the runner stops it and removes its rows
  // and files.
  const std::string second = api("a").submit(tinyScene(400));
  ASSERT_EQ(api("a").waitFor(second, "running")["status"], "running");
  const std::string secondRunner = api("a").job(second)["node"];
  Api notRunning = api(otherThanRunning(second));
  r = notRunning.del("/v1/jobs/" + second);
  ASSERT_TRUE(r);
  EXPECT_EQ(r->status, 202) << r->body;
  const auto deadline = std::chrono::steady_clock::now() + 10s;
  while (std::filesystem::exists(data() / "jobs" / second) &&
         std::chrono::steady_clock::now() < deadline)
    std::this_thread::sleep_for(20ms);
  EXPECT_FALSE(std::filesystem::exists(data() / "jobs" / second));
  EXPECT_EQ(api(secondRunner).get("/v1/jobs/" + second)->status, 404);
}

constexpr const char* kWaitingLine = "waiting for the PostgreSQL job store to accept connections";

/// A node started before its database (a container, a boot): it waits, then serves. Its own
/// cluster, since this one is stopped and started.
TEST(FarmStart, ANodeStartedBeforeItsDatabaseWaitsForItThenServes) {
  const std::string why = nbflip::testing::PgCluster::whyUnavailable();
  if (!why.empty()) GTEST_SKIP() << "skipped: " << why;
  nbflip::testing::PgCluster cluster;
  const std::string url = cluster.freshSchema();
  cluster.stop();
  TempDir dir;
  const auto log = dir.path() / "node.log";
  ChildDaemon node(dir.path() / "data", log, "127.0.0.1:0", false, 1,
                   {"--store", url, "--store-wait-seconds", "60"});
  ASSERT_TRUE(logLineWithin(log, kWaitingLine, 20s)) << readFile(log);
  EXPECT_FALSE(node.exitWithin(1500ms)) << readFile(log);
  EXPECT_EQ(logLines(log, kWaitingLine), 1) << "the wait is logged once: " << readFile(log);
  EXPECT_EQ(readFile(log).find("postgresql://"), std::string::npos) << "the log shows the URL";
  cluster.start();
  const int port = node.listenWithin(60s);
  ASSERT_NE(port, 0) << readFile(log);
  EXPECT_EQ(logLines(log, "the PostgreSQL job store answers"), 1) << readFile(log);
  Api api(port);
  const std::string id = api.submit(tinyScene(2));
  EXPECT_EQ(api.waitFor(id, "succeeded", 60s)["status"], "succeeded");
}

/// A database that never comes: the node gives up after --store-wait-seconds, exits 1 and
/// says why; a stop signal while it waits ends it at once, with 0.
TEST(FarmStart, ANodeWhoseDatabaseNeverAnswersGivesUpAfterItsWaitOrWhenStopped) {
  const std::string why = nbflip::testing::PgCluster::whyUnavailable();
  if (!why.empty()) GTEST_SKIP() << "skipped: " << why;
  TempDir dir;
  // A socket directory where no server listens.
  const std::string url = "postgresql:///postgres?host=" + (dir.path() / "nothing").string() +
                          "&port=5432&user=postgres";
  std::filesystem::create_directories(dir.path() / "nothing");
  {
    const auto log = dir.path() / "gives-up.log";
    const auto started = std::chrono::steady_clock::now();
    ChildDaemon node(dir.path() / "data", log, "127.0.0.1:0", false, 1,
                     {"--store", url, "--store-wait-seconds", "1.5"});
    const auto code = node.exitWithin(30s);
    const double took =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - started).count();
    ASSERT_TRUE(code) << readFile(log);
    EXPECT_EQ(*code, 1);
    EXPECT_GE(took, 1.4) << "gave up before its wait";
    const std::string text = readFile(log);
    EXPECT_EQ(logLines(log, kWaitingLine), 1) << text;
    EXPECT_NE(text.find("unreachable"), std::string::npos) << text;
    EXPECT_EQ(logLines(log, "gave up waiting for the PostgreSQL job store"), 1) << text;
    EXPECT_NE(text.find("after waiting 1.5 s"), std::string::npos) << text;
  }
  {
    const auto log = dir.path() / "stopped.log";
    ChildDaemon node(dir.path() / "data", log, "127.0.0.1:0", false, 1,
                     {"--store", url, "--store-wait-seconds", "600"});
    ASSERT_TRUE(logLineWithin(log, kWaitingLine, 20s)) << readFile(log);
    node.signal(SIGTERM);
    const auto code = node.exitWithin(5s);
    ASSERT_TRUE(code) << "a stop signal did not end the wait: " << readFile(log);
    EXPECT_EQ(*code, 0) << readFile(log);
    EXPECT_EQ(logLines(log, "stopped by a signal before it started"), 1) << readFile(log);
  }
}

}  // namespace
}  // namespace nbflip::server::test
