// What only a shared store promises (PostgreSQL, several nodes on one database): claims that
// never hand one job to two nodes, leases that move a dead node's job, fencing of the node that
// lost its lease, cancels and events that cross nodes, idempotency across nodes, and a store
// that recovers when its database returns. Skipped only where PostgreSQL is not installed.
#include <gtest/gtest.h>

#include <atomic>
#include <mutex>
#include <set>

#include "JobStoreTestSupport.h"
#include "ServerTestSupport.h"

namespace nbflip::server::test {
namespace {

class SharedJobStore : public ::testing::Test {
 protected:
  static void TearDownTestSuite() { SharedPgCluster::stop(); }

  void SetUp() override {
    std::string why;
    cluster_ = SharedPgCluster::get(why);
    if (!cluster_) GTEST_SKIP() << "skipped: " << why;
    url_ = cluster_->freshSchema();
  }
  std::unique_ptr<JobStore> node(const std::string& name, double lease = kTestLeaseSeconds,
                                 double renew = kTestLeaseSeconds / 3) {
    return openJobStore(storeOptions(url_, dir.path(), name, lease, renew));
  }

  TempDir dir;
  nbflip::testing::PgCluster* cluster_ = nullptr;
  std::string url_;
};

TEST_F(SharedJobStore, ConcurrentClaimsOnTwoNodesHandEachJobOutOnce) {
  // Leases long enough that none can lapse while the claims run (this is about SKIP LOCKED).
  auto a = node("a", 30, 10);
  auto b = node("b", 30, 10);
  constexpr int kJobs = 60;
  for (int i = 0; i < kJobs; ++i)
    a->create(newJob(std::string("j").append(std::to_string(i))), 1000);
  std::mutex mutex;
  std::multiset<std::string> claimed;
  std::map<std::string, int> perNode;
  std::vector<std::thread> workers;
  for (int w = 0; w < 6; ++w) {
    JobStore* store = (w % 2 ? b : a).get();
    workers.emplace_back([&, store, w] {
      while (const auto job = store->claimNext()) {
        const std::lock_guard lock(mutex);
        claimed.insert(job->id);
        ++perNode[w % 2 ? "b" : "a"];
      }
    });
  }
  for (auto& t : workers)
    t.join();
  EXPECT_EQ(claimed.size(), static_cast<std::size_t>(kJobs));
  EXPECT_EQ(std::set<std::string>(claimed.begin(), claimed.end()).size(), claimed.size());
  EXPECT_GT(perNode["a"], 0);
  EXPECT_GT(perNode["b"], 0);
  EXPECT_EQ(a->runningByNode(),
            (std::map<std::string, int>{{"a", perNode["a"]}, {"b", perNode["b"]}}));
}

TEST_F(SharedJobStore, RenewedLeasesKeepTheJobWithItsNode) {
  auto a = node("a", 1.0, 0.2);
  auto b = node("b");
  a->create(newJob("x"), 10);
  ASSERT_TRUE(a->claimNext());
  std::this_thread::sleep_for(3s);  // three lease lengths
  EXPECT_FALSE(b->claimNext());
  EXPECT_GT(a->leaseCounters().renewals, 5u);
  a->recordFrame("x", frameRecord(0));
  a->finish("x", JobStatus::Succeeded, "");
  EXPECT_EQ(b->get("x")->status, JobStatus::Succeeded);
}

TEST_F(SharedJobStore, AnExpiredLeaseIsTakenOverAndTheStaleNodeCannotWrite) {
  // Node a stops renewing (a renewal every minute stands for a node that hangs or is cut off).
  auto a = node("a", kTestLeaseSeconds, 60);
  auto b = node("b");
  a->create(newJob("x"), 10);
  ASSERT_EQ(a->claimNext()->attempts, 1);
  a->recordFrame("x", frameRecord(0));
  waitOutLease();
  const auto taken = b->claimNext();
  ASSERT_TRUE(taken);
  EXPECT_EQ(taken->id, "x");
  EXPECT_EQ(taken->node, "b");
  EXPECT_EQ(taken->attempts, 2);
  EXPECT_EQ(b->leaseCounters().takeovers, 1u);
  // Fencing: the node that lost the lease commits nothing.
  EXPECT_THROW(a->recordFrame("x", frameRecord(1)), LeaseLost);
  EXPECT_THROW(a->finish("x", JobStatus::Succeeded, ""), LeaseLost);
  EXPECT_FALSE(b->frameFinished("x", 1));
  EXPECT_EQ(b->get("x")->status, JobStatus::Running);
  b->recordFrame("x", frameRecord(0));  // the resumed run recomputes frame 0: announced once
  b->recordFrame("x", frameRecord(1));
  b->finish("x", JobStatus::Succeeded, "");
  EXPECT_EQ(a->frameEvents("x").size(), 2u);
  std::vector<std::string> statuses;
  for (const auto& e : a->eventsAfter("x", 0, 100))
    if (e.type == "status") statuses.push_back(json::parse(e.data).value("status", ""));
  EXPECT_EQ(statuses,
            (std::vector<std::string>{"queued", "running", "queued", "running", "succeeded"}));
}

TEST_F(SharedJobStore, TheInterruptionCapHoldsAcrossNodes) {
  auto a = node("a");
  a->create(newJob("x"), 10);
  // Each node claims it and dies; the third takeover fails it instead.
  for (int i = 0; i < kMaxInterruptions; ++i) {
    auto dying = node("n" + std::to_string(i));
    ASSERT_TRUE(dying->claimNext()) << i;
    dying.reset();
    waitOutLease();
  }
  EXPECT_FALSE(a->claimNext());
  const auto job = a->get("x");
  EXPECT_EQ(job->status, JobStatus::Failed);
  EXPECT_NE(job->error.find("3 times"), std::string::npos) << job->error;
}

TEST_F(SharedJobStore, CancelAndDeleteOnAnotherNodeReachTheRunningNode) {
  auto a = node("a");
  auto b = node("b");
  std::mutex mutex;
  std::condition_variable cv;
  std::vector<std::pair<std::string, LeaseEvent>> told;
  a->setLeaseListener([&](const std::string& id, LeaseEvent e) {
    const std::lock_guard lock(mutex);
    told.emplace_back(id, e);
    cv.notify_all();
  });
  auto waitFor = [&](LeaseEvent e) {
    std::unique_lock lock(mutex);
    return cv.wait_for(lock, 5s, [&] {
      return std::any_of(told.begin(), told.end(),
                         [&](const auto& t) { return t.first == "x" && t.second == e; });
    });
  };
  a->create(newJob("x"), 10);
  a->claimNext();
  EXPECT_TRUE(b->runsElsewhere("x"));
  EXPECT_FALSE(a->runsElsewhere("x"));
  const auto asked = std::chrono::steady_clock::now();
  EXPECT_EQ(b->requestCancel("x"), JobStatus::Running);
  EXPECT_TRUE(waitFor(LeaseEvent::CancelRequested));
  // A notification; room for a loaded machine (a missed one is polled within a third of a second).
  EXPECT_LT(std::chrono::steady_clock::now() - asked, 2s);
  EXPECT_EQ(b->markDeleted("x"), JobStatus::Running);
  EXPECT_TRUE(waitFor(LeaseEvent::Deleted));
  a->setLeaseListener(nullptr);
}

TEST_F(SharedJobStore, EventsCommittedOnOneNodeWakeTheStreamsOfAnother) {
  auto a = node("a");
  auto b = node("b");
  a->create(newJob("x"), 10);
  a->claimNext();
  const std::int64_t last = b->eventsAfter("x", 0, 100).back().seq;
  std::thread writer([&] {
    std::this_thread::sleep_for(100ms);
    a->recordFrame("x", frameRecord(0));
  });
  const auto started = std::chrono::steady_clock::now();
  EXPECT_TRUE(b->waitForEvent("x", last, 5s));
  // A notification, not the timeout (room for a loaded machine).
  EXPECT_LT(std::chrono::steady_clock::now() - started, 3s);
  writer.join();
  const auto events = b->eventsAfter("x", last, 100);
  ASSERT_EQ(events.size(), 2u);
  EXPECT_EQ(events[0].type, "frame");
  EXPECT_EQ(events[1].type, "progress");
}

TEST_F(SharedJobStore, AnIdempotencyKeyCreatesOneJobAcrossNodesUnderARace) {
  auto a = node("a");
  auto b = node("b");
  std::atomic<int> created{0};
  std::mutex mutex;
  std::set<std::string> ids;
  std::vector<std::thread> clients;
  for (int i = 0; i < 8; ++i) {
    JobStore* store = (i % 2 ? b : a).get();
    clients.emplace_back([&, store, i] {
      const CreateResult r = store->create(newJob("j" + std::to_string(i), "key", "h"), 100);
      if (r.outcome == CreateResult::Outcome::Created) ++created;
      const std::lock_guard lock(mutex);
      ids.insert(r.job->id);
    });
  }
  for (auto& t : clients)
    t.join();
  EXPECT_EQ(created.load(), 1);
  EXPECT_EQ(ids.size(), 1u);
  EXPECT_EQ(a->list(std::nullopt, 100).size(), 1u);
}

TEST_F(SharedJobStore, TheStoreSaysWhenTheDatabaseIsAwayAndRecoversWhenItReturns) {
  auto a = node("a");
  a->create(newJob("x"), 10);
  const std::uint64_t missedBefore = a->missedEventsGeneration();
  cluster_->stop();
  EXPECT_FALSE(a->health().reachable);
  EXPECT_THROW(a->get("x"), StoreUnavailable);
  EXPECT_THROW(a->claimNext(), StoreUnavailable);
  cluster_->start();
  const auto deadline = std::chrono::steady_clock::now() + 10s;
  while (!a->health().reachable && std::chrono::steady_clock::now() < deadline)
    std::this_thread::sleep_for(50ms);
  EXPECT_TRUE(a->health().reachable);
  // Notifications may have been missed while the database was away: polling streams reread.
  while (a->missedEventsGeneration() == missedBefore && std::chrono::steady_clock::now() < deadline)
    std::this_thread::sleep_for(50ms);
  EXPECT_GT(a->missedEventsGeneration(), missedBefore);
  EXPECT_EQ(a->get("x")->status, JobStatus::Queued);
  EXPECT_EQ(a->claimNext()->id, "x");
}

}  // namespace
}  // namespace nbflip::server::test
