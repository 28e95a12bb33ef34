#include "solver/scene/ObjectReader.h"

#include <algorithm>
#include <cctype>
#include <cmath>

namespace nbflip::scenejson {

namespace {

/// "/fluids/0/radius" -> "/fluids/*/radius": the place of a key independent of array indices.
/// No key of the scene format is made of digits, so every all-digit token is an index.
std::string keyPattern(const Pointer& p) {
  const std::string s = p.to_string();
  std::string out;
  std::size_t i = 0;
  while (i < s.size()) {
    const std::size_t next = std::min(s.find('/', i + 1), s.size());
    const std::string token = s.substr(i + 1, next - i - 1);
    const bool index = !token.empty() && std::all_of(token.begin(), token.end(),
                                                     [](char c) { return c >= '0' && c <= '9'; });
    out += '/';
    out += index ? std::string("*") : token;
    i = next;
  }
  return out;
}

/// Optimal-string-alignment distance: Levenshtein plus adjacent transpositions, the commonest
/// typing slip ("resoultion").
std::size_t editDistance(std::string_view a, std::string_view b) {
  const std::size_t n = a.size(), m = b.size();
  std::vector<std::vector<std::size_t>> d(n + 1, std::vector<std::size_t>(m + 1));
  for (std::size_t i = 0; i <= n; ++i)
    d[i][0] = i;
  for (std::size_t j = 0; j <= m; ++j)
    d[0][j] = j;
  for (std::size_t i = 1; i <= n; ++i) {
    for (std::size_t j = 1; j <= m; ++j) {
      const std::size_t cost = a[i - 1] == b[j - 1] ? 0 : 1;
      d[i][j] = std::min({d[i - 1][j] + 1, d[i][j - 1] + 1, d[i - 1][j - 1] + cost});
      if (i > 1 && j > 1 && a[i - 1] == b[j - 2] && a[i - 2] == b[j - 1]) {
        d[i][j] = std::min(d[i][j], d[i - 2][j - 2] + 1);
      }
    }
  }
  return d[n][m];
}

std::string lowercase(std::string_view s) {
  std::string out(s);
  std::transform(out.begin(), out.end(), out.begin(),
                 [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  return out;
}

/// At most 40 bytes of a submitted string, cut at a character boundary: a reason echoes what
/// was sent, and must stay short and valid UTF-8 (nlohmann refuses to dump invalid UTF-8).
std::string excerpt(const std::string& s) {
  constexpr std::size_t kMax = 40;
  if (s.size() <= kMax) return s;
  std::size_t cut = kMax;
  while (cut > 0 && (static_cast<unsigned char>(s[cut]) & 0xC0) == 0x80)
    --cut;
  return s.substr(0, cut) + "...";
}

}  // namespace

void Diagnostics::fail(const Pointer& at, std::string reason) {
  errors.push_back({at.to_string(), std::move(reason)});
}

bool Bounds::contains(double x) const {
  const bool aboveLo = loOpen ? x > lo : x >= lo;
  const bool belowHi = hiOpen ? x < hi : x <= hi;
  return aboveLo && belowHi;
}

std::string Bounds::requirement(bool integer) const {
  std::string text = integer ? "must be an integer" : "must be a number";
  const bool hasLo = std::isfinite(lo), hasHi = std::isfinite(hi);
  if (hasLo && hasHi && !loOpen && !hiOpen) {
    return text + " between " + formatNumber(lo) + " and " + formatNumber(hi);
  }
  if (hasLo) text += (loOpen ? " greater than " : " of at least ") + formatNumber(lo);
  if (hasLo && hasHi) text += " and";
  if (hasHi) text += (hiOpen ? " less than " : " at most ") + formatNumber(hi);
  return text;
}

std::string formatNumber(double x) {
  if (std::isfinite(x) && x == std::floor(x) && std::fabs(x) < 1e15) {
    return std::to_string(static_cast<long long>(x));
  }
  if (std::isnan(x)) return "nan";
  if (std::isinf(x)) return x > 0 ? "infinity" : "-infinity";
  return Json(x).dump();
}

std::string describeType(const Json& v) {
  switch (v.type()) {
    case Json::value_t::null:
      return "null";
    case Json::value_t::object:
      return "an object";
    case Json::value_t::array:
      return "an array";
    case Json::value_t::string:
      return "a string";
    case Json::value_t::boolean:
      return "a boolean";
    case Json::value_t::number_integer:
    case Json::value_t::number_unsigned:
      return "an integer";
    case Json::value_t::number_float:
      return "a number";
    default:
      return "a value of another type";
  }
}

std::optional<std::string> closestMatch(std::string_view word,
                                        const std::vector<std::string>& candidates) {
  const std::string w = lowercase(word);
  std::optional<std::string> best;
  std::size_t bestDistance = 0;
  for (const auto& c : candidates) {
    const std::string lc = lowercase(c);
    // Two slips at most, and fewer than the candidate's length so "a" never suggests "t". A
    // clipped key ("rotate" for "rotate_deg") counts as two slips.
    const bool clipped = w.size() >= 3 && lc.starts_with(w);
    const std::size_t d =
        std::min(editDistance(w, lc), clipped ? std::size_t{2} : w.size() + lc.size());
    if (d <= 2 && d < c.size() && (!best || d < bestDistance)) {
      best = c;
      bestDistance = d;
    }
  }
  return best;
}

std::string quotedAlternatives(const std::vector<std::string>& names) {
  std::string out;
  for (std::size_t i = 0; i < names.size(); ++i) {
    if (i > 0) out += i + 1 == names.size() ? " or " : ", ";
    out += '"' + names[i] + '"';
  }
  return out;
}

std::optional<double> readNumber(Diagnostics& diag, const Json& v, const Pointer& at,
                                 const Bounds& bounds) {
  if (!v.is_number()) {
    diag.fail(at, bounds.requirement(false) + ", got " + describeType(v));
    return std::nullopt;
  }
  const double x = v.get<double>();
  if (!std::isfinite(x)) {
    // nlohmann reads literals beyond the double range (1e400) as infinity.
    diag.fail(at, std::isnan(x) ? "must be a finite number, got NaN"
                                : "must be a finite number (this one is beyond the range of a "
                                  "double)");
    return std::nullopt;
  }
  if (!bounds.contains(x)) {
    diag.fail(at, bounds.requirement(false) + " (got " + formatNumber(x) + ")");
    return std::nullopt;
  }
  return x;
}

std::optional<std::int64_t> readInteger(Diagnostics& diag, const Json& v, const Pointer& at,
                                        const Bounds& bounds) {
  if (v.is_number_float()) {
    const double x = v.get<double>();
    if (!std::isfinite(x)) return readNumber(diag, v, at, bounds);  // says "finite"
    std::string reason = bounds.requirement(true) + ", got " + v.dump();
    if (x == std::floor(x)) reason += " (write it without a decimal point or exponent)";
    diag.fail(at, reason);
    return std::nullopt;
  }
  if (!v.is_number_integer()) {
    diag.fail(at, bounds.requirement(true) + ", got " + describeType(v));
    return std::nullopt;
  }
  // Unsigned values beyond int64 are out of every range this format has.
  const double x = v.is_number_unsigned() ? static_cast<double>(v.get<std::uint64_t>())
                                          : static_cast<double>(v.get<std::int64_t>());
  if (!bounds.contains(x)) {
    diag.fail(at, bounds.requirement(true) + " (got " + v.dump() + ")");
    return std::nullopt;
  }
  return v.get<std::int64_t>();
}

std::optional<Vec3d> readVec3(Diagnostics& diag, const Json& v, const Pointer& at,
                              const Bounds& elementBounds) {
  if (!v.is_array() || v.size() != 3) {
    diag.fail(at, "must be an array of 3 numbers [x, y, z], got " +
                      (v.is_array() ? "an array of " + std::to_string(v.size()) + " elements"
                                    : describeType(v)));
    return std::nullopt;
  }
  Vec3d out;
  bool ok = true;
  for (std::size_t a = 0; a < 3; ++a) {
    const auto x = readNumber(diag, v[a], at / a, elementBounds);
    ok = ok && x.has_value();
    if (x) out[static_cast<int>(a)] = *x;
  }
  if (!ok) return std::nullopt;
  return out;
}

bool isObject(Diagnostics& diag, const Json& v, const Pointer& at) {
  if (v.is_object()) return true;
  diag.fail(at, "must be an object {...}, got " + describeType(v));
  return false;
}

ObjectReader::ObjectReader(Diagnostics& diag, const Json& value, Pointer at)
    : diag_(&diag), value_(&value), at_(std::move(at)) {}

const Json* ObjectReader::find(std::string_view key, Presence presence) {
  if (std::find(accepted_.begin(), accepted_.end(), key) == accepted_.end()) {
    accepted_.emplace_back(key);
  }
  handled_.emplace(key);
  if (diag_->acceptedKeys != nullptr) diag_->acceptedKeys->insert(keyPattern(at(key)));
  const auto it = value_->find(key);
  if (it == value_->end()) {
    if (presence == Presence::Required) diag_->fail(at(key), "is required");
    return nullptr;
  }
  return &*it;
}

void ObjectReader::reject(std::string_view key, const std::string& reason) {
  if (!has(key)) return;
  handled_.emplace(key);
  if (!reason.empty()) diag_->fail(at(key), reason);
}

bool ObjectReader::number(std::string_view key, double& out, const Bounds& bounds,
                          Presence presence) {
  const Json* v = find(key, presence);
  if (v == nullptr) return presence == Presence::Optional;
  const auto x = readNumber(*diag_, *v, at(key), bounds);
  if (x) out = *x;
  return x.has_value();
}

bool ObjectReader::boolean(std::string_view key, bool& out) {
  const Json* v = find(key);
  if (v == nullptr) return true;
  if (!v->is_boolean()) {
    diag_->fail(at(key), "must be true or false, got " + describeType(*v));
    return false;
  }
  out = v->get<bool>();
  return true;
}

bool ObjectReader::vec3(std::string_view key, Vec3d& out, const Bounds& elementBounds,
                        Presence presence) {
  const Json* v = find(key, presence);
  if (v == nullptr) return presence == Presence::Optional;
  const auto x = readVec3(*diag_, *v, at(key), elementBounds);
  if (x) out = *x;
  return x.has_value();
}

bool ObjectReader::string(std::string_view key, std::string& out, Presence presence) {
  const Json* v = find(key, presence);
  if (v == nullptr) return presence == Presence::Optional;
  if (!v->is_string()) {
    diag_->fail(at(key), "must be a string, got " + describeType(*v));
    return false;
  }
  out = v->get<std::string>();
  return true;
}

bool ObjectReader::chooseName(std::string_view key, const std::vector<std::string>& names,
                              std::optional<std::size_t>& index, Presence presence) {
  const Json* v = find(key, presence);
  if (v == nullptr) return presence == Presence::Optional;
  const std::string expected = "must be one of " + quotedAlternatives(names);
  if (!v->is_string()) {
    diag_->fail(at(key), expected + ", got " + describeType(*v));
    return false;
  }
  const auto& s = v->get_ref<const std::string&>();
  const auto it = std::find(names.begin(), names.end(), s);
  if (it == names.end()) {
    std::string reason = expected + ", got \"" + excerpt(s) + "\"";
    if (const auto guess = closestMatch(s, names)) reason += " (did you mean \"" + *guess + "\"?)";
    diag_->fail(at(key), reason);
    return false;
  }
  index = static_cast<std::size_t>(it - names.begin());
  return true;
}

std::optional<ObjectReader> ObjectReader::object(std::string_view key, Presence presence) {
  const Json* v = find(key, presence);
  if (v == nullptr || !isObject(*diag_, *v, at(key))) return std::nullopt;
  return ObjectReader(*diag_, *v, at(key));
}

const Json* ObjectReader::array(std::string_view key, Presence presence) {
  const Json* v = find(key, presence);
  if (v == nullptr) return nullptr;
  if (!v->is_array()) {
    diag_->fail(at(key), "must be an array [...], got " + describeType(*v));
    return nullptr;
  }
  return v;
}

void ObjectReader::finish() {
  for (const auto& [key, value] : value_->items()) {
    if (handled_.count(key) != 0) continue;
    std::string reason = "unknown key";
    if (const auto guess = closestMatch(key, accepted_)) {
      reason += " (did you mean \"" + *guess + "\"?)";
    } else if (!accepted_.empty()) {
      reason += "; allowed here: " + quotedAlternatives(accepted_);
    }
    diag_->fail(at(key), reason);
  }
}

}  // namespace nbflip::scenejson
