// api/openapi.yaml is the truth about the routes: every route the server registers must be
// documented there with its method, and the document must not list routes the server lacks.
#include <gtest/gtest.h>

#include <fstream>
#include <regex>
#include <set>
#include <string>

#include "server/HttpApi.h"

namespace nbflip::server {
namespace {

/// The (method, path) pairs under `paths:`. The document keeps the usual two-space layout:
/// a path at indent 2, its operations at indent 4; this reads exactly that subset of YAML.
std::set<std::pair<std::string, std::string>> documentedRoutes(const std::string& file) {
  std::ifstream in(file);
  EXPECT_TRUE(in.is_open()) << file;
  const std::regex pathLine(R"(^  (/[^:\s]*):\s*$)");
  const std::regex methodLine(R"(^    (get|put|post|delete|patch|head|options):\s*$)");
  std::set<std::pair<std::string, std::string>> routes;
  std::string line;
  std::string currentPath;
  bool inPaths = false;
  std::smatch m;
  while (std::getline(in, line)) {
    if (!line.empty() && line[0] != ' ' && line[0] != '#') {
      inPaths = line.rfind("paths:", 0) == 0;
      currentPath.clear();
      continue;
    }
    if (!inPaths) continue;
    if (std::regex_match(line, m, pathLine)) {
      currentPath = m[1];
    } else if (!currentPath.empty() && std::regex_match(line, m, methodLine)) {
      routes.insert({m[1], currentPath});
    }
  }
  return routes;
}

TEST(OpenApi, DocumentsExactlyTheServedRoutes) {
  const auto documented = documentedRoutes(std::string(NBFLIP_SOURCE_DIR) + "/api/openapi.yaml");
  std::set<std::pair<std::string, std::string>> served;
  for (const RouteSpec& r : apiRoutes())
    served.insert({r.method, r.path});
  EXPECT_EQ(served.size(), 15u);
  for (const auto& [method, path] : served)
    EXPECT_TRUE(documented.count({method, path})) << method << " " << path << " is not documented";
  for (const auto& [method, path] : documented)
    EXPECT_TRUE(served.count({method, path})) << method << " " << path << " is not served";
}

TEST(OpenApi, DocumentsTheContractRoutesOfTheDesign) {
  // The route table of docs/ARCHITECTURE.md section 5, verbatim.
  const std::set<std::pair<std::string, std::string>> contract = {
      {"get", "/healthz"},
      {"post", "/v1/jobs"},
      {"get", "/v1/jobs"},
      {"get", "/v1/jobs/{id}"},
      {"get", "/v1/jobs/{id}/events"},
      {"get", "/v1/jobs/{id}/stats"},
      {"get", "/v1/jobs/{id}/frames"},
      {"get", "/v1/jobs/{id}/frames/{n}/{file}"},
      {"post", "/v1/jobs/{id}/cancel"},
      {"delete", "/v1/jobs/{id}"},
      {"get", "/metrics"}};
  const auto documented = documentedRoutes(std::string(NBFLIP_SOURCE_DIR) + "/api/openapi.yaml");
  for (const auto& route : contract)
    EXPECT_TRUE(documented.count(route)) << route.second;
}

}  // namespace
}  // namespace nbflip::server
