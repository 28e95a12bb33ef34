// The SQLite job store: FIFO claims, restart recovery, idempotency, the event log.
#include <gtest/gtest.h>

#include "ServerTestSupport.h"
#include "server/JobStore.h"

namespace nbflip::server::test {
namespace {

NewJob newJob(const std::string& id, const std::string& key = "", const std::string& hash = "h") {
  NewJob j;
  j.id = id;
  j.name = "job " + id;
  j.sceneJson = "{}";
  j.frames = 3;
  j.duration = 0.3;
  j.idempotencyKey = key;
  j.bodyHash = hash;
  return j;
}

TEST(JobStore, ClaimsInSubmissionOrderAndListsNewestFirst) {
  TempDir dir;
  JobStore store(dir.path() / "db.sqlite");
  for (const char* id : {"a", "b", "c"})
    EXPECT_EQ(store.create(newJob(id), 100).outcome, CreateResult::Outcome::Created);
  const auto listed = store.list(std::nullopt, 10);
  ASSERT_EQ(listed.size(), 3u);
  EXPECT_EQ(listed[0].id, "c");
  EXPECT_EQ(listed[2].id, "a");
  EXPECT_EQ(store.claimNext()->id, "a");
  EXPECT_EQ(store.claimNext()->id, "b");
  EXPECT_EQ(store.list(JobStatus::Running, 10).size(), 2u);
  EXPECT_EQ(store.list(JobStatus::Queued, 10).size(), 1u);
  EXPECT_EQ(store.list(std::nullopt, 1).size(), 1u);
}

TEST(JobStore, RestartRequeuesRunningJobsAtTheFrontKeepingOrder) {
  TempDir dir;
  const auto file = dir.path() / "db.sqlite";
  {
    JobStore store(file);
    for (const char* id : {"a", "b", "c", "d"})
      store.create(newJob(id), 100);
    store.claimNext();  // a
    store.claimNext();  // b
    store.finish("b", JobStatus::Succeeded, "");
    store.claimNext();  // c
    store.requestCancel("d");
  }  // the process "dies" with a and c running
  JobStore store(file);
  const RecoveryReport r = store.recover();
  EXPECT_EQ(r.requeued, 2);
  EXPECT_EQ(r.cancelled, 1);  // d had a pending cancel
  EXPECT_EQ(store.get("b")->status, JobStatus::Succeeded);
  EXPECT_EQ(store.get("d")->status, JobStatus::Cancelled);
  const auto a = store.claimNext();
  EXPECT_EQ(a->id, "a");
  EXPECT_EQ(a->attempts, 2);
  EXPECT_EQ(store.claimNext()->id, "c");
  EXPECT_FALSE(store.claimNext());
  // The event log kept everything: queued, running, queued (requeue), running.
  std::vector<std::string> statuses;
  for (const auto& e : store.eventsAfter("a", 0, 100))
    statuses.push_back(json::parse(e.data).value("status", ""));
  EXPECT_EQ(statuses, (std::vector<std::string>{"queued", "running", "queued", "running"}));
}

TEST(JobStore, AJobInterruptedAgainAndAgainFailsInsteadOfCrashLooping) {
  TempDir dir;
  const auto file = dir.path() / "db.sqlite";
  { JobStore(file).create(newJob("a"), 10); }
  for (int stop = 1; stop <= kMaxInterruptions; ++stop) {
    JobStore store(file);
    const RecoveryReport r = store.recover();
    if (stop > 1) {
      EXPECT_EQ(r.requeued, 1) << stop;
    }
    ASSERT_TRUE(store.claimNext()) << stop;  // running when the process "dies" again
  }
  JobStore store(file);
  const RecoveryReport r = store.recover();
  EXPECT_EQ(r.requeued, 0);
  EXPECT_EQ(r.failed, 1);
  const auto job = store.get("a");
  EXPECT_EQ(job->status, JobStatus::Failed);
  EXPECT_NE(job->error.find("3 times"), std::string::npos) << job->error;
  // A graceful suspend is not an interruption.
  store.create(newJob("b"), 10);
  for (int i = 0; i < kMaxInterruptions + 1; ++i) {
    store.claimNext();
    store.requeueFront("b");
  }
  EXPECT_EQ(store.recover().failed, 0);
  EXPECT_EQ(store.get("b")->status, JobStatus::Queued);
}

TEST(JobStore, IdempotencyKeyAndQueueLimit) {
  TempDir dir;
  JobStore store(dir.path() / "db.sqlite");
  EXPECT_EQ(store.create(newJob("a", "k1", "h1"), 2).outcome, CreateResult::Outcome::Created);
  const CreateResult again = store.create(newJob("b", "k1", "h1"), 2);
  EXPECT_EQ(again.outcome, CreateResult::Outcome::Existing);
  EXPECT_EQ(again.job->id, "a");
  EXPECT_EQ(store.create(newJob("c", "k1", "h2"), 2).outcome, CreateResult::Outcome::KeyConflict);
  EXPECT_EQ(store.create(newJob("d"), 2).outcome, CreateResult::Outcome::Created);
  EXPECT_EQ(store.create(newJob("e"), 2).outcome, CreateResult::Outcome::QueueFull);
  EXPECT_EQ(store.list(std::nullopt, 10).size(), 2u);
}

TEST(JobStore, FrameEventsAreRecordedOncePerFrame) {
  TempDir dir;
  JobStore store(dir.path() / "db.sqlite");
  store.create(newJob("a"), 10);
  store.claimNext();
  FrameRecord f;
  f.frame = 1;
  f.frameEventJson = R"({"frame":1})";
  f.progressEventJson = R"({"frame":1})";
  f.progress.frame = 1;
  store.recordFrame("a", f);
  store.recordFrame("a", f);  // a resumed run recomputing frame 1
  EXPECT_EQ(store.frameEvents("a").size(), 1u);
  EXPECT_EQ(store.get("a")->progress.frame, 1);
  const auto all = store.eventsAfter("a", 0, 100);
  for (std::size_t i = 1; i < all.size(); ++i)
    EXPECT_EQ(all[i].seq, all[i - 1].seq + 1);
  EXPECT_EQ(store.eventsAfter("a", all[1].seq, 100).size(), all.size() - 2);
}

TEST(JobStore, FrameFinishedIsTrueOnlyForRecordedFramesOfThatJob) {
  TempDir dir;
  JobStore store(dir.path() / "db.sqlite");
  store.create(newJob("a"), 10);
  store.create(newJob("b"), 10);
  store.claimNext();
  FrameRecord f;
  f.frameEventJson = R"({"frame":0})";
  f.progressEventJson = R"({"frame":0})";
  store.recordFrame("a", f);
  f.frame = 2;
  store.recordFrame("a", f);
  EXPECT_TRUE(store.frameFinished("a", 0));
  EXPECT_FALSE(store.frameFinished("a", 1));
  EXPECT_TRUE(store.frameFinished("a", 2));
  EXPECT_FALSE(store.frameFinished("b", 0));
  EXPECT_FALSE(store.frameFinished("missing", 0));
}

TEST(JobStore, AFailedWriteRollsBackAndTheStoreStaysUsable) {
  TempDir dir;
  JobStore store(dir.path() / "db.sqlite");
  store.create(newJob("a", "k"), 10);
  // The primary key refuses a second "a": create throws inside its transaction.
  EXPECT_THROW(store.create(newJob("a"), 10), std::runtime_error);
  EXPECT_EQ(store.list(std::nullopt, 10).size(), 1u);
  EXPECT_EQ(store.create(newJob("b"), 10).outcome, CreateResult::Outcome::Created);
  EXPECT_EQ(store.eventsAfter("b", 0, 10).size(), 1u);  // its queued event
}

TEST(JobStore, DeletedJobsVanishAndArePurgedOnRecovery) {
  TempDir dir;
  JobStore store(dir.path() / "db.sqlite");
  store.create(newJob("a"), 10);
  EXPECT_EQ(store.markDeleted("a"), JobStatus::Queued);
  EXPECT_FALSE(store.get("a"));
  EXPECT_FALSE(store.claimNext());
  EXPECT_FALSE(store.markDeleted("a"));
  EXPECT_EQ(store.recover().purgedIds, std::vector<std::string>{"a"});
}

}  // namespace
}  // namespace nbflip::server::test
