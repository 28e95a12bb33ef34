// GET / and GET /ui/{path}: the dashboard's static files. The path comes from the request, so it
// is checked segment by segment (no "..", no hidden names, a small character set) and the file's
// real location must stay inside the web folder; only known file types are served.
#include "server/Dashboard.h"

#include <chrono>
#include <cstdlib>
#include <fstream>
#include <sstream>
#include <string_view>

#include "server/ApiError.h"
#include "solver/shapes/Shape.h"

namespace nbflip::server {

namespace {

namespace fs = std::filesystem;

constexpr std::size_t kMaxPathLength = 256;

struct FileType {
  std::string_view extension;
  const char* mediaType;
};

// Anything else is not served: a stray file in the folder does not become a page.
constexpr FileType kFileTypes[] = {
    {".html", "text/html; charset=utf-8"},
    {".css", "text/css; charset=utf-8"},
    {".js", "text/javascript; charset=utf-8"},
    {".json", "application/json"},
    {".svg", "image/svg+xml"},
    {".obj", "model/obj"},
};

const char* mediaTypeOf(const fs::path& file) {
  const std::string ext = file.extension().string();
  for (const FileType& t : kFileTypes) {
    if (ext == t.extension) return t.mediaType;
  }
  return nullptr;
}

bool isSafeSegment(std::string_view s) {
  if (s.empty() || s.front() == '.') return false;  // "", ".", "..", hidden files
  for (const char c : s) {
    const bool ok = (c >= 'a' && c <= 'z') || (c >= 'A' && c <= 'Z') || (c >= '0' && c <= '9') ||
                    c == '_' || c == '-' || c == '.';
    if (!ok) return false;
  }
  return true;
}

/// `relative` ("js/app.js") as a path under `root`, or 404.
fs::path resolveUnder(const fs::path& root, const std::string& relative) {
  const ApiError notFound(404, "not-found",
                          "no dashboard file '" + relative.substr(0, kMaxPathLength) + "'");
  if (relative.size() > kMaxPathLength) throw notFound;
  fs::path path = root;
  std::size_t start = 0;
  while (start <= relative.size()) {
    const std::size_t slash = std::min(relative.find('/', start), relative.size());
    const std::string_view segment(relative.data() + start, slash - start);
    if (!isSafeSegment(segment)) throw notFound;
    path /= std::string(segment);
    start = slash + 1;
  }
  std::error_code ec;
  const fs::path real = fs::canonical(path, ec);
  const fs::path base = fs::canonical(root, ec);
  if (ec || real.empty() || !fs::is_regular_file(real, ec)) throw notFound;
  // A symbolic link inside the folder must not lead out of it.
  const auto [b, r] = std::mismatch(base.begin(), base.end(), real.begin(), real.end());
  if (b != base.end()) throw notFound;
  return real;
}

/// A validator that changes whenever the file does (size and modification time).
std::string etagOf(const fs::path& file) {
  std::error_code ec;
  const auto size = fs::file_size(file, ec);
  const auto time = fs::last_write_time(file, ec).time_since_epoch();
  std::ostringstream tag;
  tag << "W/\"" << std::hex << size << '-'
      << std::chrono::duration_cast<std::chrono::nanoseconds>(time).count() << '"';
  return tag.str();
}

void sendFile(const fs::path& file, const HttpRequest& req, HttpResponse& res) {
  const char* type = mediaTypeOf(file);
  if (type == nullptr)
    throw ApiError(404, "not-found", "no dashboard file '" + file.filename().string() + "'");
  addPageSecurityHeaders(res);
  // Revalidate every time: an upgraded daemon's page must not mix old and new modules.
  res.setHeader("Cache-Control", "no-cache");
  const std::string etag = etagOf(file);
  res.setHeader("ETag", etag);
  if (req.header("If-None-Match") == etag) {
    res.status = 304;
    return;
  }
  std::ifstream in(file, std::ios::binary);
  std::ostringstream content;
  content << in.rdbuf();
  if (!in) throw ApiError(500, "internal-error", "cannot read " + file.filename().string());
  res.status = 200;
  res.contentType = type;
  res.body = content.str();
}

fs::path requireWebDir(const ApiContext& ctx) {
  const fs::path dir = dashboardDir(ctx.config);
  std::error_code ec;
  if (!fs::is_regular_file(dir / "index.html", ec))
    throw ApiError(404, "dashboard-not-installed",
                   "the dashboard's files are not in " + dir.string() +
                       " (install them, or point --web-dir or NBFLIP_WEB_DIR at web/)");
  return dir;
}

}  // namespace

fs::path dashboardDir(const DaemonConfig& config) {
  if (!config.webDir.empty()) return config.webDir;
  if (const char* env = std::getenv("NBFLIP_WEB_DIR"); env != nullptr && *env != '\0') return env;
  std::error_code ec;
  const fs::path exe = fs::read_symlink("/proc/self/exe", ec);
  return (exe.parent_path() / NBFLIP_WEB_DIR_FROM_BIN).lexically_normal();
}

void addPageSecurityHeaders(HttpResponse& res) {
  // blob: images are the previews the page fetched with its token; data: is none of ours.
  res.setHeader("Content-Security-Policy",
                "default-src 'self'; script-src 'self'; style-src 'self'; img-src 'self' blob:; "
                "connect-src 'self'; object-src 'none'; base-uri 'none'; form-action 'self'; "
                "frame-ancestors 'none'");
  res.setHeader("X-Content-Type-Options", "nosniff");
  res.setHeader("X-Frame-Options", "DENY");
  res.setHeader("Referrer-Policy", "no-referrer");
  res.setHeader("Cross-Origin-Opener-Policy", "same-origin");
}

bool isDashboardPath(const std::string& path) {
  return path == "/" || path.starts_with("/ui/");
}

void handleDashboardIndex(const ApiContext& ctx, const HttpRequest& req, HttpResponse& res) {
  sendFile(requireWebDir(ctx) / "index.html", req, res);
}

void handleDashboardFile(const ApiContext& ctx, const HttpRequest& req, HttpResponse& res) {
  const std::string relative = req.pathParam(1);
  constexpr std::string_view kBuiltin = "builtin/";
  if (relative.starts_with(kBuiltin)) {
    // The meshes shipped for builtin:NAME obstacles, from the data folder the solver reads.
    const std::string name = relative.substr(kBuiltin.size());
    if (!name.ends_with(".obj") || !isSafeSegment(name))
      throw ApiError(404, "not-found", "no builtin mesh '" + name.substr(0, 64) + "'");
    fs::path file;
    try {
      file = builtinMeshPath("builtin:" + name.substr(0, name.size() - 4));
    } catch (const std::exception& e) {
      throw ApiError(404, "not-found", e.what());
    }
    sendFile(file, req, res);
    return;
  }
  sendFile(resolveUnder(requireWebDir(ctx), relative), req, res);
}

}  // namespace nbflip::server
