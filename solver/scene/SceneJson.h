#pragma once
// Scene JSON <-> Scene: parse, validate (every problem at once, each with its JSON pointer) and
// normalise (all defaults filled in). Used by `nbflip validate/run` and by nbflipd's POST /v1/jobs.
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include <nlohmann/json_fwd.hpp>

#include "solver/scene/Scene.h"

namespace nbflip {

/// One validation problem: RFC 6901 pointer into the submitted document ("" = the document) and
/// a sentence a person can act on, e.g. {"/domain/resolution", "must be an integer >= 4"}.
struct SceneError {
  std::string pointer;
  std::string reason;
};

struct SceneParseResult {
  std::optional<Scene> scene;  ///< set only when errors is empty
  std::vector<SceneError> errors;
  bool ok() const { return errors.empty(); }
};

/// Hard limits no scene may exceed (a server may impose tighter ones on top).
struct SceneLimits {
  int maxResolution = 1024;
  double maxCells = 2.0e8;  ///< cells of the whole grid
  int maxFrames = 100000;
};

SceneParseResult parseScene(const nlohmann::json& doc, const SceneLimits& limits = {});
/// As parseScene, and malformed JSON is one error at pointer "" naming the byte offset.
SceneParseResult parseSceneText(std::string_view text, const SceneLimits& limits = {});
/// The normalised document: every field, defaults filled in. parseScene(toJson(s)) == s.
nlohmann::json toJson(const Scene& scene);

/// Command-line overrides (DESIGN section 2). frames sets duration = frames / fps.
struct SceneOverrides {
  std::optional<int> frames;
  std::optional<Method> method;
  std::optional<int> resolution;
};
/// Applies the overrides; returns the errors (pointer names the overridden field).
std::vector<SceneError> applyOverrides(Scene& scene, const SceneOverrides& o,
                                       const SceneLimits& limits = {});

std::optional<Method> parseMethod(std::string_view s);

}  // namespace nbflip
