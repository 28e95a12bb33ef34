#include "solver/scene/SceneJson.h"

#include <algorithm>
#include <cstdint>
#include <map>
#include <numbers>

#include <Eigen/Geometry>
#include <nlohmann/json.hpp>

#include "solver/scene/AcceptedKeys.h"
#include "solver/scene/ObjectReader.h"

namespace nbflip {

namespace {

using namespace scenejson;

constexpr Choice<Method> kMethods[] = {{"pic", Method::Pic},
                                       {"flip", Method::Flip},
                                       {"apic", Method::Apic},
                                       {"nbflip", Method::NbFlip}};
constexpr Choice<Preconditioner> kPreconditioners[] = {{"mic0", Preconditioner::Mic0},
                                                       {"multigrid", Preconditioner::Multigrid},
                                                       {"none", Preconditioner::None}};
constexpr Choice<Boundary> kBoundaries[] = {{"wall", Boundary::Wall}, {"open", Boundary::Open}};
constexpr Choice<ShapeKind> kShapes[] = {
    {"box", ShapeKind::Box}, {"sphere", ShapeKind::Sphere}, {"mesh", ShapeKind::Mesh}};
constexpr Choice<MeshFormat> kMeshFormats[] = {
    {"obj", MeshFormat::Obj}, {"ply", MeshFormat::Ply}, {"none", MeshFormat::None}};
constexpr Choice<UpAxis> kUpAxes[] = {{"y", UpAxis::Y}, {"z", UpAxis::Z}};
constexpr Choice<MotionSettings::Type> kMotionTypes[] = {
    {"linear", MotionSettings::Type::Linear}, {"keyframes", MotionSettings::Type::Keyframes}};
/// In the order of DomainSettings::boundary.
constexpr const char* kFaces[6] = {"x-", "x+", "y-", "y+", "z-", "z+"};

constexpr double kMaxDuration = 1e5;  // s
constexpr double kMaxFps = 1000.0;
constexpr std::size_t kMaxNameLength = 100;

// Bounds on every number that reaches the solver (api/scene.schema.json states each, with this
// reasoning). The solver keeps positions and velocities in float, so the bounds keep every product
// it forms (v dt, v^2, rho g depth, h^3) well inside the float range, and they sit past any
// liquid this incompressible model describes, so no real scene meets them.
/// m, per component of a position: 100 km holds any scene a 1024-cell grid resolves; float
/// positions there still resolve 1 cm.
constexpr double kMaxCoordinate = 1e5;
/// m: the longest domain side at least. Below a millimetre surface tension, which this solver
/// does not model, rules every flow; and h^3 of a far smaller grid underflows float.
constexpr double kMinDomainExtent = 1e-3;
/// m/s, per component of a velocity (liquid, emitter, obstacle): the model is incompressible,
/// which water is only well below its speed of sound (1480 m/s); bounded so that v dt over a
/// frame and v^2 stay far inside the float range.
constexpr double kMaxSpeed = 1e3;
/// m/s^2, per component: 100 g. Liquid falling the whole domain reaches sqrt(2 g L) < 7 km/s.
constexpr double kMaxGravity = 1e3;
/// deg/s, per component: 100 turns a second; a 1 m body's surface then moves 630 m/s.
constexpr double kMaxAngularSpeedDeg = 36000.0;
/// deg, per component of a pose: 100 turns, room for keyframed spins.
constexpr double kMaxRotationDeg = 36000.0;
/// Per component of a scale: from micrometre to kilometre units and back.
constexpr double kMinScale = 1e-6, kMaxScale = 1e6;
/// kg/m^3: liquids range from 71 (hydrogen) to 13,534 (mercury); the pressure, rho g depth,
/// stays between float's normal numbers and its range.
constexpr double kMinDensity = 1.0, kMaxDensity = 1e5;

const Bounds kCoordinate = Bounds::closed(-kMaxCoordinate, kMaxCoordinate);
const Bounds kVelocity = Bounds::closed(-kMaxSpeed, kMaxSpeed);
const Bounds kTime = Bounds::closed(0, kMaxDuration);

template <class E, std::size_t N>
Json nameJson(const Choice<E> (&options)[N], E value) {
  return std::string(nameOf(options, value));
}

std::vector<std::string> keysOf(ShapeKind kind) {
  switch (kind) {
    case ShapeKind::Box:
      return {"min", "max"};
    case ShapeKind::Sphere:
      return {"center", "radius"};
    case ShapeKind::Mesh:
      return {"mesh"};
  }
  return {};
}

std::vector<std::string> keysOf(MotionSettings::Type type) {
  switch (type) {
    case MotionSettings::Type::Linear:
      return {"velocity", "angular_velocity_deg"};
    case MotionSettings::Type::Keyframes:
      return {"keys"};
    case MotionSettings::Type::None:
      return {};
  }
  return {};
}

/// Keys of the other variants of a tagged object (a shape, a motion) are reported as not
/// belonging to the chosen one, which says more than "unknown key". Without a valid tag nobody
/// can tell which keys belong, and the tag's own error says enough.
template <class E, std::size_t N>
void rejectOtherVariantKeys(ObjectReader& r, const Choice<E> (&options)[N], std::optional<E> chosen,
                            const char* what) {
  for (const auto& option : options) {
    if (chosen && option.value == *chosen) continue;
    for (const auto& key : keysOf(option.value)) {
      r.reject(key, chosen ? "does not belong to a " + std::string(nameOf(options, *chosen)) + " " +
                                 what + " (\"" + key + "\" is for a " + std::string(option.name) +
                                 " " + what + ")"
                           : std::string());
    }
  }
}

// ---- checks shared by the parser and the command-line overrides ------------------------------

std::optional<std::string> cellCountProblem(const DomainSettings& d, const SceneLimits& limits) {
  const GridGeometry g = d.geometry();
  const double cells = static_cast<double>(g.cells.x()) * g.cells.y() * g.cells.z();
  if (cells <= limits.maxCells) return std::nullopt;
  return "gives a grid of " + std::to_string(g.cells.x()) + " x " + std::to_string(g.cells.y()) +
         " x " + std::to_string(g.cells.z()) + " = " + formatNumber(cells) +
         " cells, more than the limit of " + formatNumber(limits.maxCells) +
         "; lower the resolution";
}

std::optional<std::string> frameCountProblem(const TimeSettings& t, const SceneLimits& limits) {
  // In double: duration * fps may exceed the int range before the limit check.
  const double frames = std::round(t.duration * t.fps);
  if (frames >= 1 && frames <= limits.maxFrames) return std::nullopt;
  return "gives " + formatNumber(frames) + " frames at " + formatNumber(t.fps) +
         " fps; the frame count round(duration * fps) must be between 1 and " +
         std::to_string(limits.maxFrames);
}

/// 1..100 characters (code points), none of them a control character: the name shows up in job
/// listings and logs, where a newline or escape sequence would forge lines.
std::optional<std::string> nameProblem(const std::string& name) {
  std::size_t count = 0;
  for (std::size_t i = 0; i < name.size(); ++count) {
    const auto lead = static_cast<unsigned char>(name[i]);
    const std::size_t length = lead < 0x80           ? 1
                               : (lead >> 5) == 0x6  ? 2
                               : (lead >> 4) == 0xE  ? 3
                               : (lead >> 3) == 0x1E ? 4
                                                     : 0;
    if (length == 0 || i + length > name.size()) return "must be valid UTF-8 text";
    std::uint32_t codePoint = length == 1 ? lead : lead & (0x7F >> length);
    for (std::size_t k = 1; k < length; ++k) {
      const auto next = static_cast<unsigned char>(name[i + k]);
      if ((next >> 6) != 0x2) return "must be valid UTF-8 text";
      codePoint = (codePoint << 6) | (next & 0x3F);
    }
    if (codePoint < 0x20 || (codePoint >= 0x7F && codePoint <= 0x9F)) {
      return "must be printable text: no control characters such as newlines or tabs";
    }
    i += length;
  }
  if (count == 0 || count > kMaxNameLength) {
    return "must be 1 to " + std::to_string(kMaxNameLength) + " characters long (got " +
           std::to_string(count) + ")";
  }
  return std::nullopt;
}

/// Reports at maxAt every axis where min < max fails.
bool requireIncreasing(Diagnostics& diag, const Pointer& maxAt, const Vec3d& min,
                       const Vec3d& max) {
  std::string axes;
  for (int a = 0; a < 3; ++a) {
    if (min[a] < max[a]) continue;
    if (!axes.empty()) axes += ", ";
    axes += std::string(1, static_cast<char>('x' + a)) + " (min " + formatNumber(min[a]) +
            ", max " + formatNumber(max[a]) + ")";
  }
  if (axes.empty()) return true;
  diag.fail(maxAt, "must be greater than min on every axis; it is not on " + axes);
  return false;
}

/// R = Rz Ry Rx from degrees (TransformSettings). shapes/RigidMotion.h has the same for the
/// solver, but the scene library sits below obstacles and cannot link it.
Mat3d rotationFromDeg(const Vec3d& deg) {
  const Vec3d r = deg * (std::numbers::pi / 180.0);
  return (Eigen::AngleAxisd(r.z(), Vec3d::UnitZ()) * Eigen::AngleAxisd(r.y(), Vec3d::UnitY()) *
          Eigen::AngleAxisd(r.x(), Vec3d::UnitX()))
      .toRotationMatrix();
}

/// True when a box or sphere, posed by its transform, has no volume inside the domain. Tests the
/// world bounds of the transformed corners of the shape's local bounding box: a superset of the
/// shape, so a shape reported outside really is.
bool liesOutside(const ShapeSettings& s, const DomainSettings& d) {
  const bool box = s.kind == ShapeKind::Box;
  const Vec3d lo = box ? s.min : (s.center.array() - s.radius).matrix();
  const Vec3d hi = box ? s.max : (s.center.array() + s.radius).matrix();
  const Mat3d rotation = rotationFromDeg(s.transform.rotateDeg);
  Vec3d worldLo = Vec3d::Constant(std::numeric_limits<double>::infinity());
  Vec3d worldHi = -worldLo;
  for (int corner = 0; corner < 8; ++corner) {
    const Vec3d local((corner & 1) ? hi.x() : lo.x(), (corner & 2) ? hi.y() : lo.y(),
                      (corner & 4) ? hi.z() : lo.z());
    const Vec3d world = s.transform.translate + rotation * s.transform.scale.cwiseProduct(local);
    worldLo = worldLo.cwiseMin(world);
    worldHi = worldHi.cwiseMax(world);
  }
  for (int a = 0; a < 3; ++a) {
    if (worldHi[a] <= d.min[a] || worldLo[a] >= d.max[a]) return true;
  }
  return false;
}

std::string formatVec(const Vec3d& v) {
  return "[" + formatNumber(v.x()) + ", " + formatNumber(v.y()) + ", " + formatNumber(v.z()) + "]";
}

void checkInsideDomain(ObjectReader& r, const ShapeSettings& s, const DomainSettings& d,
                       const char* consequence) {
  if (s.kind == ShapeKind::Mesh || !liesOutside(s, d)) return;
  r.diagnostics().fail(r.pointer(), "lies outside the domain (" + formatVec(d.min) + " to " +
                                        formatVec(d.max) + "), so " + consequence);
}

// ---- readers, one per object of the format (docs/ARCHITECTURE.md section 3)
// --------------------------------

bool parseDomain(ObjectReader& r, DomainSettings& d, const SceneLimits& limits) {
  bool ok = r.vec3("min", d.min, kCoordinate, Presence::Required);
  ok = r.vec3("max", d.max, kCoordinate, Presence::Required) && ok;
  const bool resolutionOk =
      r.integer("resolution", d.resolution, Bounds::closed(4, limits.maxResolution));
  if (auto b = r.object("boundary")) {
    for (int face = 0; face < 6; ++face) {
      b->choice(kFaces[face], d.boundary[static_cast<std::size_t>(face)], kBoundaries);
    }
    b->finish();
  }
  r.finish();
  ok = ok && requireIncreasing(r.diagnostics(), r.at("max"), d.min, d.max);
  if (ok && (d.max - d.min).maxCoeff() < kMinDomainExtent) {
    r.diagnostics().fail(r.at("max"), "makes the longest side of the domain " +
                                          formatNumber((d.max - d.min).maxCoeff()) +
                                          " m; it must be at least " +
                                          formatNumber(kMinDomainExtent) + " m");
    ok = false;
  }
  if (ok && resolutionOk) {
    if (const auto p = cellCountProblem(d, limits)) r.diagnostics().fail(r.at("resolution"), *p);
  }
  return ok;
}

bool parseTime(ObjectReader& r, TimeSettings& t, const SceneLimits& limits) {
  bool ok =
      r.number("duration", t.duration, Bounds::aboveUpTo(0, kMaxDuration), Presence::Required);
  ok = r.number("fps", t.fps, Bounds::aboveUpTo(0, kMaxFps)) && ok;
  r.finish();
  if (ok) {
    if (const auto p = frameCountProblem(t, limits)) {
      r.diagnostics().fail(r.at("duration"), *p);
      ok = false;
    }
  }
  return ok;
}

void parseSolver(ObjectReader& r, SolverSettings& s) {
  r.choice("method", s.method, kMethods);
  r.number("flip_ratio", s.flipRatio, Bounds::closed(0, 1));
  r.integer("particles_per_cell", s.particlesPerCell, Bounds::closed(1, 64));
  if (auto nb = r.object("narrow_band")) {
    const bool widthOk = nb->number("width", s.narrowBand.width, Bounds::closed(1, 20));
    const bool given = nb->has("combination");
    const bool combinationOk =
        nb->number("combination", s.narrowBand.combination, Bounds::aboveUpTo(0, 20));
    // Ferstl et al. 2016: the particle velocity is taken only inside the band, so r <= R.
    if (widthOk && combinationOk && s.narrowBand.combination > s.narrowBand.width) {
      nb->diagnostics().fail(nb->at("combination"),
                             (given ? "must be at most width ("
                                    : "defaults to " + formatNumber(s.narrowBand.combination) +
                                          " cells, more than width (") +
                                 formatNumber(s.narrowBand.width) + " cells)" +
                                 (given ? "" : "; set combination to at most the width"));
    }
    nb->finish();
  }
  r.number("cfl", s.cfl, Bounds::aboveUpTo(0, 20));
  r.integer("max_substeps", s.maxSubsteps, Bounds::closed(1, 1000));
  if (auto p = r.object("pressure")) {
    p->number("tolerance", s.pressure.tolerance, Bounds::open(0, 1));
    p->integer("max_iterations", s.pressure.maxIterations, Bounds::closed(1, 100000));
    p->choice("preconditioner", s.pressure.preconditioner, kPreconditioners);
    p->finish();
  }
  r.number("density", s.density, Bounds::closed(kMinDensity, kMaxDensity));
  r.integer("seed", s.seed, Bounds::atLeast(0));
  r.boolean("volume_correction", s.volumeCorrection);
  r.number("volume_correction_gain", s.volumeCorrectionGain, Bounds::aboveUpTo(0, 1000));
  r.finish();
}

void parseTransform(ObjectReader& parent, TransformSettings& t) {
  auto r = parent.object("transform");
  if (!r) return;
  r->vec3("translate", t.translate, kCoordinate);
  if (const Json* scale = r->find("scale")) {
    Diagnostics& diag = r->diagnostics();
    const Pointer at = r->at("scale");
    const Bounds scaleBounds = Bounds::closed(kMinScale, kMaxScale);
    if (scale->is_number()) {
      if (const auto x = readNumber(diag, *scale, at, scaleBounds)) {
        t.scale = Vec3d::Constant(*x);
      }
    } else if (scale->is_array()) {
      if (const auto v = readVec3(diag, *scale, at, scaleBounds)) t.scale = *v;
    } else {
      diag.fail(at, "must be a positive number or an array of 3 positive numbers, got " +
                        describeType(*scale));
    }
  }
  r->vec3("rotate_deg", t.rotateDeg, Bounds::closed(-kMaxRotationDeg, kMaxRotationDeg));
  r->finish();
}

/// "shape", its kind's keys and "transform"; true when the shape is complete and valid.
bool parseShape(ObjectReader& r, ShapeSettings& s) {
  const bool known = r.choice("shape", s.kind, kShapes, Presence::Required);
  rejectOtherVariantKeys(r, kShapes, known ? std::optional(s.kind) : std::nullopt, "shape");
  bool ok = known;
  if (known) {
    switch (s.kind) {
      case ShapeKind::Box:
        ok = r.vec3("min", s.min, kCoordinate, Presence::Required);
        ok = r.vec3("max", s.max, kCoordinate, Presence::Required) && ok;
        ok = ok && requireIncreasing(r.diagnostics(), r.at("max"), s.min, s.max);
        break;
      case ShapeKind::Sphere:
        ok = r.vec3("center", s.center, kCoordinate, Presence::Required);
        ok = r.number("radius", s.radius, Bounds::aboveUpTo(0, kMaxCoordinate),
                      Presence::Required) &&
             ok;
        break;
      case ShapeKind::Mesh:
        ok = r.string("mesh", s.mesh, Presence::Required);
        if (ok && s.mesh.empty()) {
          r.diagnostics().fail(r.at("mesh"),
                               "must name a mesh: \"builtin:bunny\", a file path (OBJ, STL or "
                               "PLY) or the name of an uploaded part");
          ok = false;
        }
        break;
    }
  }
  const std::size_t errorsBefore = r.diagnostics().errors.size();
  parseTransform(r, s.transform);
  return ok && r.diagnostics().errors.size() == errorsBefore;
}

void parseKeyframes(ObjectReader& r, MotionSettings& m, const TransformSettings& transform) {
  const Json* keys = r.array("keys", Presence::Required);
  if (keys == nullptr) return;
  Diagnostics& diag = r.diagnostics();
  if (keys->empty()) {
    diag.fail(r.at("keys"),
              "must hold at least one key {\"t\": ..., \"translate\": [...], \"rotate_deg\": "
              "[...]}");
    return;
  }
  std::map<double, Pointer> seen;
  std::map<double, Keyframe> timed;  // the keys read completely, by time
  for (std::size_t i = 0; i < keys->size(); ++i) {
    const Pointer at = r.at("keys") / i;
    if (!isObject(diag, (*keys)[i], at)) continue;
    ObjectReader k(diag, (*keys)[i], at);
    Keyframe key{0.0, transform.translate, transform.rotateDeg};
    const std::size_t errorsBefore = diag.errors.size();
    const bool hasTime = k.number("t", key.t, kTime, Presence::Required);
    k.vec3("translate", key.translate, kCoordinate);
    k.vec3("rotate_deg", key.rotateDeg, Bounds::closed(-kMaxRotationDeg, kMaxRotationDeg));
    k.finish();
    if (hasTime) {
      const auto [it, inserted] = seen.emplace(key.t, k.at("t"));
      if (!inserted) {
        diag.fail(k.at("t"), "duplicates the time of " + it->second.to_string() +
                                 "; each key needs its own t");
      } else if (diag.errors.size() == errorsBefore) {
        timed.emplace(key.t, key);
      }
    }
    m.keys.push_back(key);
  }
  // Keys 1e-9 s apart would move the body at any speed: the speed between neighbours is bounded
  // like a linear motion's, since the solid's velocity enters the pressure solve.
  for (auto it = timed.begin(); it != timed.end() && std::next(it) != timed.end(); ++it) {
    const Keyframe &a = it->second, &b = std::next(it)->second;
    const double dt = b.t - a.t;
    const double speed = (b.translate - a.translate).cwiseAbs().maxCoeff() / dt;
    const double spin = (b.rotateDeg - a.rotateDeg).cwiseAbs().maxCoeff() / dt;
    const Pointer& at = seen.at(b.t);
    if (speed > kMaxSpeed) {
      diag.fail(at, "moves the body " + formatNumber(std::round(speed)) +
                        " m/s along an axis since t = " + formatNumber(a.t) + ", more than " +
                        formatNumber(kMaxSpeed) + " m/s; space the keys further apart");
    } else if (spin > kMaxAngularSpeedDeg) {
      diag.fail(at, "turns the body " + formatNumber(std::round(spin)) +
                        " deg/s about an axis since t = " + formatNumber(a.t) + ", more than " +
                        formatNumber(kMaxAngularSpeedDeg) + " deg/s; space the keys further apart");
    }
  }
  std::stable_sort(m.keys.begin(), m.keys.end(),
                   [](const Keyframe& a, const Keyframe& b) { return a.t < b.t; });
}

void parseMotion(ObjectReader& parent, MotionSettings& m, const TransformSettings& transform) {
  auto r = parent.object("motion");
  if (!r) return;
  const bool known = r->choice("type", m.type, kMotionTypes, Presence::Required);
  rejectOtherVariantKeys(r.value(), kMotionTypes, known ? std::optional(m.type) : std::nullopt,
                         "motion");
  if (known && m.type == MotionSettings::Type::Linear) {
    r->vec3("velocity", m.velocity, kVelocity, Presence::Required);
    r->vec3("angular_velocity_deg", m.angularVelocityDeg,
            Bounds::closed(-kMaxAngularSpeedDeg, kMaxAngularSpeedDeg));
  } else if (known) {
    parseKeyframes(r.value(), m, transform);
  }
  r->finish();
}

void parseFluid(ObjectReader& r, FluidSettings& f, const DomainSettings* domain) {
  const bool shapeOk = parseShape(r, f.shape);
  r.vec3("velocity", f.velocity, kVelocity);
  r.reject("motion",
           "is not allowed on a fluid: a fluid is the liquid present at the start, not a moving "
           "body; for liquid that enters from a moving source use an emitter with a motion");
  r.finish();
  if (shapeOk && domain != nullptr) {
    checkInsideDomain(r, f.shape, *domain, "this fluid would hold no liquid");
  }
}

void parseEmitter(ObjectReader& r, EmitterSettings& e, const DomainSettings* domain,
                  const double* duration) {
  const bool shapeOk = parseShape(r, e.shape);
  parseMotion(r, e.motion, e.shape.transform);
  r.vec3("velocity", e.velocity, kVelocity);
  const bool startOk = r.number("start", e.start, kTime);
  const bool given = r.has("end");
  const bool endOk = r.number("end", e.end, Bounds::aboveUpTo(0, kMaxDuration));
  r.finish();
  Diagnostics& diag = r.diagnostics();
  if (!given && duration != nullptr) e.end = *duration;
  if (startOk && endOk && (given || duration != nullptr) && !(e.end > e.start)) {
    if (given) {
      diag.fail(r.at("end"), "must be greater than start (" + formatNumber(e.start) + " s), got " +
                                 formatNumber(e.end));
    } else {
      diag.fail(r.at("start"), "must be less than the duration (" + formatNumber(e.end) +
                                   " s), where end defaults to; or give an end");
    }
  }
  // A moving emitter may enter the domain later, so only a static one is judged by its pose.
  if (shapeOk && domain != nullptr && e.motion.type == MotionSettings::Type::None) {
    checkInsideDomain(r, e.shape, *domain, "this emitter would emit no liquid");
  }
}

void parseObstacle(ObjectReader& r, ObstacleSettings& o) {
  parseShape(r, o.shape);
  parseMotion(r, o.motion, o.shape.transform);
  r.finish();
}

void parseOutput(ObjectReader& r, OutputSettings& o) {
  r.integer("every", o.every, Bounds::atLeast(1));
  r.boolean("surface_vdb", o.surfaceVdb);
  r.boolean("velocity_vdb", o.velocityVdb);
  r.boolean("velocity_in_surface", o.velocityInSurface);
  r.choice("surface_mesh", o.surfaceMesh, kMeshFormats);
  r.boolean("fields_h5", o.fieldsH5);
  r.boolean("particles_h5", o.particlesH5);
  r.boolean("preview_png", o.previewPng);
  r.integer("checkpoint_every", o.checkpointEvery, Bounds::atLeast(0));
  r.choice("up_axis", o.upAxis, kUpAxes);
  if (o.velocityInSurface && !o.surfaceVdb) {
    r.diagnostics().fail(r.at("velocity_in_surface"),
                         "needs surface_vdb: the velocity grid is written into surface_NNNN.vdb");
  }
  r.finish();
}

/// Reads every element of the array under key with readOne(ObjectReader&, T&).
template <class T, class ReadOne>
void parseList(ObjectReader& parent, std::string_view key, std::vector<T>& out, ReadOne readOne) {
  const Json* list = parent.array(key);
  if (list == nullptr) return;
  for (std::size_t i = 0; i < list->size(); ++i) {
    const Pointer at = parent.at(key) / i;
    if (!isObject(parent.diagnostics(), (*list)[i], at)) continue;
    ObjectReader r(parent.diagnostics(), (*list)[i], at);
    T item;
    readOne(r, item);
    out.push_back(std::move(item));
  }
}

/// Elements of the array under key in the submitted document; nothing when it is not an array.
std::optional<std::size_t> listLength(const Json& doc, const char* key) {
  const auto it = doc.find(key);
  if (it == doc.end()) return 0;
  if (!it->is_array()) return std::nullopt;
  return it->size();
}

SceneParseResult parseDocument(Diagnostics& diag, const Json& doc, const SceneLimits& limits) {
  SceneParseResult result;
  if (!doc.is_object()) {
    diag.fail(Pointer(), "the scene must be a JSON object {...}, got " + describeType(doc));
    result.errors = std::move(diag.errors);
    return result;
  }
  Scene s;
  ObjectReader root(diag, doc, Pointer());
  if (root.string("name", s.name) && root.has("name")) {
    if (const auto p = nameProblem(s.name)) diag.fail(root.at("name"), *p);
  }
  bool domainOk = false;
  if (auto d = root.object("domain", Presence::Required)) {
    domainOk = parseDomain(*d, s.domain, limits);
  }
  root.vec3("gravity", s.gravity, Bounds::closed(-kMaxGravity, kMaxGravity));
  bool timeOk = false;
  if (auto t = root.object("time", Presence::Required)) timeOk = parseTime(*t, s.time, limits);
  if (auto solver = root.object("solver")) parseSolver(*solver, s.solver);
  const DomainSettings* domain = domainOk ? &s.domain : nullptr;
  const double* duration = timeOk ? &s.time.duration : nullptr;
  parseList(root, "fluids", s.fluids,
            [&](ObjectReader& r, FluidSettings& f) { parseFluid(r, f, domain); });
  parseList(root, "emitters", s.emitters,
            [&](ObjectReader& r, EmitterSettings& e) { parseEmitter(r, e, domain, duration); });
  parseList(root, "obstacles", s.obstacles, parseObstacle);
  if (auto output = root.object("output")) parseOutput(*output, s.output);
  root.finish();

  const auto fluids = listLength(doc, "fluids"), emitters = listLength(doc, "emitters");
  if (fluids && emitters && *fluids + *emitters == 0) {
    diag.fail(root.at("fluids"),
              "the scene has no liquid: give at least one fluid (liquid present at the start) "
              "or emitter (liquid poured in)");
  }
  result.errors = std::move(diag.errors);
  if (result.errors.empty()) result.scene = std::move(s);
  return result;
}

// ---- the normalised document -------------------------------------------------------------------

Json vecJson(const Vec3d& v) {
  return Json::array({v.x(), v.y(), v.z()});
}

Json shapeJson(const ShapeSettings& s) {
  Json j = {{"shape", nameJson(kShapes, s.kind)}};
  switch (s.kind) {
    case ShapeKind::Box:
      j["min"] = vecJson(s.min);
      j["max"] = vecJson(s.max);
      break;
    case ShapeKind::Sphere:
      j["center"] = vecJson(s.center);
      j["radius"] = s.radius;
      break;
    case ShapeKind::Mesh:
      j["mesh"] = s.mesh;
      break;
  }
  j["transform"] = {{"translate", vecJson(s.transform.translate)},
                    {"scale", vecJson(s.transform.scale)},
                    {"rotate_deg", vecJson(s.transform.rotateDeg)}};
  return j;
}

/// Adds "motion" to an emitter or obstacle that moves; a static one has none.
void addMotion(Json& j, const MotionSettings& m) {
  switch (m.type) {
    case MotionSettings::Type::None:
      return;
    case MotionSettings::Type::Linear:
      j["motion"] = {{"type", nameJson(kMotionTypes, m.type)},
                     {"velocity", vecJson(m.velocity)},
                     {"angular_velocity_deg", vecJson(m.angularVelocityDeg)}};
      return;
    case MotionSettings::Type::Keyframes: {
      Json keys = Json::array();
      for (const auto& k : m.keys) {
        keys.push_back({{"t", k.t},
                        {"translate", vecJson(k.translate)},
                        {"rotate_deg", vecJson(k.rotateDeg)}});
      }
      j["motion"] = {{"type", nameJson(kMotionTypes, m.type)}, {"keys", std::move(keys)}};
      return;
    }
  }
}

}  // namespace

SceneParseResult parseScene(const nlohmann::json& doc, const SceneLimits& limits) {
  Diagnostics diag;
  return parseDocument(diag, doc, limits);
}

SceneParseResult parseScene(const SceneDocument& doc, const SceneLimits& limits) {
  if (!doc.json) return {std::nullopt, doc.errors};
  Diagnostics diag;
  diag.errors = doc.errors;
  return parseDocument(diag, *doc.json, limits);
}

SceneParseResult parseSceneText(std::string_view text, const SceneLimits& limits) {
  return parseScene(readSceneDocument(text), limits);
}

SceneDocument readSceneDocument(std::string_view text) {
  SceneDocument result;
  // nlohmann keeps the last of two equal keys without a word; like an unknown key, a repeated
  // one is a mistake the user must see. Track the open containers to name its pointer.
  struct Container {
    bool object;
    std::string key;
    std::size_t index = 0;
    std::set<std::string> keys;
  };
  struct TooDeep {};
  std::vector<Container> open;
  const auto advance = [&open] {
    if (!open.empty() && !open.back().object) ++open.back().index;
  };
  // The slot being read: the current key or index of every open container.
  const auto here = [&open] {
    Pointer at;
    for (const auto& c : open)
      at = c.object ? at / c.key : at / c.index;
    return at;
  };
  const auto onEvent = [&](int, Json::parse_event_t event, Json& parsed) {
    switch (event) {
      case Json::parse_event_t::object_start:
      case Json::parse_event_t::array_start:
        if (open.size() >= static_cast<std::size_t>(kMaxSceneDepth)) throw TooDeep{};
        open.push_back({event == Json::parse_event_t::object_start, {}, 0, {}});
        break;
      case Json::parse_event_t::key:
        open.back().key = parsed.get<std::string>();
        if (!open.back().keys.insert(open.back().key).second) {
          result.errors.push_back(
              {here().to_string(),
               "appears twice in this object; only the last would count, so remove one"});
        }
        break;
      case Json::parse_event_t::object_end:
      case Json::parse_event_t::array_end:
        open.pop_back();
        advance();
        break;
      case Json::parse_event_t::value:
        advance();
        break;
    }
    return true;
  };
  // nlohmann's what() reads "[json.exception.parse_error.101] parse error at line 1, ...".
  const auto message = [](const Json::exception& e) {
    const std::string what = e.what();
    const std::size_t tag = what.find("] ");
    return tag == std::string::npos ? what : what.substr(tag + 2);
  };
  try {
    result.json = std::make_shared<const Json>(Json::parse(text.begin(), text.end(), onEvent));
  } catch (const Json::parse_error& e) {
    result = {nullptr,
              {{"", "malformed JSON at byte " + std::to_string(e.byte) + ": " + message(e)}},
              true};
  } catch (const TooDeep&) {
    result = {nullptr,
              {{"", "the document nests deeper than " + std::to_string(kMaxSceneDepth) +
                        " levels; a scene needs a few"}},
              true};
  } catch (const Json::out_of_range& e) {
    // A literal beyond the double range (1e400): nlohmann refuses it while parsing, and the
    // open containers say where it stands.
    result.json = nullptr;
    result.errors.push_back({here().to_string(), "must be a finite number; " + message(e) +
                                                     " is beyond the range of a double"});
  }
  return result;
}

nlohmann::json toJson(const Scene& scene) {
  Json boundary = Json::object();
  for (std::size_t face = 0; face < 6; ++face) {
    boundary[kFaces[face]] = nameJson(kBoundaries, scene.domain.boundary[face]);
  }
  const SolverSettings& s = scene.solver;
  Json fluids = Json::array(), emitters = Json::array(), obstacles = Json::array();
  for (const auto& f : scene.fluids) {
    Json j = shapeJson(f.shape);
    j["velocity"] = vecJson(f.velocity);
    fluids.push_back(std::move(j));
  }
  for (const auto& e : scene.emitters) {
    Json j = shapeJson(e.shape);
    addMotion(j, e.motion);
    j["velocity"] = vecJson(e.velocity);
    j["start"] = e.start;
    j["end"] = e.end;
    emitters.push_back(std::move(j));
  }
  for (const auto& o : scene.obstacles) {
    Json j = shapeJson(o.shape);
    addMotion(j, o.motion);
    obstacles.push_back(std::move(j));
  }
  const OutputSettings& o = scene.output;
  return {
      {"name", scene.name},
      {"domain",
       {{"min", vecJson(scene.domain.min)},
        {"max", vecJson(scene.domain.max)},
        {"resolution", scene.domain.resolution},
        {"boundary", std::move(boundary)}}},
      {"gravity", vecJson(scene.gravity)},
      {"time", {{"duration", scene.time.duration}, {"fps", scene.time.fps}}},
      {"solver",
       {{"method", nameJson(kMethods, s.method)},
        {"flip_ratio", s.flipRatio},
        {"particles_per_cell", s.particlesPerCell},
        {"narrow_band", {{"width", s.narrowBand.width}, {"combination", s.narrowBand.combination}}},
        {"cfl", s.cfl},
        {"max_substeps", s.maxSubsteps},
        {"pressure",
         {{"tolerance", s.pressure.tolerance},
          {"max_iterations", s.pressure.maxIterations},
          {"preconditioner", nameJson(kPreconditioners, s.pressure.preconditioner)}}},
        {"density", s.density},
        {"seed", s.seed},
        {"volume_correction", s.volumeCorrection},
        {"volume_correction_gain", s.volumeCorrectionGain}}},
      {"fluids", std::move(fluids)},
      {"emitters", std::move(emitters)},
      {"obstacles", std::move(obstacles)},
      {"output",
       {{"every", o.every},
        {"surface_vdb", o.surfaceVdb},
        {"velocity_vdb", o.velocityVdb},
        {"velocity_in_surface", o.velocityInSurface},
        {"surface_mesh", nameJson(kMeshFormats, o.surfaceMesh)},
        {"fields_h5", o.fieldsH5},
        {"particles_h5", o.particlesH5},
        {"preview_png", o.previewPng},
        {"checkpoint_every", o.checkpointEvery},
        {"up_axis", nameJson(kUpAxes, o.upAxis)}}},
  };
}

std::vector<SceneError> applyOverrides(Scene& scene, const SceneOverrides& o,
                                       const SceneLimits& limits) {
  Diagnostics diag;
  Scene s = scene;
  if (o.frames) {
    const Pointer at("/time/duration");
    const Bounds range = Bounds::closed(1, limits.maxFrames);
    if (!range.contains(*o.frames)) {
      diag.fail(at,
                "--frames " + range.requirement(true) + " (got " + std::to_string(*o.frames) + ")");
    } else {
      s.time.duration = *o.frames / s.time.fps;
      if (!(s.time.duration <= kMaxDuration)) {
        diag.fail(at, "--frames " + std::to_string(*o.frames) + " at " + formatNumber(s.time.fps) +
                          " fps gives " + formatNumber(s.time.duration) +
                          " s, more than the limit of " + formatNumber(kMaxDuration) + " s");
      }
    }
  }
  if (o.method) {
    if (nameOf(kMethods, *o.method).empty()) {
      diag.fail(Pointer("/solver/method"), "--method must be pic, flip, apic or nbflip");
    } else {
      s.solver.method = *o.method;
    }
  }
  if (o.resolution) {
    const Pointer at("/domain/resolution");
    const Bounds range = Bounds::closed(4, limits.maxResolution);
    if (!range.contains(*o.resolution)) {
      diag.fail(at, "--resolution " + range.requirement(true) + " (got " +
                        std::to_string(*o.resolution) + ")");
    } else {
      s.domain.resolution = *o.resolution;
      if (const auto p = cellCountProblem(s.domain, limits)) {
        diag.fail(at, "--resolution " + std::to_string(*o.resolution) + " " + *p);
      }
    }
  }
  if (diag.errors.empty()) scene = std::move(s);
  return std::move(diag.errors);
}

std::optional<Method> parseMethod(std::string_view s) {
  for (const auto& m : kMethods) {
    if (m.name == s) return m.value;
  }
  return std::nullopt;
}

std::set<std::string> acceptedSceneKeys(const nlohmann::json& doc) {
  std::set<std::string> keys;
  Diagnostics diag;
  diag.acceptedKeys = &keys;
  parseDocument(diag, doc, SceneLimits{});
  return keys;
}

}  // namespace nbflip
