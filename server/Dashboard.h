#pragma once
// The browser dashboard (web/): GET / and the files under /ui/, served from the installed web
// folder with the page security headers. The files hold no secret, so they are public even when
// the daemon needs a token; the page asks for the token and sends it on its own API calls.
#include <filesystem>
#include <string>

#include "server/HttpApi.h"
#include "server/HttpMessage.h"

namespace nbflip::server {

/// GET /: the dashboard's index.html.
void handleDashboardIndex(const ApiContext& ctx, const HttpRequest& req, HttpResponse& res);
/// GET /ui/{path}: a file of the web folder (or /ui/builtin/NAME.obj: a shipped mesh, which the
/// 3D view draws as an obstacle).
void handleDashboardFile(const ApiContext& ctx, const HttpRequest& req, HttpResponse& res);

/// The dashboard's own paths, which need no token.
bool isDashboardPath(const std::string& path);

/// Where the web folder is: --web-dir, else NBFLIP_WEB_DIR, else share/nbflip/web beside the
/// executable's folder (installed: PREFIX/share/nbflip/web; the build tree mirrors it).
std::filesystem::path dashboardDir(const DaemonConfig& config);

/// The security headers of every dashboard response: a Content-Security-Policy that allows only
/// the daemon's own scripts, styles and connections, no framing, no sniffing, no referrer.
void addPageSecurityHeaders(HttpResponse& res);

}  // namespace nbflip::server
