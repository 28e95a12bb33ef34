// GET /v1/jobs/{id}/events: Server-Sent Events replayed from the stored event log, then live.
#include <chrono>
#include <memory>

#include "server/ApiError.h"
#include "server/ApiHandlers.h"
#include "server/LastEventId.h"
#include "server/Log.h"

namespace nbflip::server {

namespace {

/// Where one event stream is. The transport's pump polls it (LiveStream): the stream holds no
/// thread while it waits for its job.
struct EventCursor {
  const ApiContext* c;
  std::string id;
  std::int64_t last = 0;
  bool check = true;         ///< look in the store: something may be new
  std::uint64_t missed = 0;  ///< the store's missedEventsGeneration at the last read
  std::chrono::steady_clock::time_point lastSent = std::chrono::steady_clock::now();
};

/// One turn: appends what is new since `last` to `out`, or a keep-alive comment when nothing
/// was sent for keepAliveSeconds; false once the job is terminal (or gone) and everything was
/// sent, or at shutdown. Cheap when nothing happened: the store's in-memory sequence numbers
/// say whether this job has news, and only then is the database read.
bool pollEvents(EventCursor& s, std::string& out) {
  const ApiContext& c = *s.c;
  if (c.stopping) return false;
  const auto now = std::chrono::steady_clock::now();
  const bool keepAliveDue = now - s.lastSent >= std::chrono::seconds(c.config.keepAliveSeconds);
  const std::uint64_t missed = c.store.missedEventsGeneration();
  if (!s.check && !keepAliveDue && missed == s.missed &&
      !c.store.waitForEvent(s.id, s.last, std::chrono::milliseconds(0)))
    return true;
  s.missed = missed;
  // Appends what the store holds after `last`; false when that is nothing.
  const auto sendNew = [&] {
    const auto events = c.store.eventsAfter(s.id, s.last, 256);
    if (events.empty()) return false;
    for (const StoredEvent& e : events) {
      out += "id: " + std::to_string(e.seq) + "\nevent: " + e.type + "\ndata: " + e.data + "\n\n";
      s.last = e.seq;
    }
    s.check = true;  // there may be more than one batch
    s.lastSent = now;
    return true;
  };
  if (sendNew()) return true;
  const auto job = c.store.get(s.id);
  // A job's final status and its status event commit together, possibly between the read of
  // the events above and the job's: read them once more, so the stream never ends without
  // them (seen on a farm node streaming a job another node finished).
  if (!job) return false;
  if (isTerminal(job->status)) return sendNew();
  s.check = false;
  if (keepAliveDue) {
    out += ": keep-alive\n\n";
    s.lastSent = now;
  }
  return true;
}

/// Where a reconnecting client left off: Last-Event-ID, or ?last_event_id= for EventSource
/// polyfills that cannot set headers.
std::int64_t lastEventId(const HttpRequest& req) {
  const std::string text = req.hasHeader("Last-Event-ID") ? req.header("Last-Event-ID")
                                                          : req.query("last_event_id").value_or("");
  const auto n = parseLastEventId(text);
  if (!n)
    throw ApiError(400, "invalid-last-event-id", "Last-Event-ID must be a non-negative integer");
  return *n;
}

}  // namespace

void handleEvents(const ApiContext& ctx, const HttpRequest& req, HttpResponse& res) {
  const std::string id = requireJobId(req);
  requireJob(ctx, id);
  const std::int64_t last = lastEventId(req);
  if (ctx.metrics.openEventStreams.fetch_add(1) >= ctx.config.maxEventStreams) {
    ctx.metrics.openEventStreams.fetch_sub(1);
    throw ApiError(503, "too-many-streams", "too many open event streams; retry later")
        .withHeader("Retry-After", "5");
  }
  res.setHeader("Cache-Control", "no-cache");
  res.setHeader("X-Accel-Buffering", "no");
  res.status = 200;
  res.contentType = "text/event-stream";
  auto cursor = std::make_shared<EventCursor>(EventCursor{&ctx, id, last});
  const ApiContext* c = &ctx;
  res.live = LiveStream{[cursor](std::string& out) { return pollEvents(*cursor, out); },
                        [c] { c->metrics.openEventStreams.fetch_sub(1); }};
}

}  // namespace nbflip::server
