// Fuzz target: the one scene parser (readSceneDocument + parseScene, what nbflip validate/run and
// POST /v1/jobs read scenes with). Properties: it never throws; every problem names a JSON
// pointer and a reason; an accepted scene normalises to a document that parses back to the same
// normal form (parseScene(toJson(s)) == s, docs/ARCHITECTURE.md section 3).
#include <cstdint>
#include <string>

#include <nlohmann/json.hpp>

#include "fuzz/FuzzSupport.h"
#include "solver/scene/SceneJson.h"

using namespace nbflip;

namespace {

void checkErrors(const std::vector<SceneError>& errors) {
  for (const SceneError& e : errors) {
    fuzz::check(e.pointer.empty() || e.pointer.front() == '/',
                "error pointer '" + e.pointer + "' is not a JSON pointer");
    fuzz::check(!e.reason.empty(), "error at '" + e.pointer + "' has no reason");
  }
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const SceneParseResult result = parseSceneText(fuzz::bytes(data, size));
  fuzz::check(result.ok() == result.scene.has_value(), "a scene is set exactly when ok()");
  checkErrors(result.errors);
  if (!result.ok()) return 0;

  const nlohmann::json normal = toJson(*result.scene);
  const std::string text = normal.dump();
  const SceneParseResult again = parseSceneText(text);
  if (!again.ok())
    fuzz::fail("the normalised scene does not parse back: " + again.errors.front().pointer + " " +
               again.errors.front().reason + "\n" + text);
  fuzz::check(toJson(*again.scene) == normal, "the normal form changed on a second pass:\n" + text);
  return 0;
}
