// deploy/compose.yaml and deploy/kubernetes/ start nbflipd with flags and environment
// variables: they must be ones nbflipd knows, or a renamed flag breaks every farm silently.
#include <gtest/gtest.h>

#include <map>
#include <regex>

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

}  // namespace
}  // namespace nbflip::server::test
