// The job-store contract: the same tests against the embedded SQLite store and the PostgreSQL
// store (a real server, started by the test; skipped only where its binaries are absent).
// FIFO claims, restart recovery, the interruption cap, idempotency, the event log, deletes.
#include <sqlite3.h>

#include <filesystem>

#include <gtest/gtest.h>

#include "JobStoreTestSupport.h"
#include "ServerTestSupport.h"
#include "server/PgConnection.h"
#include "server/SqliteJobStore.h"
#include "server/StoreMigrations.h"

namespace nbflip::server::test {
namespace {

std::size_t openDescriptorCount() {
  std::size_t n = 0;
  for ([[maybe_unused]] const auto& entry : std::filesystem::directory_iterator("/proc/self/fd"))
    ++n;
  return n;
}

class JobStoreContract : public ::testing::TestWithParam<std::string> {
 protected:
  static void TearDownTestSuite() { SharedPgCluster::stop(); }

  void SetUp() override {
    if (postgres()) {
      std::string why;
      auto* cluster = SharedPgCluster::get(why);
      if (!cluster) GTEST_SKIP() << "skipped: " << why;
      url_ = cluster->freshSchema();
    } else {
      url_ = "sqlite";
    }
  }

  bool postgres() const { return GetParam() == "postgresql"; }
  std::unique_ptr<JobStore> open() {
    return openJobStore(storeOptions(url_, dir.path(), "node-a"));
  }
  /// The node stops without a word (a crash) and starts again: the same store, reopened once
  /// a shared store's lease on its running jobs has expired.
  std::unique_ptr<JobStore> restart(std::unique_ptr<JobStore>& store) {
    store.reset();
    if (postgres()) waitOutLease();
    return open();
  }
  /// Pretends a newer nbflipd migrated the database.
  void setSchemaVersion(int version) {
    const std::string sql = "UPDATE schema_version SET version = " + std::to_string(version);
    if (postgres()) {
      PgConnection(url_).exec(sql);
      return;
    }
    sqlite3* db = nullptr;
    ASSERT_EQ(sqlite3_open((dir.path() / "nbflipd.sqlite").c_str(), &db), SQLITE_OK);
    EXPECT_EQ(sqlite3_exec(db, sql.c_str(), nullptr, nullptr, nullptr), SQLITE_OK);
    sqlite3_close(db);
  }

