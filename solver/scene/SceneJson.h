#pragma once
// Scene JSON <-> Scene: parse, validate (every problem at once, each with its JSON pointer) and
// normalise (all defaults filled in). Used by `nbflip validate/run` and by nbflipd's POST /v1/jobs.
#include <memory>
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

/// Scene text read as JSON, the one way every reader (CLI, API, workers) reads it: a key that
/// appears twice is an error at its pointer, a number beyond the double range (1e400) is an error
/// at its pointer ("must be a finite number"), and nesting deeper than kMaxSceneDepth stops the
/// read (a scene is a few levels deep; deeper input only costs stack in later recursive passes).
struct SceneDocument {
  std::shared_ptr<const nlohmann::json> json;  ///< set when the whole text was read
  std::vector<SceneError> errors;
  /// The text is not JSON at all (syntax, or too deep): errors holds that one problem.
  bool malformed = false;
};
inline constexpr int kMaxSceneDepth = 32;
SceneDocument readSceneDocument(std::string_view text);

SceneParseResult parseScene(const nlohmann::json& doc, const SceneLimits& limits = {});
/// Reading's problems first, then the scene's (when the text could be read).
SceneParseResult parseScene(const SceneDocument& doc, const SceneLimits& limits = {});
/// parseScene(readSceneDocument(text)): malformed JSON is one error at pointer "" naming the
/// byte offset.
SceneParseResult parseSceneText(std::string_view text, const SceneLimits& limits = {});
/// The normalised document: every field, defaults filled in. parseScene(toJson(s)) == s.
nlohmann::json toJson(const Scene& scene);

/// Command-line overrides (docs/ARCHITECTURE.md section 2). frames sets duration = frames / fps.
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
