#pragma once
// What the benchmark programs share: the example scenes of the source tree, loaded and set to a
// method and resolution, with the builtin meshes located as the CLI would.
#include <cstring>
#include <fstream>
#include <sstream>
#include <stdexcept>
#include <string>
#include <vector>

#include "solver/shapes/Shape.h"
#include "solver/scene/Scene.h"
#include "solver/scene/SceneJson.h"

namespace nbflip::bench {

/// client_examples/scenes/<name>.json of the source tree.
inline std::string examplePath(const std::string& name) {
  return std::string(NBFLIP_SOURCE_DIR) + "/client_examples/scenes/" + name + ".json";
}

/// Parses a scene file. Throws std::runtime_error naming the file and every problem found.
inline Scene loadScene(const std::string& path) {
  std::ifstream in(path);
  if (!in) throw std::runtime_error(path + ": cannot open the scene file");
  std::stringstream text;
  text << in.rdbuf();
  SceneParseResult parsed = parseSceneText(text.str());
  if (!parsed.ok()) {
    std::string message = path + ": invalid scene";
    for (const auto& e : parsed.errors)
      message += "\n  " + e.pointer + ": " + e.reason;
    throw std::runtime_error(message);
  }
  return *parsed.scene;
}

/// Shape options that resolve "builtin:" mesh names to the shipped data/ files.
inline ShapeBuildOptions builtinShapes() {
  ShapeBuildOptions opt;
  opt.locator = [](const std::string& n) { return builtinMeshPath(n); };
  return opt;
}

/// The example scene `name` run with `method` at `resolution` cells along the longest side.
inline Scene exampleScene(const std::string& name, Method method, int resolution) {
  Scene scene = loadScene(examplePath(name));
  scene.solver.method = method;
  scene.domain.resolution = resolution;
  return scene;
}

/// Removes --nbflip_resolutions=N[,N...] from argv (before Google Benchmark parses the rest) and
/// returns its list, or `defaults` when the flag is absent. Throws std::invalid_argument naming
/// the flag when an entry is not a whole number of cells >= 4.
inline std::vector<int> takeResolutions(int& argc, char** argv, std::vector<int> defaults) {
  static constexpr char kFlag[] = "--nbflip_resolutions=";
  std::vector<int> out;
  bool given = false;
  int kept = 1;
  for (int a = 1; a < argc; ++a) {
    if (std::strncmp(argv[a], kFlag, sizeof(kFlag) - 1) != 0) {
      argv[kept++] = argv[a];
      continue;
    }
    given = true;
    std::stringstream list(argv[a] + sizeof(kFlag) - 1);
    std::string item;
    while (std::getline(list, item, ',')) {
      std::size_t used = 0;
      int n = 0;
      try {
        n = std::stoi(item, &used);
      } catch (const std::exception&) {
        used = 0;
      }
      if (used != item.size() || item.empty() || n < 4)
        throw std::invalid_argument(std::string(kFlag) + " entry '" + item +
                                    "' is not a whole number of cells >= 4");
      out.push_back(n);
    }
  }
  argc = kept;
  argv[argc] = nullptr;
  if (given && out.empty())
    throw std::invalid_argument(std::string(kFlag) + " lists no resolution");
  return given ? out : defaults;
}

}  // namespace nbflip::bench
