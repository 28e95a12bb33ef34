#pragma once
// Private to solver/scene and its tests: which keys the parser accepts, so the JSON Schema in
// api/scene.schema.json can be checked against the parser itself and the two cannot drift apart.
#include <set>
#include <string>

#include <nlohmann/json_fwd.hpp>

namespace nbflip {

/// Every key parseScene asks for while reading doc, as a JSON pointer with array indices written
/// "*" ("/fluids/*/radius"). Shape- and motion-specific keys appear only for the variants doc
/// uses, so pass a document that uses every variant to get the whole format.
std::set<std::string> acceptedSceneKeys(const nlohmann::json& doc);

}  // namespace nbflip
