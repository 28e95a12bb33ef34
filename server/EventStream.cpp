// GET /v1/jobs/{id}/events: Server-Sent Events replayed from the stored event log, then live.
#include <memory>

#include "server/ApiError.h"
#include "server/ApiHandlers.h"
#include "server/LastEventId.h"
#include "server/Log.h"

namespace nbflip::server {

namespace {

/// One turn of an event stream: sends what is new since `last`, or waits for it (sending a
/// keep-alive comment when the wait times out), or ends the stream once the job is terminal and
/// everything was sent. Returns false when the client is gone.
bool writeEvents(const ApiContext& c, const std::string& id, std::int64_t& last, BodySink& sink) {
  if (c.stopping) {
    sink.done();
    return true;
  }
  const auto events = c.store.eventsAfter(id, last, 256);
  if (!events.empty()) {
    std::string chunk;
    for (const StoredEvent& e : events) {
      chunk += "id: " + std::to_string(e.seq) + "\nevent: " + e.type + "\ndata: " + e.data + "\n\n";
      last = e.seq;
    }
    return sink.write(chunk.data(), chunk.size());
  }
  const auto job = c.store.get(id);
  if (!job || isTerminal(job->status)) {
    sink.done();
    return true;
  }
  // Only this job's events (or its deletion, or shutdown) wake the stream.
  if (!c.store.waitForEvent(id, last, std::chrono::seconds(c.config.keepAliveSeconds))) {
    static const std::string comment = ": keep-alive\n\n";
    return sink.write(comment.data(), comment.size());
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
  auto last = std::make_shared<std::int64_t>(lastEventId(req));
  if (ctx.metrics.openEventStreams.fetch_add(1) >= ctx.config.effectiveMaxEventStreams()) {
    ctx.metrics.openEventStreams.fetch_sub(1);
    throw ApiError(503, "too-many-streams", "too many open event streams; retry later")
        .withHeader("Retry-After", "5");
  }
  res.setHeader("Cache-Control", "no-cache");
  res.setHeader("X-Accel-Buffering", "no");
  res.status = 200;
  res.contentType = "text/event-stream";
  const ApiContext* c = &ctx;
  res.stream =
      BodyStream{std::nullopt,
                 [c, id, last](std::uint64_t /*offset*/, std::size_t /*want*/, BodySink& sink) {
                   // Called outside dispatch's try block: an exception here would end the process.
                   try {
                     return writeEvents(*c, id, *last, sink);
                   } catch (const std::exception& e) {
                     logLine("error", "event stream failed", {{"job", id}, {"error", e.what()}});
                     return false;
                   }
                 },
                 [c] { c->metrics.openEventStreams.fetch_sub(1); }};
}

}  // namespace nbflip::server
