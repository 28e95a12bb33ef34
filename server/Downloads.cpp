// A job's files as downloads: GET /v1/jobs/{id}/frames/{n}/{file} (a finished frame's file) and
// the streaming both it and the uploaded inputs (JobInputs.cpp) use: from disk, with an ETag and
// single byte ranges (RFC 9110 sections 8.8.3 and 14).
#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <memory>

#include "server/ApiError.h"
#include "server/ApiHandlers.h"
#include "server/ByteRange.h"
#include "solver/io/RunLayout.h"

namespace nbflip::server {

namespace {

/// Closed when the last response stream holding it ends.
struct OpenFile {
  int fd = -1;
  ~OpenFile() {
    if (fd >= 0) ::close(fd);
  }
};

}  // namespace

void handleDownload(const ApiContext& ctx, const HttpRequest& req, HttpResponse& res) {
  const std::string id = requireJobId(req);
  const std::string frameText = req.pathParam(2);
  const std::string name = req.pathParam(3);
  const auto frame = parseInteger<int>(frameText);
  if (!frame || frameText.size() > 6 || *frame < 0)
    throw ApiError(404, "frame-not-found",
                   "'" + frameText.substr(0, 16) + "' is not a frame number");
  const auto kind = frameFileFromPublicName(name);
  if (!kind)
    throw ApiError(404, "file-not-found",
                   "frames have no file '" + name.substr(0, 64) + "'; the names are " +
                       publicFrameFileNames());
  requireJob(ctx, id);
  if (!ctx.store.frameFinished(id, *frame))
    throw ApiError(404, "frame-not-found", "frame " + frameText + " is not finished");

  sendStoredFile(
      req, res, RunLayout(ctx.jobsDir / id).frameFile({*kind, *frame}),
      frameFileKind(*kind).mediaType,
      ApiError(404, "file-not-found",
               "frame " + frameText + " has no " + name + " (not written for this scene)"));
}

void sendStoredFile(const HttpRequest& req, HttpResponse& res, const std::filesystem::path& path,
                    std::string_view mediaType, const ApiError& missing) {
  auto file = std::make_shared<OpenFile>();
  file->fd = ::open(path.c_str(), O_RDONLY | O_CLOEXEC);
  struct stat st {};
  if (file->fd < 0 || ::fstat(file->fd, &st) != 0 || !S_ISREG(st.st_mode)) throw missing;
  const auto size = static_cast<std::uint64_t>(st.st_size);
  // Appended, not `"\"" + std::to_string(...)`: GCC 12 at -O3 warns falsely (-Wrestrict) on a
  // literal plus a temporary string (GCC bug 105329).
  std::string etag = "\"";
  etag.append(std::to_string(size)).append("-").append(std::to_string(st.st_mtim.tv_sec));
  etag.append(".").append(std::to_string(st.st_mtim.tv_nsec)).append("\"");
  res.setHeader("ETag", etag);
  res.setHeader("Accept-Ranges", "bytes");
  res.setHeader("Content-Disposition", "attachment; filename=\"" + path.filename().string() + "\"");
  if (req.header("If-None-Match") == etag) {
    res.status = 304;
    return;
  }
  ByteRange range = parseByteRange(req.header("Range"), size);
  // If-Range with a stale validator means "send it all" (RFC 9110 section 13.1.5).
  if (req.hasHeader("If-Range") && req.header("If-Range") != etag) range = ByteRange{};
  if (range.kind == ByteRange::Kind::Unsatisfiable)
    throw ApiError(416, "range-not-satisfiable",
                   std::string(range.reason) + " (the file has " + std::to_string(size) + " bytes)")
        .withHeader("Content-Range", "bytes */" + std::to_string(size));
  std::uint64_t first = 0;
  std::uint64_t length = size;
  res.status = 200;
  if (range.kind == ByteRange::Kind::Partial) {
    first = range.first;
    length = range.length();
    res.status = 206;
    res.setHeader("Content-Range", "bytes " + std::to_string(range.first) + "-" +
                                       std::to_string(range.last) + "/" + std::to_string(size));
  }
  res.contentType = std::string(mediaType);
  if (length == 0) return;
  res.stream = BodyStream{
      length, [file, first](std::uint64_t offset, std::size_t want, BodySink& sink) {
        char buffer[64 * 1024];
        const std::size_t n = std::min(want, sizeof buffer);
        const ssize_t got = ::pread(file->fd, buffer, n, static_cast<off_t>(first + offset));
        if (got <= 0) return false;  // the file shrank under us: abort the response
        return sink.write(buffer, static_cast<std::size_t>(got));
      }};
}

}  // namespace nbflip::server
