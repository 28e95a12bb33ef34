// api/scene.schema.json against the parser: the same keys at the same places, keys closed the
// same way, and the same defaults, so the schema users' editors check with cannot drift from
// what nbflip accepts.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdint>
#include <fstream>
#include <functional>
#include <limits>
#include <map>
#include <set>
#include <stdexcept>

#include <nlohmann/json.hpp>

#include "solver/scene/AcceptedKeys.h"
#include "solver/scene/SceneJson.h"

namespace nbflip {
namespace {

using Json = nlohmann::json;

Json loadSchema() {
  const std::string path = std::string(NBFLIP_SOURCE_DIR) + "/api/scene.schema.json";
  std::ifstream in(path);
  if (!in) throw std::runtime_error("cannot open " + path);
  return Json::parse(in);
}

/// RFC 6901 escaping of one key.
std::string escapeKey(const std::string& key) {
  std::string out;
  for (char c : key) {
    if (c == '~') {
      out += "~0";
    } else if (c == '/') {
      out += "~1";
    } else {
      out += c;
    }
  }
  return out;
}

struct SchemaFacts {
  std::set<std::string> keys;                      ///< every allowed property, "*" for array items
  std::map<std::string, Json> defaults;            ///< by key
  std::map<std::string, std::vector<Json>> nodes;  ///< the schemas that apply at each place
};

/// Walks the schema from node: every property it allows (not those set to `false`), as a pointer
/// pattern with "*" for array items, and the schemas that apply there. Follows $ref and the
/// combinators; an "if" only tests, so it is not followed.
void walkSchema(const Json& schema, const Json& node, const std::string& at, SchemaFacts& facts) {
  if (!node.is_object()) return;
  facts.nodes[at].push_back(node);
  if (node.contains("default")) facts.defaults[at] = node["default"];
  if (const auto ref = node.find("$ref"); ref != node.end()) {
    const std::string target = ref->get<std::string>();
    ASSERT_EQ(target.rfind("#/", 0), 0u) << "only local references: " << target;
    walkSchema(schema, schema.at(Json::json_pointer(target.substr(1))), at, facts);
  }
  if (const auto props = node.find("properties"); props != node.end()) {
    for (const auto& [key, sub] : props->items()) {
      if (sub.is_boolean() && !sub.get<bool>()) continue;
      const std::string child = at + "/" + escapeKey(key);
      facts.keys.insert(child);
      walkSchema(schema, sub, child, facts);
    }
  }
  if (const auto items = node.find("items"); items != node.end()) {
    walkSchema(schema, *items, at + "/*", facts);
  }
  for (const char* combinator : {"allOf", "anyOf", "oneOf"}) {
    if (const auto list = node.find(combinator); list != node.end()) {
      for (const auto& sub : *list)
        walkSchema(schema, sub, at, facts);
    }
  }
  for (const char* branch : {"then", "else"}) {
    if (const auto sub = node.find(branch); sub != node.end()) walkSchema(schema, *sub, at, facts);
  }
}

SchemaFacts schemaFacts() {
  const Json schema = loadSchema();
  SchemaFacts facts;
  walkSchema(schema, schema, "", facts);
  return facts;
}

/// A valid scene that uses every variant: each shape kind in each list, each motion type on
/// emitters and obstacles, and every nested object. The parser asks for an object's keys whether
/// they are present or not, so empty objects are enough.
Json everyVariantDoc() {
  Json doc = {{"domain", {{"min", {0, 0, 0}}, {"max", {1, 1, 1}}, {"boundary", Json::object()}}},
              {"time", {{"duration", 1}}},
              {"solver", {{"narrow_band", Json::object()}, {"pressure", Json::object()}}},
              {"output", Json::object()}};
  const Json shapes =
      Json::array({{{"shape", "box"},
                    {"min", {0, 0, 0}},
                    {"max", {0.5, 0.5, 0.5}},
                    {"transform", Json::object()}},
                   {{"shape", "sphere"},
                    {"center", {0.5, 0.5, 0.5}},
                    {"radius", 0.1},
                    {"transform", Json::object()}},
                   {{"shape", "mesh"}, {"mesh", "builtin:bunny"}, {"transform", Json::object()}}});
  const Json motions = Json::array({{{"type", "linear"}, {"velocity", {1, 0, 0}}},
                                    {{"type", "keyframes"}, {"keys", Json::array({{{"t", 0}}})}}});
  doc["fluids"] = shapes;
  for (const char* list : {"emitters", "obstacles"}) {
    doc[list] = shapes;
    doc[list][0]["motion"] = motions[0];
    doc[list][1]["motion"] = motions[1];
  }
  return doc;
}

TEST(SceneSchema, IsDraft2020_12) {
  const Json schema = loadSchema();
  EXPECT_EQ(schema.at("$schema"), "https://json-schema.org/draft/2020-12/schema");
  EXPECT_EQ(schema.at("type"), "object");
}

TEST(SceneSchema, AllowsExactlyTheKeysTheParserAccepts) {
  const Json doc = everyVariantDoc();
  const SceneParseResult parsed = parseScene(doc);
  ASSERT_TRUE(parsed.ok()) << parsed.errors.front().pointer << ": " << parsed.errors.front().reason;
  const std::set<std::string> parser = acceptedSceneKeys(doc);
  const std::set<std::string> schema = schemaFacts().keys;
  for (const auto& k : parser)
    EXPECT_TRUE(schema.count(k)) << k << " is accepted but not in the schema";
  for (const auto& k : schema)
    EXPECT_TRUE(parser.count(k)) << k << " is in the schema but not accepted";
  // The format has about 80 key places; a walk that found only a few would prove nothing.
  EXPECT_GT(parser.size(), 70u);
}

TEST(SceneSchema, EveryObjectRejectsUnknownKeys) {
  // Like the parser, an editor must flag a typo, so no object schema may stay open.
  std::size_t objects = 0;
  const std::function<void(const Json&, const std::string&)> visit = [&](const Json& node,
                                                                         const std::string& at) {
    if (node.is_object()) {
      const auto type = node.find("type");
      if (type != node.end() && *type == "object") {
        ++objects;
        const bool closed = node.value("additionalProperties", true) == false ||
                            node.value("unevaluatedProperties", true) == false;
        EXPECT_TRUE(closed) << "schema at " << at << " allows unknown keys";
      }
      for (const auto& [key, sub] : node.items())
        visit(sub, at + "/" + escapeKey(key));
    } else if (node.is_array()) {
      for (std::size_t i = 0; i < node.size(); ++i)
        visit(node[i], at + "/" + std::to_string(i));
    }
  };
  visit(loadSchema(), "");
  EXPECT_GE(objects, 12u);
}

/// The values at pattern ("*" = every array element) in doc, with their concrete pointers.
void expand(const Json& node, const std::vector<std::string>& tokens, std::size_t i,
            const std::string& at, std::vector<std::pair<std::string, Json>>& out) {
  if (i == tokens.size()) {
    out.emplace_back(at, node);
    return;
  }
  if (tokens[i] == "*") {
    if (!node.is_array()) return;
    for (std::size_t k = 0; k < node.size(); ++k) {
      expand(node[k], tokens, i + 1, at + "/" + std::to_string(k), out);
    }
  } else if (node.is_object()) {
    const std::string key = Json::json_pointer("/" + tokens[i]).back();
    if (node.contains(key)) expand(node[key], tokens, i + 1, at + "/" + tokens[i], out);
  }
}

std::vector<std::string> split(const std::string& pattern) {
  std::vector<std::string> tokens;
  std::size_t start = 1;
  while (start <= pattern.size()) {
    const std::size_t end = std::min(pattern.find('/', start), pattern.size());
    tokens.push_back(pattern.substr(start, end - start));
    start = end + 1;
  }
  return tokens;
}

TEST(SceneSchema, DefaultsAreTheParsersDefaults) {
  // Each document leaves settings out; the normalised document then shows the parser's default,
  // which must be the schema's. Three documents, so every default is left out by one of them.
  Json emittersOnly = everyVariantDoc();
  emittersOnly.erase("fluids");
  Json minimal = everyVariantDoc();
  minimal.erase("emitters");
  minimal.erase("obstacles");
  const std::vector<Json> sparse = {everyVariantDoc(), emittersOnly, minimal};

  const SchemaFacts facts = schemaFacts();
  std::map<std::string, int> compared;
  for (const Json& doc : sparse) {
    const SceneParseResult r = parseScene(doc);
    ASSERT_TRUE(r.ok()) << r.errors.front().pointer << ": " << r.errors.front().reason;
    const Json normalised = toJson(*r.scene);
    for (const auto& [pattern, value] : facts.defaults) {
      std::vector<std::pair<std::string, Json>> places;
      expand(normalised, split(pattern), 0, "", places);
      for (const auto& [pointer, actual] : places) {
        if (doc.contains(Json::json_pointer(pointer))) continue;  // given, not defaulted
        EXPECT_EQ(actual, value) << "default of " << pointer;
        ++compared[pattern];
      }
    }
  }
  for (const auto& [pattern, value] : facts.defaults) {
    EXPECT_GT(compared[pattern], 0) << "the default of " << pattern << " was never compared";
  }
  EXPECT_GT(facts.defaults.size(), 30u);
}

/// Concrete pointers for pattern in doc: "*" runs over the elements present, and the last key
/// may be absent.
std::vector<std::string> placesFor(const Json& doc, const std::string& pattern) {
  const std::size_t cut = pattern.rfind('/');
  std::vector<std::pair<std::string, Json>> parents;
  if (cut == 0) {
    parents.emplace_back("", doc);
  } else {
    expand(doc, split(pattern.substr(0, cut)), 0, "", parents);
  }
  std::vector<std::string> out;
  for (const auto& [pointer, node] : parents) {
    if (node.is_object()) out.push_back(pointer + pattern.substr(cut));
  }
  return out;
}

/// Whether the parser, given value at pointer `at` of base, reports a problem exactly there.
/// Judged by the pointer, not by the whole document: a bound at its edge may trip a rule between
/// fields (a box's min at the coordinate bound is not below its max), which is reported elsewhere.
/// With a suffix ("/2": the probed element of a vector) only a problem there counts, and one at
/// `at` only when the key does not belong there at all (a rule between fields, such as a box's
/// min below its max, is no verdict on the element).
bool refusedAt(const Json& base, const std::string& at, const Json& value,
               const SceneLimits& limits, const std::string& suffix = "") {
  Json doc = base;
  doc[Json::json_pointer(at)] = value;
  for (const SceneError& e : parseScene(doc, limits).errors) {
    if (suffix.empty() ? e.pointer == at
                       : e.pointer == at + suffix ||
                             (e.pointer == at && e.reason.starts_with("does not belong")))
      return true;
  }
  return false;
}

TEST(SceneSchema, BoundsAndEnumsAreTheParsers) {
  // A base where no other rule binds first: duration 1000 s at 1000 fps leaves at least one
  // frame at both ends of either; width 20 and combination 1 let each band reach its bounds; an
  // explicit emitter end lets start reach its bound.
  Json base = everyVariantDoc();
  base["time"] = {{"duration", 1000}, {"fps", 1000}};
  base["solver"]["narrow_band"] = {{"width", 20}, {"combination", 1}};
  for (auto& e : base["emitters"])
    e["end"] = 100000;
  SceneLimits roomy;
  roomy.maxCells = 1e30;
  roomy.maxFrames = std::numeric_limits<int>::max();
  ASSERT_TRUE(parseScene(base, roomy).ok());

  const SchemaFacts facts = schemaFacts();
  int probes = 0, elementProbes = 0;
  // places: concrete pointers of the value; `wrap` turns the probed number into what is stored
  // there (itself, or a vector holding it as its last element).
  const auto probe = [&](const std::string& pattern, const std::vector<std::string>& places,
                         const std::function<Json(const std::string&, const Json&)>& wrap,
                         const std::string& suffix, const Json& inside, const Json& outside) {
    int accepted = 0, refused = 0;
    for (const auto& place : places) {
      // A shape- or motion-specific key belongs only to elements of its own kind.
      const bool belongs = !refusedAt(base, place, wrap(place, inside), roomy, suffix);
      accepted += belongs ? 1 : 0;
      refused += refusedAt(base, place, wrap(place, outside), roomy, suffix) ? 1 : 0;
      // An element's problem is reported at the element.
      if (belongs && !suffix.empty()) {
        Json doc = base;
        doc[Json::json_pointer(place)] = wrap(place, outside);
        bool named = false;
        for (const SceneError& e : parseScene(doc, roomy).errors)
          named = named || e.pointer == place + suffix;
        EXPECT_TRUE(named) << place + suffix << " = " << outside.dump() << " not named";
      }
    }
    EXPECT_GT(accepted, 0) << pattern << " = " << inside.dump()
                           << " is valid by the schema but refused";
    EXPECT_EQ(refused, static_cast<int>(places.size()))
        << pattern << " = " << outside.dump() << " is invalid by the schema but accepted";
    ++probes;
  };
  const auto asIs = [](const std::string&, const Json& v) { return v; };
  for (const auto& [pattern, nodes] : facts.nodes) {
    // A scalar key, or the elements of a vector key ("/gravity/*").
    const bool element = pattern.size() > 2 && pattern.ends_with("/*") &&
                         facts.keys.count(pattern.substr(0, pattern.size() - 2)) != 0;
    if (facts.keys.count(pattern) == 0 && !element) continue;
    std::vector<std::string> places;
    std::function<Json(const std::string&, const Json&)> wrap = asIs;
    std::string suffix;
    if (element) {
      places = placesFor(base, pattern.substr(0, pattern.size() - 2));
      // The vector already there (or zeros) with the probed number as its last element.
      wrap = [&base](const std::string& place, const Json& x) {
        const Json::json_pointer ptr(place);
        Json v = base.contains(ptr) && base[ptr].is_array() ? base[ptr] : Json{0, 0, 0};
        v[2] = x;
        return v;
      };
      suffix = "/2";
    } else {
      places = placesFor(base, pattern);
    }
    bool integer = false;
    for (const auto& node : nodes)
      integer = integer || node.value("type", "") == "integer";
    // Relative steps for bounds far from 1 (1e5 + 1e-3 is still 1e5 to a double's printing).
    const auto step = [integer](double m) {
      return integer ? 1.0 : std::max(1e-3, 1e-6 * std::fabs(m));
    };
    const auto number = [integer](double x) {
      return integer ? Json(static_cast<std::int64_t>(x)) : Json(x);
    };
    const auto check = [&](const Json& inside, const Json& outside) {
      probe(pattern, places, wrap, suffix, inside, outside);
      if (element) ++elementProbes;
    };
    for (const auto& node : nodes) {
      if (node.contains("minimum")) {
        const double m = node["minimum"];
        // A positive minimum near 0 (a scale's 1e-6): the number below it stays positive.
        const double below = m > 0 && m < 1e-3 ? m / 2 : m - step(m);
        check(number(m), number(below));
      }
      if (node.contains("exclusiveMinimum")) {
        const double m = node["exclusiveMinimum"];
        check(number(m + step(m)), number(m));
      }
      if (node.contains("maximum")) {
        const double m = node["maximum"];
        check(number(m), number(m + step(m)));
      }
      if (node.contains("exclusiveMaximum")) {
        const double m = node["exclusiveMaximum"];
        check(number(m - step(m)), number(m));
      }
      if (node.contains("minLength")) {
        const std::size_t n = node["minLength"];
        check(std::string(n, 'a'), std::string(n - 1, 'a'));
      }
      if (node.contains("maxLength")) {
        const std::size_t n = node["maxLength"];
        check(std::string(n, 'a'), std::string(n + 1, 'a'));
      }
      if (node.contains("enum")) {
        for (const auto& value : node["enum"])
          check(value, "x" + value.get<std::string>());
      }
    }
  }
  EXPECT_GT(probes, 60);
  // Every vector the solver reads is bounded: positions, velocities, angles, gravity, scale.
  EXPECT_GE(elementProbes, 2 * 12);
}

}  // namespace
}  // namespace nbflip
