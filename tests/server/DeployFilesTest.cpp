// deploy/compose.yaml and deploy/kubernetes/ start nbflipd with flags and environment
// variables: they must be ones nbflipd knows, or a renamed flag breaks every farm silently.
#include <gtest/gtest.h>

#include <map>
#include <regex>
#include <set>
#include <sstream>

#include "ServerTestSupport.h"
#include "server/DaemonConfig.h"

namespace nbflip::server::test {
namespace {

const std::filesystem::path kDeploy = std::filesystem::path(NBFLIP_SOURCE_DIR) / "deploy";

/// Each "--flag", "value" pair of a command line written as a YAML list.
std::map<std::string, std::string> flagsIn(const std::string& text) {
  std::map<std::string, std::string> found;
  const std::regex re(R"re("(--[a-z-]+)",\s*"([^"]*)")re");
  for (auto it = std::sregex_iterator(text.begin(), text.end(), re); it != std::sregex_iterator();
       ++it)
    found[(*it)[1]] = (*it)[2];
  return found;
}

TEST(DeployFiles, PassOnlyFlagsAndVariablesNbflipdKnows) {
  for (const auto& file : {kDeploy / "compose.yaml", kDeploy / "kubernetes" / "deployment.yaml"}) {
    const std::string text = readFile(file);
    ASSERT_FALSE(text.empty()) << file;
    const auto flags = flagsIn(text);
    EXPECT_TRUE(flags.count("--node-name")) << file;
    for (auto [flag, value] : flags) {
      // Kubernetes fills in $(POD_NAME), a pod's name (lower-case letters, digits, '-').
      if (value == "$(POD_NAME)") value = "nbflip-5d8f7c9b4-x2kq7";
      const DaemonArgs parsed = parseDaemonArgs({flag, value}, nullptr);
      EXPECT_TRUE(parsed.config) << file << ": nbflipd refuses " << flag << " " << value;
    }
    // The store URL and the token come from the environment nbflipd reads.
    EXPECT_NE(text.find("NBFLIP_STORE"), std::string::npos) << file;
    EXPECT_NE(text.find("NBFLIP_TOKEN"), std::string::npos) << file;
  }
  const DaemonArgs fromEnv = [] {
    ::setenv("NBFLIP_STORE", "postgresql://u@db/nbflip", 1);
    DaemonArgs a = parseDaemonArgs({}, nullptr);
    ::unsetenv("NBFLIP_STORE");
    return a;
  }();
  ASSERT_TRUE(fromEnv.config);
  EXPECT_EQ(fromEnv.config->store, "postgresql://u@db/nbflip");
  EXPECT_FALSE(parseDaemonArgs({"--store", "mysql://db"}, nullptr).config);
  EXPECT_FALSE(parseDaemonArgs({"--node-name", "a b"}, nullptr).config);
  // The shared volume and the replicas of the Kubernetes manifests.
  EXPECT_NE(readFile(kDeploy / "kubernetes" / "pvc.yaml").find("ReadWriteMany"), std::string::npos);
  EXPECT_NE(readFile(kDeploy / "kubernetes" / "kustomization.yaml").find("deployment.yaml"),
            std::string::npos);
}

/// The top-level service names of a compose file (two-space keys under "services:").
std::set<std::string> servicesIn(const std::string& text) {
  std::set<std::string> names;
  const auto start = text.find("\nservices:\n");
  if (start == std::string::npos) return names;
  const std::regex key(R"(^  ([A-Za-z0-9_.-]+):)");
  std::istringstream lines(text.substr(start + 11));
  for (std::string line; std::getline(lines, line);) {
    if (!line.empty() && line[0] != ' ' && line[0] != '#') break;  // the next top-level key
    std::smatch m;
    if (std::regex_search(line, m, key)) names.insert(m[1]);
  }
  return names;
}

// A plain (unquoted) YAML value may not hold ": ": the parser takes it for a nested mapping and
// refuses the whole file, which is how compose.yaml once could not be started by any tool.
TEST(DeployFiles, PlainValuesHoldNoColonSpace) {
  const std::regex entry(R"(^\s*(?:- )?[A-Za-z0-9_.$()/-]+:\s+(.*)$)");
  for (const auto& file :
       {kDeploy / "compose.yaml", kDeploy / "compose.local.yaml",
        kDeploy / "kubernetes" / "deployment.yaml", kDeploy / "kubernetes" / "secret.yaml",
        kDeploy / "kubernetes" / "pvc.yaml", kDeploy / "kubernetes" / "service.yaml"}) {
    const std::string text = readFile(file);
    ASSERT_FALSE(text.empty()) << file;
    std::istringstream lines(text);
    int number = 0;
    for (std::string line; std::getline(lines, line);) {
      ++number;
      std::smatch m;
      if (line.find_first_not_of(' ') == line.find('#') || !std::regex_match(line, m, entry))
        continue;
      std::string value = m[1];
      if (const auto comment = value.find(" #"); comment != std::string::npos)
        value.resize(comment);
      if (value.empty() || std::string("\"'[{&*|>").find(value[0]) != std::string::npos) continue;
      EXPECT_EQ(value.find(": "), std::string::npos)
          << file << ":" << number << ": quote this value: " << line;
    }
  }
}

// compose.local.yaml only adds to compose.yaml's services: a service it names that compose.yaml
// lacks would be a half-defined container (no image, no command) instead of an override.
TEST(DeployFiles, LocalOverrideNamesOnlyComposeServices) {
  const auto base = servicesIn(readFile(kDeploy / "compose.yaml"));
  const auto local = servicesIn(readFile(kDeploy / "compose.local.yaml"));
  EXPECT_EQ(base, (std::set<std::string>{"db", "node1", "node2"}));
  EXPECT_EQ(local, base);
}

}  // namespace
}  // namespace nbflip::server::test