  TempDir dir;
  std::string url_;
};

TEST_P(JobStoreContract, ClaimsInSubmissionOrderAndListsNewestFirst) {
  auto store = open();
  EXPECT_STREQ(store->kind(), GetParam().c_str());
  for (const char* id : {"a", "b", "c"})
    EXPECT_EQ(store->create(newJob(id), 100).outcome, CreateResult::Outcome::Created);
  const auto listed = store->list(std::nullopt, 10);
  ASSERT_EQ(listed.size(), 3u);
  EXPECT_EQ(listed[0].id, "c");
  EXPECT_EQ(listed[2].id, "a");
  EXPECT_EQ(listed[2].node, "");  // null while queued
  const auto a = store->claimNext();
  ASSERT_TRUE(a);
  EXPECT_EQ(a->id, "a");
  EXPECT_EQ(a->node, "node-a");
  EXPECT_EQ(a->attempts, 1);
  EXPECT_EQ(store->claimNext()->id, "b");
  EXPECT_EQ(store->list(JobStatus::Running, 10).size(), 2u);
  EXPECT_EQ(store->list(JobStatus::Queued, 10).size(), 1u);
  EXPECT_EQ(store->list(std::nullopt, 1).size(), 1u);
  EXPECT_EQ(store->runningByNode(), (std::map<std::string, int>{{"node-a", 2}}));
  EXPECT_EQ(store->countByStatus()[JobStatus::Running], 2);
  store->finish("a", JobStatus::Succeeded, "");
  EXPECT_EQ(store->get("a")->node, "node-a");  // the node that ran it stays on record
  EXPECT_TRUE(store->health().reachable);
}

TEST_P(JobStoreContract, RestartRequeuesRunningJobsAtTheFrontKeepingOrder) {
  auto store = open();
  for (const char* id : {"a", "b", "c", "d"})
    store->create(newJob(id), 100);
  store->claimNext();  // a
  store->claimNext();  // b
  store->finish("b", JobStatus::Succeeded, "");
  store->claimNext();  // c
  store->requestCancel("d");
  store = restart(store);  // the node "dies" with a and c running
  const RecoveryReport r = store->recover();
  EXPECT_EQ(r.requeued, 2);
  EXPECT_EQ(r.cancelled, 1);  // d had a pending cancel
  EXPECT_EQ(store->get("b")->status, JobStatus::Succeeded);
  EXPECT_EQ(store->get("d")->status, JobStatus::Cancelled);
  EXPECT_EQ(store->get("a")->node, "");
  const auto a = store->claimNext();
  EXPECT_EQ(a->id, "a");
  EXPECT_EQ(a->attempts, 2);
  EXPECT_EQ(store->claimNext()->id, "c");
  EXPECT_FALSE(store->claimNext());
  // The event log kept everything: queued, running, queued (requeue), running.
  std::vector<std::string> statuses;
  for (const auto& e : store->eventsAfter("a", 0, 100))
    statuses.push_back(json::parse(e.data).value("status", ""));
  EXPECT_EQ(statuses, (std::vector<std::string>{"queued", "running", "queued", "running"}));
}

TEST_P(JobStoreContract, AJobInterruptedAgainAndAgainFailsInsteadOfCrashLooping) {
  auto store = open();
  store->create(newJob("a"), 10);
  for (int stop = 1; stop <= kMaxInterruptions; ++stop) {
    if (stop > 1) {
      EXPECT_EQ(store->recover().requeued, 1) << stop;
    }
    ASSERT_TRUE(store->claimNext()) << stop;  // running when the node "dies" again
    store = restart(store);
  }
  const RecoveryReport r = store->recover();
  EXPECT_EQ(r.requeued, 0);
  EXPECT_EQ(r.failed, 1);
  const auto job = store->get("a");
  EXPECT_EQ(job->status, JobStatus::Failed);
  EXPECT_NE(job->error.find("3 times"), std::string::npos) << job->error;
  // A graceful suspend is not an interruption.
  store->create(newJob("b"), 10);
  for (int i = 0; i < kMaxInterruptions + 1; ++i) {
    store->claimNext();
    store->requeueFront("b");
  }
  EXPECT_EQ(store->recover().failed, 0);
  EXPECT_EQ(store->get("b")->status, JobStatus::Queued);
}

TEST_P(JobStoreContract, TheSameCrashTwiceFailsTheJob) {
  auto store = open();
  store->create(newJob("j1"), 10);
  ASSERT_TRUE(store->claimNext());
  EXPECT_TRUE(store->retryAfterCrash("j1", "the solver crashed: signal 11 at frame 3"));
  auto j = store->get("j1");
  EXPECT_EQ(j->status, JobStatus::Queued);
  EXPECT_EQ(j->node, "");
  EXPECT_EQ(j->error, "the solver crashed: signal 11 at frame 3");
  ASSERT_TRUE(store->claimNext());
  EXPECT_FALSE(store->retryAfterCrash("j1", "the solver crashed: signal 11 at frame 3"));
  j = store->get("j1");
  EXPECT_EQ(j->status, JobStatus::Failed);
  EXPECT_EQ(j->error,
            "the solver crashed: signal 11 at frame 3 (twice in a row; not retried again)");
}

TEST_P(JobStoreContract, DifferentCrashesStopAtTheInterruptionLimit) {
  auto store = open();
  store->create(newJob("j1"), 10);
  for (int i = 1; i < kMaxInterruptions; ++i) {
    ASSERT_TRUE(store->claimNext());
    EXPECT_TRUE(store->retryAfterCrash("j1", "crash " + std::to_string(i)));
  }
  ASSERT_TRUE(store->claimNext());
  EXPECT_FALSE(store->retryAfterCrash("j1", "crash last"));
  EXPECT_EQ(store->get("j1")->status, JobStatus::Failed);
}

TEST_P(JobStoreContract, IdempotencyKeyAndQueueLimit) {
  auto store = open();
  EXPECT_EQ(store->create(newJob("a", "k1", "h1"), 2).outcome, CreateResult::Outcome::Created);
  const CreateResult again = store->create(newJob("b", "k1", "h1"), 2);
  EXPECT_EQ(again.outcome, CreateResult::Outcome::Existing);
  EXPECT_EQ(again.job->id, "a");
  EXPECT_EQ(store->create(newJob("c", "k1", "h2"), 2).outcome, CreateResult::Outcome::KeyConflict);
  EXPECT_EQ(store->create(newJob("d"), 2).outcome, CreateResult::Outcome::Created);
  EXPECT_EQ(store->create(newJob("e"), 2).outcome, CreateResult::Outcome::QueueFull);
  EXPECT_EQ(store->list(std::nullopt, 10).size(), 2u);
  // A deleted job frees its key.
  store->markDeleted("a");
  store->purge("a");
  EXPECT_EQ(store->create(newJob("f", "k1", "h2"), 3).outcome, CreateResult::Outcome::Created);
}

TEST_P(JobStoreContract, FrameEventsAreRecordedOncePerFrame) {
  auto store = open();
  store->create(newJob("a"), 10);
  store->claimNext();
  const FrameRecord f = frameRecord(1);
  store->recordFrame("a", f);
  store->recordFrame("a", f);  // a resumed run recomputing frame 1
  EXPECT_EQ(store->frameEvents("a").size(), 1u);
  EXPECT_EQ(store->get("a")->progress.frame, 1);
  const auto all = store->eventsAfter("a", 0, 100);
  for (std::size_t i = 1; i < all.size(); ++i)
    EXPECT_EQ(all[i].seq, all[i - 1].seq + 1);
  EXPECT_EQ(store->eventsAfter("a", all[1].seq, 100).size(), all.size() - 2);
  EXPECT_EQ(store->eventsAfter("a", 0, 2).size(), 2u);
}

TEST_P(JobStoreContract, FrameFinishedIsTrueOnlyForRecordedFramesOfThatJob) {
  auto store = open();
  store->create(newJob("a"), 10);
  store->create(newJob("b"), 10);
  store->claimNext();
  store->recordFrame("a", frameRecord(0));
  store->recordFrame("a", frameRecord(2));
  EXPECT_TRUE(store->frameFinished("a", 0));
  EXPECT_FALSE(store->frameFinished("a", 1));
  EXPECT_TRUE(store->frameFinished("a", 2));
  EXPECT_FALSE(store->frameFinished("b", 0));
  EXPECT_FALSE(store->frameFinished("missing", 0));
}

TEST_P(JobStoreContract, AFailedWriteRollsBackAndTheStoreStaysUsable) {
  auto store = open();
  store->create(newJob("a", "k"), 10);
  // The primary key refuses a second "a": create throws inside its transaction.
  EXPECT_THROW(store->create(newJob("a"), 10), std::runtime_error);
  EXPECT_EQ(store->list(std::nullopt, 10).size(), 1u);
  EXPECT_EQ(store->create(newJob("b"), 10).outcome, CreateResult::Outcome::Created);
  EXPECT_EQ(store->eventsAfter("b", 0, 10).size(), 1u);  // its queued event
}

TEST_P(JobStoreContract, DeletedJobsVanishAndArePurgedOnRecovery) {
  auto store = open();
  store->create(newJob("a"), 10);
  EXPECT_EQ(store->markDeleted("a"), JobStatus::Queued);
  EXPECT_FALSE(store->get("a"));
  EXPECT_FALSE(store->claimNext());
  EXPECT_FALSE(store->markDeleted("a"));
  EXPECT_FALSE(store->runsElsewhere("a"));
  EXPECT_EQ(store->recover().purgedIds, std::vector<std::string>{"a"});
}

TEST_P(JobStoreContract, CancelsStopQueuedJobsAndMarkRunningOnes) {
  auto store = open();
  store->create(newJob("a"), 10);
  store->create(newJob("b"), 10);
  EXPECT_EQ(store->requestCancel("a"), JobStatus::Queued);
  EXPECT_TRUE(store->cancelIfQueued("a"));
  EXPECT_EQ(store->get("a")->status, JobStatus::Cancelled);
  EXPECT_EQ(store->requestCancel("a"), JobStatus::Cancelled);  // terminal: nothing to cancel
  EXPECT_FALSE(store->requestCancel("missing"));
  store->claimNext();  // b
  EXPECT_EQ(store->requestCancel("b"), JobStatus::Running);
  EXPECT_FALSE(store->cancelIfQueued("b"));
  EXPECT_TRUE(store->get("b")->cancelRequested);
  store->finish("b", JobStatus::Cancelled, "");
  EXPECT_EQ(store->get("b")->status, JobStatus::Cancelled);
}

TEST_P(JobStoreContract, WaitForEventWakesForThatJobsEventsOnly) {
  auto store = open();
  store->create(newJob("a"), 10);
  store->create(newJob("b"), 10);
  const std::int64_t last = store->eventsAfter("a", 0, 10).back().seq;
  EXPECT_FALSE(store->waitForEvent("a", last, 50ms));  // nothing new: times out
  std::thread writer([&] {
    std::this_thread::sleep_for(100ms);
    store->cancelIfQueued("b");  // another job's event does not wake "a"'s waiter
    std::this_thread::sleep_for(100ms);
    store->cancelIfQueued("a");
  });
  const auto started = std::chrono::steady_clock::now();
  EXPECT_TRUE(store->waitForEvent("a", last, 5s));
  EXPECT_GE(std::chrono::steady_clock::now() - started, 150ms);
  writer.join();
  EXPECT_EQ(store->eventsAfter("a", last, 10).size(), 1u);
  store->wakeAll();
  EXPECT_TRUE(store->waitForEvent("a", 1000, 5s));
}

TEST_P(JobStoreContract, TheSchemaIsVersionedAndANewerDatabaseIsRefused) {
  { open()->create(newJob("a"), 10); }
  // Opening again migrates nothing and keeps the data.
  EXPECT_EQ(open()->get("a")->id, "a");
  setSchemaVersion(999);
  // The refusal closes what it opened (the constructor that throws runs no destructor): as many
  // descriptors afterwards as before. Found by make test-asan as a leaked SQLite connection.
  const std::size_t fdsBefore = openDescriptorCount();
  try {
    open();
    ADD_FAILURE() << "a database newer than this build was opened";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("schema version 999"), std::string::npos) << e.what();
  }
  EXPECT_EQ(openDescriptorCount(), fdsBefore);
}

INSTANTIATE_TEST_SUITE_P(BothStores, JobStoreContract, ::testing::Values("sqlite", "postgresql"),
                         [](const auto& info) { return info.param; });

TEST(SqliteJobStore, AdoptsADatabaseFromBeforeSchemaVersions) {
  TempDir dir;
  const auto file = dir.path() / "nbflipd.sqlite";
  // The tables as the first release created them, with one queued job and no schema_version.
  sqlite3* db = nullptr;
  ASSERT_EQ(sqlite3_open(file.c_str(), &db), SQLITE_OK);
  for (const Migration& m : sqliteMigrations()) {
    if (m.version == 1) {
      ASSERT_EQ(sqlite3_exec(db, m.sql, nullptr, nullptr, nullptr), SQLITE_OK);
    }
  }
  ASSERT_EQ(sqlite3_exec(db,
                         "INSERT INTO jobs (id, name, status, scene, meshes, queue_pos, "
                         "created_at, frames, duration) VALUES ('old', 'n', 'queued', '{}', "
                         "'{}', 1, 0, 3, 0.3)",
                         nullptr, nullptr, nullptr),
            SQLITE_OK);
  sqlite3_close(db);
  SqliteJobStore store(file, "here");
  const auto job = store.claimNext();
  ASSERT_TRUE(job);
  EXPECT_EQ(job->id, "old");
  EXPECT_EQ(job->node, "here");  // the column migration 2 added
}

}  // namespace
}  // namespace nbflip::server::test
