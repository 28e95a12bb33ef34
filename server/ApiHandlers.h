#pragma once
// The handlers of the route table (HttpApi.cpp), one file per job:
//   JobSubmission.cpp  POST /v1/jobs: media types, multipart, mesh references, idempotency
//   JobResources.cpp   the job resource and its lists: get, list, cancel, delete, stats, frames,
//                      scene
//   Downloads.cpp      a frame's files: ETag, Range, streaming from disk
//   JobInputs.cpp      the meshes uploaded with a job, by the names its scene uses
//   EventStream.cpp    Server-Sent Events from the stored event log
//   Dashboard.cpp      the browser dashboard's files (Dashboard.h)
// A handler reads an HttpRequest, fills an HttpResponse and reports every error by throwing
// ApiError; HttpApi's dispatch turns exceptions into problem responses.
#include <charconv>
#include <filesystem>
#include <optional>
#include <string>
#include <string_view>

#include "server/ApiError.h"
#include "server/HttpApi.h"
#include "server/HttpMessage.h"

namespace nbflip::server {

void handleCreateJob(const ApiContext& ctx, const HttpRequest& req, HttpResponse& res);

void handleListJobs(const ApiContext& ctx, const HttpRequest& req, HttpResponse& res);
void handleGetJob(const ApiContext& ctx, const HttpRequest& req, HttpResponse& res);
void handleCancelJob(const ApiContext& ctx, const HttpRequest& req, HttpResponse& res);
void handleDeleteJob(const ApiContext& ctx, const HttpRequest& req, HttpResponse& res);
void handleStats(const ApiContext& ctx, const HttpRequest& req, HttpResponse& res);
void handleFrames(const ApiContext& ctx, const HttpRequest& req, HttpResponse& res);
void handleScene(const ApiContext& ctx, const HttpRequest& req, HttpResponse& res);

void handleDownload(const ApiContext& ctx, const HttpRequest& req, HttpResponse& res);
void handleJobInput(const ApiContext& ctx, const HttpRequest& req, HttpResponse& res);

/// Streams the regular file at `path` (whole, or the one byte range asked for) with its ETag and
/// Content-Length; throws `missing` when there is no such file.
void sendStoredFile(const HttpRequest& req, HttpResponse& res, const std::filesystem::path& path,
                    std::string_view mediaType, const ApiError& missing);

void handleEvents(const ApiContext& ctx, const HttpRequest& req, HttpResponse& res);

/// The {id} of the path; 404 job-not-found unless it is a well-formed job id.
std::string requireJobId(const HttpRequest& req);
/// The job; 404 job-not-found when there is none (or it was deleted).
JobRecord requireJob(const ApiContext& ctx, const std::string& id);

/// A whole decimal integer of at most 18 digits, or nullopt.
template <typename T>
std::optional<T> parseInteger(const std::string& s) {
  T v{};
  if (s.empty() || s.size() > 18) return std::nullopt;
  auto [ptr, ec] = std::from_chars(s.data(), s.data() + s.size(), v);
  if (ec != std::errc() || ptr != s.data() + s.size()) return std::nullopt;
  return v;
}

}  // namespace nbflip::server
