#pragma once
// Private to solver/scene: reads one JSON object of a scene document, collecting every problem
// (with its RFC 6901 pointer) instead of stopping at the first. The keys the parser asks for are
// exactly the keys it accepts; finish() reports any other key present, so a typo can never fall
// back silently to a default (docs/ARCHITECTURE.md section 3).
#include <algorithm>
#include <cstdint>
#include <limits>
#include <optional>
#include <set>
#include <string>
#include <string_view>
#include <vector>

#include <nlohmann/json.hpp>

#include "solver/grid/Vec.h"
#include "solver/scene/SceneJson.h"

namespace nbflip::scenejson {

using Json = nlohmann::json;
using Pointer = Json::json_pointer;

enum class Presence { Optional, Required };

/// Where the problems of one document go while it is read.
struct Diagnostics {
  std::vector<SceneError> errors;
  /// When set, every key the parser asks for, as a pointer with array indices replaced by "*".
  std::set<std::string>* acceptedKeys = nullptr;

  void fail(const Pointer& at, std::string reason);
};

/// An interval of allowed numbers; an open end excludes its bound.
struct Bounds {
  double lo = -std::numeric_limits<double>::infinity();
  double hi = std::numeric_limits<double>::infinity();
  bool loOpen = false;
  bool hiOpen = false;

  static Bounds closed(double lo, double hi) { return {lo, hi, false, false}; }
  static Bounds atLeast(double lo) { return {lo, std::numeric_limits<double>::infinity()}; }
  static Bounds above(double lo) {
    return {lo, std::numeric_limits<double>::infinity(), true, false};
  }
  static Bounds aboveUpTo(double lo, double hi) { return {lo, hi, true, false}; }
  static Bounds open(double lo, double hi) { return {lo, hi, true, true}; }

  bool contains(double x) const;
  /// "must be an integer between 4 and 1024", "must be a number greater than 0".
  std::string requirement(bool integer) const;
};

/// Shortest text that reads back as x ("4", "0.97", "1e-06").
std::string formatNumber(double x);
/// "an array", "a string", "null": the JSON type of v, for "got ..." messages.
std::string describeType(const Json& v);
/// The candidate closest to word by edit distance, if it is close enough to be a likely typo.
std::optional<std::string> closestMatch(std::string_view word,
                                        const std::vector<std::string>& candidates);
/// "\"a\", \"b\" or \"c\"".
std::string quotedAlternatives(const std::vector<std::string>& names);

/// A string value of an enumerated setting and what it means.
template <class E>
struct Choice {
  std::string_view name;
  E value;
};

template <class E, std::size_t N>
std::string_view nameOf(const Choice<E> (&options)[N], E value) {
  for (const auto& o : options) {
    if (o.value == value) return o.name;
  }
  return {};
}

// Readers of a value whose place is already known (an array element, a key's value). Each
// returns nothing after reporting the problem at `at`.
std::optional<double> readNumber(Diagnostics& diag, const Json& v, const Pointer& at,
                                 const Bounds& bounds = {});
std::optional<std::int64_t> readInteger(Diagnostics& diag, const Json& v, const Pointer& at,
                                        const Bounds& bounds);
/// Three numbers, each within elementBounds.
std::optional<Vec3d> readVec3(Diagnostics& diag, const Json& v, const Pointer& at,
                              const Bounds& elementBounds = {});
bool isObject(Diagnostics& diag, const Json& v, const Pointer& at);

class ObjectReader {
 public:
  /// `value` must be a JSON object (check with isObject()).
  ObjectReader(Diagnostics& diag, const Json& value, Pointer at);

  const Pointer& pointer() const { return at_; }
  Pointer at(std::string_view key) const { return at_ / std::string(key); }
  Diagnostics& diagnostics() { return *diag_; }
  bool has(std::string_view key) const { return value_->contains(key); }

  /// The value under key, or nullptr; either way the key is accepted here. With
  /// Presence::Required a missing key is reported.
  const Json* find(std::string_view key, Presence presence = Presence::Optional);
  /// A key that may be present but does not belong here: reports reason (when non-empty) in
  /// place of "unknown key", and finish() stays silent about it.
  void reject(std::string_view key, const std::string& reason);

  // Typed reads: false exactly when a problem was reported (`out` is then unchanged); an absent
  // optional key keeps `out` (its default) and returns true.
  bool number(std::string_view key, double& out, const Bounds& bounds = {},
              Presence presence = Presence::Optional);
  template <class Int>
  bool integer(std::string_view key, Int& out, Bounds bounds,
               Presence presence = Presence::Optional);
  bool boolean(std::string_view key, bool& out);
  /// Three numbers, each within elementBounds (reported at its index: "/gravity/1").
  bool vec3(std::string_view key, Vec3d& out, const Bounds& elementBounds = {},
            Presence presence = Presence::Optional);
  bool string(std::string_view key, std::string& out, Presence presence = Presence::Optional);
  template <class E, std::size_t N>
  bool choice(std::string_view key, E& out, const Choice<E> (&options)[N],
              Presence presence = Presence::Optional);
  std::optional<ObjectReader> object(std::string_view key, Presence presence = Presence::Optional);
  /// The array under key for the caller to read element by element; nullptr if absent or not
  /// an array (reported).
  const Json* array(std::string_view key, Presence presence = Presence::Optional);

  /// Reports every key present that was neither read nor rejected. Call after all reads.
  void finish();

 private:
  /// index is left empty when the key is absent.
  bool chooseName(std::string_view key, const std::vector<std::string>& names,
                  std::optional<std::size_t>& index, Presence presence);

  Diagnostics* diag_;
  const Json* value_;
  Pointer at_;
  std::vector<std::string> accepted_;  ///< in the order asked, for "allowed here: ..." messages
  std::set<std::string, std::less<>> handled_;
};

template <class Int>
bool ObjectReader::integer(std::string_view key, Int& out, Bounds bounds, Presence presence) {
  const Json* v = find(key, presence);
  if (v == nullptr) return presence == Presence::Optional;
  auto x = readInteger(*diag_, *v, at(key), bounds);
  // Past the field's type even where the setting has no bound of its own.
  Bounds storable = bounds;
  storable.lo = std::max(bounds.lo, static_cast<double>(std::numeric_limits<Int>::min()));
  storable.hi = std::min(bounds.hi, static_cast<double>(std::numeric_limits<Int>::max()));
  if (x && !storable.contains(static_cast<double>(*x)))
    x = readInteger(*diag_, *v, at(key), storable);
  if (!x) return false;
  out = static_cast<Int>(*x);
  return true;
}

template <class E, std::size_t N>
bool ObjectReader::choice(std::string_view key, E& out, const Choice<E> (&options)[N],
                          Presence presence) {
  std::vector<std::string> names;
  for (const auto& o : options)
    names.emplace_back(o.name);
  std::optional<std::size_t> index;
  if (!chooseName(key, names, index, presence)) return false;
  if (index) out = options[*index].value;
  return true;
}

}  // namespace nbflip::scenejson
