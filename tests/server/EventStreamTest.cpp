// GET /v1/jobs/{id}/events end to end through its poll loop (server/EventStream.cpp), on a store
// that lets a test place another node's writes between the stream's own reads.
#include <atomic>
#include <string>

#include <gtest/gtest.h>

#include "JobStoreTestSupport.h"
#include "server/ApiHandlers.h"
#include "server/HttpApi.h"
#include "server/SqliteJobStore.h"

namespace nbflip::server::test {
namespace {

/// The SQLite store, but the next read of job `finishOnNextRead` first finishes it: the final
/// status and its event commit just before the reader sees the job, as when another node ends
/// a job between a stream's read of the events and its read of the job.
class FinishesOnRead : public SqliteJobStore {
 public:
  using SqliteJobStore::SqliteJobStore;
  std::string finishOnNextRead;

  std::optional<JobRecord> get(const std::string& id) override {
    if (!finishOnNextRead.empty() && id == finishOnNextRead) {
      finishOnNextRead.clear();
      finish(id, JobStatus::Succeeded, "");
    }
    return SqliteJobStore::get(id);
  }
};

TEST(EventStream, AFinalStatusCommittedBetweenTheStreamsReadsIsStillSent) {
  nbflip::testing::TempDir dir;
  FinishesOnRead store(dir.path() / "jobs.db", "here");
  const std::string id = "0123456789abcdef0123456789abcdef";
  ASSERT_EQ(store.create(newJob(id), 10).outcome, CreateResult::Outcome::Created);
  ASSERT_TRUE(store.claimNext());  // running on this node
  DaemonConfig config;
  Metrics metrics;
  WorkerOptions options;
  options.jobsDir = dir.path() / "jobs";
  WorkerPool workers(store, metrics, options);  // never started
  const std::atomic<bool> stopping{false};
  const ApiContext ctx{config, store, workers, metrics, dir.path() / "jobs", stopping};
  HttpRequest req;
  req.setPathParams({id});  // /v1/jobs/{id}/events
  HttpResponse res;
  handleEvents(ctx, req, res);
  ASSERT_TRUE(res.live);
  std::string out;
  ASSERT_TRUE(res.live->poll(out));  // the queued and running status events
  ASSERT_NE(out.find("\"running\""), std::string::npos) << out;
  // The job ends while the stream finds nothing new and goes to read the job.
  store.finishOnNextRead = id;
  int polls = 0;
  while (res.live->poll(out) && ++polls < 100) {
  }
  res.live->finished();
  EXPECT_LT(polls, 100) << "the stream did not end";
  EXPECT_NE(out.find("\"succeeded\""), std::string::npos) << out;
  EXPECT_TRUE(store.finishOnNextRead.empty()) << "the stream never read the job";
}

}  // namespace
}  // namespace nbflip::server::test
