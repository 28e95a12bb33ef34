// Scene JSON parsing and validation: one test per kind of bad input, each asserting the JSON
// pointer and the gist of the reason; defaults; the normalised round trip; overrides.
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <nlohmann/json.hpp>

#include "solver/scene/SceneJson.h"

namespace nbflip {
namespace {

using Json = nlohmann::json;
using ::testing::HasSubstr;

/// The smallest valid scene: the three required parts.
Json minimalDoc() {
  return Json::parse(R"({
    "domain": {"min": [0, 0, 0], "max": [1, 1, 1]},
    "time": {"duration": 1},
    "fluids": [{"shape": "box", "min": [0, 0, 0], "max": [0.5, 0.5, 0.5]}]
  })");
}

/// Every problem of r, one per line, for failure messages.
std::string listErrors(const SceneParseResult& r) {
  std::string out;
  for (const auto& e : r.errors)
    out += "  " + e.pointer + ": " + e.reason + "\n";
  return out;
}

/// Asserts that doc fails with exactly one error, at pointer, whose reason contains text.
void expectOnlyError(const Json& doc, const std::string& pointer, const std::string& text,
                     const SceneLimits& limits = {}) {
  const SceneParseResult r = parseScene(doc, limits);
  ASSERT_EQ(r.errors.size(), 1u) << "document: " << doc.dump() << "\nerrors:\n" << listErrors(r);
  EXPECT_FALSE(r.scene.has_value());
  EXPECT_EQ(r.errors[0].pointer, pointer) << listErrors(r);
  EXPECT_THAT(r.errors[0].reason, HasSubstr(text)) << listErrors(r);
}

Scene parseOk(const Json& doc) {
  const SceneParseResult r = parseScene(doc);
  EXPECT_TRUE(r.ok()) << "document: " << doc.dump() << "\nerrors:\n" << listErrors(r);
  return r.scene.value_or(Scene{});
}

Json with(Json doc, const std::string& pointer, const Json& value) {
  doc[Json::json_pointer(pointer)] = value;
  return doc;
}

TEST(SceneJson, MinimalSceneGetsEveryDefault) {
  const Scene s = parseOk(minimalDoc());
  const Scene defaults;
  EXPECT_EQ(s.name, "scene");
  EXPECT_EQ(s.domain.resolution, 64);
  EXPECT_EQ(s.domain.boundary, defaults.domain.boundary);
  EXPECT_EQ(s.domain.boundary[3], Boundary::Open);  // y+
  EXPECT_EQ(s.gravity, Vec3d(0, -9.81, 0));
  EXPECT_DOUBLE_EQ(s.time.duration, 1.0);
  EXPECT_DOUBLE_EQ(s.time.fps, 30.0);
  EXPECT_EQ(s.time.frameCount(), 30);
  EXPECT_EQ(s.solver.method, Method::NbFlip);
  EXPECT_DOUBLE_EQ(s.solver.flipRatio, 0.97);
  EXPECT_EQ(s.solver.particlesPerCell, 8);
  EXPECT_DOUBLE_EQ(s.solver.narrowBand.width, 3.0);
  EXPECT_DOUBLE_EQ(s.solver.narrowBand.combination, 2.0);
  EXPECT_DOUBLE_EQ(s.solver.cfl, 3.0);
  EXPECT_EQ(s.solver.maxSubsteps, 16);
  EXPECT_DOUBLE_EQ(s.solver.pressure.tolerance, 1e-6);
  EXPECT_EQ(s.solver.pressure.maxIterations, 1000);
  EXPECT_EQ(s.solver.pressure.preconditioner, Preconditioner::Multigrid);
  EXPECT_DOUBLE_EQ(s.solver.density, 1000.0);
  EXPECT_EQ(s.solver.seed, 1u);
  ASSERT_EQ(s.fluids.size(), 1u);
  EXPECT_EQ(s.fluids[0].shape.kind, ShapeKind::Box);
  EXPECT_EQ(s.fluids[0].shape.max, Vec3d(0.5, 0.5, 0.5));
  EXPECT_EQ(s.fluids[0].shape.transform.scale, Vec3d::Ones());
  EXPECT_EQ(s.fluids[0].velocity, Vec3d::Zero());
  EXPECT_TRUE(s.emitters.empty());
  EXPECT_TRUE(s.obstacles.empty());
  EXPECT_EQ(s.output.every, 1);
  EXPECT_TRUE(s.output.surfaceVdb);
  EXPECT_FALSE(s.output.velocityVdb);
  EXPECT_EQ(s.output.surfaceMesh, MeshFormat::Obj);
  EXPECT_FALSE(s.output.fieldsH5);
  EXPECT_FALSE(s.output.particlesH5);
  EXPECT_TRUE(s.output.previewPng);
  EXPECT_EQ(s.output.checkpointEvery, 10);
  EXPECT_FALSE(s.output.velocityInSurface);
  EXPECT_EQ(s.output.upAxis, UpAxis::Y);
}

TEST(SceneJson, PartialBoundaryKeepsTheOtherDefaults) {
  const Scene s = parseOk(with(minimalDoc(), "/domain/boundary", {{"y+", "wall"}, {"x-", "open"}}));
  const std::array<Boundary, 6> expected = {Boundary::Open, Boundary::Wall, Boundary::Wall,
                                            Boundary::Wall, Boundary::Wall, Boundary::Wall};
  EXPECT_EQ(s.domain.boundary, expected);
}

TEST(SceneJson, UnknownKeysAreErrorsWithPointerAndSuggestion) {
  expectOnlyError(with(minimalDoc(), "/domain/resolutoin", 32), "/domain/resolutoin",
                  "unknown key (did you mean \"resolution\"?)");
  expectOnlyError(with(minimalDoc(), "/solver/pressure/tolerence", 1e-5),
                  "/solver/pressure/tolerence", "did you mean \"tolerance\"?");
  expectOnlyError(with(minimalDoc(), "/fluids/0/velocty", Json::array({0, 0, 0})),
                  "/fluids/0/velocty", "did you mean \"velocity\"?");
  // Nothing close: the message lists what is allowed instead.
  expectOnlyError(with(minimalDoc(), "/time/speed", 2), "/time/speed",
                  "unknown key; allowed here: \"duration\" or \"fps\"");
  // Case slips are typos too.
  expectOnlyError(with(minimalDoc(), "/Gravity", Json::array({0, -1, 0})), "/Gravity",
                  "did you mean \"gravity\"?");
}

TEST(SceneJson, PointerEscapesSpecialCharactersOfUnknownKeys) {
  expectOnlyError(with(minimalDoc(), "/output/a~1b", true), "/output/a~1b", "unknown key");
}

TEST(SceneJson, WrongTypesAreErrors) {
  expectOnlyError(with(minimalDoc(), "/domain/resolution", "64"), "/domain/resolution",
                  "must be an integer between 4 and 1024, got a string");
  expectOnlyError(with(minimalDoc(), "/domain/resolution", 64.0), "/domain/resolution",
                  "without a decimal point");
  expectOnlyError(with(minimalDoc(), "/domain/resolution", 64.5), "/domain/resolution",
                  "must be an integer between 4 and 1024, got 64.5");
  expectOnlyError(with(minimalDoc(), "/gravity", Json::array({0, -9.81})), "/gravity",
                  "must be an array of 3 numbers [x, y, z], got an array of 2 elements");
  expectOnlyError(with(minimalDoc(), "/gravity", Json::array({0, "down", 0})), "/gravity/1",
                  "must be a number between -1000 and 1000, got a string");
  expectOnlyError(with(minimalDoc(), "/output/surface_vdb", 1), "/output/surface_vdb",
                  "must be true or false, got an integer");
  expectOnlyError(with(minimalDoc(), "/solver/volume_correction", "yes"),
                  "/solver/volume_correction", "must be true or false, got a string");
  EXPECT_FALSE(
      parseOk(with(minimalDoc(), "/solver/volume_correction", false)).solver.volumeCorrection);
  EXPECT_TRUE(parseOk(minimalDoc()).solver.volumeCorrection);
  expectOnlyError(with(minimalDoc(), "/name", 7), "/name", "must be a string");
  expectOnlyError(with(minimalDoc(), "/solver", Json::array()), "/solver",
                  "must be an object {...}, got an array");
  expectOnlyError(with(minimalDoc(), "/time/fps", nullptr), "/time/fps",
                  "must be a number greater than 0 and at most 1000, got null");
  // A list that is not a list, and a list element that is not an object.
  expectOnlyError(with(with(minimalDoc(), "/emitters", Json::object()), "/fluids/0/velocity",
                       Json::array({1, 0, 0})),
                  "/emitters", "must be an array [...], got an object");
  expectOnlyError(with(minimalDoc(), "/obstacles", Json::array({"bunny"})), "/obstacles/0",
                  "must be an object {...}, got a string");
}

TEST(SceneJson, ResolutionRange) {
  expectOnlyError(with(minimalDoc(), "/domain/resolution", 3), "/domain/resolution",
                  "must be an integer between 4 and 1024 (got 3)");
  expectOnlyError(with(minimalDoc(), "/domain/resolution", 1025), "/domain/resolution",
                  "(got 1025)");
  expectOnlyError(with(minimalDoc(), "/domain/resolution", 10000000000LL), "/domain/resolution",
                  "(got 10000000000)");
  EXPECT_EQ(parseOk(with(minimalDoc(), "/domain/resolution", 4)).domain.resolution, 4);
  SceneLimits tight;
  tight.maxResolution = 100;
  expectOnlyError(with(minimalDoc(), "/domain/resolution", 101), "/domain/resolution",
                  "between 4 and 100", tight);
}

TEST(SceneJson, TotalCellsAreLimited) {
  // 1024^3 = 1.07e9 cells > 2e8; a 1 x 1 x 0.1 slab at 1024 has 1024*1024*102 = 1.07e8.
  expectOnlyError(with(minimalDoc(), "/domain/resolution", 1024), "/domain/resolution",
                  "1024 x 1024 x 1024 = 1073741824 cells, more than the limit of 200000000");
  Json slab =
      with(with(minimalDoc(), "/domain/resolution", 1024), "/domain/max", Json::array({1, 1, 0.1}));
  slab["fluids"][0]["max"] = Json::array({0.5, 0.5, 0.05});
  const Scene s = parseOk(slab);
  EXPECT_EQ(s.domain.geometry().cellCount(), 1024u * 1024u * 102u);
}

TEST(SceneJson, RadiusMustBePositive) {
  Json doc = minimalDoc();
  doc["fluids"][0] = {{"shape", "sphere"}, {"center", {0.5, 0.5, 0.5}}, {"radius", -0.1}};
  expectOnlyError(doc, "/fluids/0/radius",
                  "must be a number greater than 0 and at most 100000 (got -0.1)");
  doc["fluids"][0]["radius"] = 0;
  expectOnlyError(doc, "/fluids/0/radius", "greater than 0 and at most 100000 (got 0)");
  doc["fluids"][0]["radius"] = 0.25;
  EXPECT_DOUBLE_EQ(parseOk(doc).fluids[0].shape.radius, 0.25);
}

TEST(SceneJson, MinMustBeBelowMax) {
  expectOnlyError(with(minimalDoc(), "/domain/max", Json::array({1, 0, 1})), "/domain/max",
                  "must be greater than min on every axis; it is not on y (min 0, max 0)");
  expectOnlyError(with(minimalDoc(), "/fluids/0/min", Json::array({0.5, 0, 0.6})), "/fluids/0/max",
                  "it is not on x (min 0.5, max 0.5), z (min 0.6, max 0.5)");
}

TEST(SceneJson, TimeRanges) {
  expectOnlyError(with(minimalDoc(), "/time/fps", 0), "/time/fps",
                  "greater than 0 and at most 1000 (got 0)");
  expectOnlyError(with(minimalDoc(), "/time/fps", -30), "/time/fps", "(got -30)");
  expectOnlyError(with(minimalDoc(), "/time/fps", 1000.5), "/time/fps", "(got 1000.5)");
  EXPECT_EQ(parseOk(with(minimalDoc(), "/time/fps", 1000)).time.frameCount(), 1000);
  expectOnlyError(with(minimalDoc(), "/time/duration", 0), "/time/duration",
                  "greater than 0 and at most 100000");
  // 0.01 s at 30 fps is round(0.3) = 0 frames.
  expectOnlyError(with(minimalDoc(), "/time/duration", 0.01), "/time/duration",
                  "gives 0 frames at 30 fps");
  SceneLimits tight;
  tight.maxFrames = 100;
  expectOnlyError(with(minimalDoc(), "/time/duration", 10), "/time/duration",
                  "gives 300 frames at 30 fps; the frame count round(duration * fps) must be "
                  "between 1 and 100",
                  tight);
}

TEST(SceneJson, InfiniteNumbersAreRejected) {
  // nlohmann 3.11 refuses 1e400 while parsing text; the error still names its place.
  const std::string text = R"({"domain": {"min": [0, 0, 0], "max": [1, 1, 1]},
    "time": {"duration": 1}, "gravity": [0, -1e400, 0],
    "fluids": [{"shape": "box", "min": [0, 0, 0], "max": [0.5, 0.5, 0.5]}]})";
  const SceneParseResult r = parseSceneText(text);
  ASSERT_EQ(r.errors.size(), 1u) << listErrors(r);
  EXPECT_EQ(r.errors[0].pointer, "/gravity/1");
  EXPECT_EQ(r.errors[0].reason,
            "must be a finite number; number overflow parsing '-1e400' is beyond the range of a "
            "double");
  const SceneParseResult inObject = parseSceneText(R"({"time": {"duration": 1e400}})");
  ASSERT_EQ(inObject.errors.size(), 1u) << listErrors(inObject);
  EXPECT_EQ(inObject.errors[0].pointer, "/time/duration");
  // Documents built in code can hold infinity and NaN themselves.
  expectOnlyError(with(minimalDoc(), "/time/duration", std::numeric_limits<double>::infinity()),
                  "/time/duration", "must be a finite number");
  expectOnlyError(
      with(minimalDoc(), "/domain/resolution", -std::numeric_limits<double>::infinity()),
      "/domain/resolution", "must be a finite number");
  expectOnlyError(with(minimalDoc(), "/solver/cfl", std::nan("")), "/solver/cfl",
                  "must be a finite number, got NaN");
}

TEST(SceneJson, EmptyLiquidIsAnError) {
  Json doc = minimalDoc();
  doc.erase("fluids");
  expectOnlyError(doc, "/fluids", "the scene has no liquid");
  doc["fluids"] = Json::array();
  doc["emitters"] = Json::array();
  expectOnlyError(doc, "/fluids", "at least one fluid");
  // An emitter alone is liquid enough.
  doc["emitters"] = {{{"shape", "sphere"}, {"center", {0.5, 0.9, 0.5}}, {"radius", 0.05}}};
  EXPECT_EQ(parseOk(doc).emitters.size(), 1u);
}

TEST(SceneJson, RequiredPartsAreNamed) {
  Json doc = minimalDoc();
  doc.erase("time");
  expectOnlyError(doc, "/time", "is required");
  doc = minimalDoc();
  doc["domain"].erase("max");
  expectOnlyError(doc, "/domain/max", "is required");
  doc = minimalDoc();
  doc["fluids"][0].erase("shape");
  expectOnlyError(doc, "/fluids/0/shape", "is required");
}

TEST(SceneJson, VelocityInSurfaceNeedsTheSurfaceVdb) {
  Json doc = with(minimalDoc(), "/output/velocity_in_surface", true);
  EXPECT_TRUE(parseOk(doc).output.velocityInSurface);
  expectOnlyError(with(doc, "/output/surface_vdb", false), "/output/velocity_in_surface",
                  "needs surface_vdb");
}

TEST(SceneJson, BadEnumValuesListTheChoices) {
  expectOnlyError(with(minimalDoc(), "/solver/method", "nbfilp"), "/solver/method",
                  "must be one of \"pic\", \"flip\", \"apic\" or \"nbflip\", got \"nbfilp\" (did "
                  "you mean \"nbflip\"?)");
  expectOnlyError(with(minimalDoc(), "/solver/method", "NBFLIP"), "/solver/method",
                  "got \"NBFLIP\" (did you mean \"nbflip\"?)");
  // A long value is echoed shortened, at a character boundary (39 'a' then a 2-byte letter).
  const std::string longValue = std::string(39, 'a') + "\xc3\xa9" + std::string(1000, 'b');
  const SceneParseResult r = parseScene(with(minimalDoc(), "/solver/method", longValue));
  ASSERT_EQ(r.errors.size(), 1u);
  EXPECT_THAT(r.errors[0].reason, HasSubstr("got \"" + std::string(39, 'a') + "...\""));
  EXPECT_NO_THROW(Json(r.errors[0].reason).dump());
  expectOnlyError(with(minimalDoc(), "/solver/pressure/preconditioner", "ilu"),
                  "/solver/pressure/preconditioner",
                  "must be one of \"mic0\", \"multigrid\" or \"none\", got \"ilu\"");
  expectOnlyError(with(minimalDoc(), "/domain/boundary/x-", "slip"), "/domain/boundary/x-",
                  "must be one of \"wall\" or \"open\"");
  expectOnlyError(with(minimalDoc(), "/output/surface_mesh", "stl"), "/output/surface_mesh",
                  "\"obj\", \"ply\" or \"none\"");
  expectOnlyError(with(minimalDoc(), "/output/up_axis", "x"), "/output/up_axis",
                  "must be one of \"y\" or \"z\", got \"x\"");
  expectOnlyError(with(minimalDoc(), "/fluids/0/shape", "cube"), "/fluids/0/shape",
                  "must be one of \"box\", \"sphere\" or \"mesh\", got \"cube\"");
  expectOnlyError(with(minimalDoc(), "/obstacles",
                       {{{"shape", "box"},
                         {"min", {0, 0, 0}},
                         {"max", {1, 1, 1}},
                         {"motion", {{"type", "spline"}}}}}),
                  "/obstacles/0/motion/type", "\"linear\" or \"keyframes\"");
}

TEST(SceneJson, MultigridPreconditionerIsAcceptedAndKept) {
  const SceneParseResult r =
      parseScene(with(minimalDoc(), "/solver/pressure/preconditioner", "multigrid"));
  ASSERT_TRUE(r.ok()) << r.errors[0].reason;
  EXPECT_EQ(r.scene->solver.pressure.preconditioner, Preconditioner::Multigrid);
  EXPECT_EQ(toJson(*r.scene)["solver"]["pressure"]["preconditioner"], "multigrid");
}

TEST(SceneJson, KeysOfAnotherShapeAreErrors) {
  expectOnlyError(with(minimalDoc(), "/fluids/0/radius", 0.1), "/fluids/0/radius",
                  "does not belong to a box shape (\"radius\" is for a sphere shape)");
  Json doc = minimalDoc();
  doc["fluids"][0] = {
      {"shape", "sphere"}, {"center", {0.5, 0.5, 0.5}}, {"radius", 0.1}, {"max", {1, 1, 1}}};
  expectOnlyError(doc, "/fluids/0/max", "does not belong to a sphere shape");
  doc["obstacles"] = {{{"shape", "mesh"}, {"mesh", "builtin:bunny"}, {"center", {0, 0, 0}}}};
  doc["fluids"][0].erase("max");
  expectOnlyError(doc, "/obstacles/0/center", "does not belong to a mesh shape");
  doc["obstacles"][0].erase("center");
  doc["obstacles"][0]["mesh"] = "";
  expectOnlyError(doc, "/obstacles/0/mesh", "must name a mesh");
  doc["obstacles"][0].erase("mesh");
  expectOnlyError(doc, "/obstacles/0/mesh", "is required");
  // An unknown kind reports only the kind, not each of its keys.
  expectOnlyError(with(minimalDoc(), "/fluids/0/shape", "cylinder"), "/fluids/0/shape",
                  "got \"cylinder\"");
}

TEST(SceneJson, TransformScaleIsANumberOrThreeNumbers) {
  EXPECT_EQ(parseOk(with(minimalDoc(), "/fluids/0/transform", {{"scale", 0.5}}))
                .fluids[0]
                .shape.transform.scale,
            Vec3d::Constant(0.5));
  EXPECT_EQ(parseOk(with(minimalDoc(), "/fluids/0/transform/scale", {1, 2, 0.5}))
                .fluids[0]
                .shape.transform.scale,
            Vec3d(1, 2, 0.5));
  expectOnlyError(with(minimalDoc(), "/fluids/0/transform/scale", 0), "/fluids/0/transform/scale",
                  "between 1e-06 and 1000000 (got 0)");
  expectOnlyError(with(minimalDoc(), "/fluids/0/transform/scale", {1, -1, 1}),
                  "/fluids/0/transform/scale/1", "between 1e-06 and 1000000 (got -1)");
  expectOnlyError(with(minimalDoc(), "/fluids/0/transform/scale", "big"),
                  "/fluids/0/transform/scale",
                  "must be a positive number or an array of 3 positive numbers, got a string");
  expectOnlyError(with(minimalDoc(), "/fluids/0/transform/rotate", {0, 90, 0}),
                  "/fluids/0/transform/rotate", "did you mean \"rotate_deg\"?");
}

TEST(SceneJson, MotionIsNotAllowedOnFluids) {
  expectOnlyError(
      with(minimalDoc(), "/fluids/0/motion", {{"type", "linear"}, {"velocity", {1, 0, 0}}}),
      "/fluids/0/motion", "use an emitter with a motion");
}

TEST(SceneJson, ShapesOutsideTheDomainAreErrors) {
  // Domain [0,1]^3; a box at [2,3]^3.
  expectOnlyError(with(with(minimalDoc(), "/fluids/0/min", {2, 2, 2}), "/fluids/0/max", {3, 3, 3}),
                  "/fluids/0", "lies outside the domain ([0, 0, 0] to [1, 1, 1])");
  // Sphere at z = -0.2 with radius 0.1 reaches z = -0.1 only; with radius 0.3 it pokes in.
  Json doc = minimalDoc();
  doc["fluids"][0] = {{"shape", "sphere"}, {"center", {0.5, 0.5, -0.2}}, {"radius", 0.1}};
  expectOnlyError(doc, "/fluids/0", "lies outside the domain");
  doc["fluids"][0]["radius"] = 0.3;
  parseOk(doc);
  // The transform counts: 180 degrees about z takes x in [0.5, 1] to [-1, -0.5].
  doc = with(minimalDoc(), "/fluids/0/min", {0.5, 0.4, 0.4});
  doc["fluids"][0]["max"] = {1, 0.6, 0.6};
  parseOk(doc);
  doc["fluids"][0]["transform"] = {{"rotate_deg", {0, 0, 180}}};
  expectOnlyError(doc, "/fluids/0", "lies outside");
  doc["fluids"][0]["transform"] = {{"translate", {-1, 0, 0}}};
  expectOnlyError(doc, "/fluids/0", "lies outside");
  // Scale 0.5 about the origin takes [0.5, 1] to [0.25, 0.5]: inside.
  doc["fluids"][0]["transform"] = {{"scale", 0.5}, {"translate", {0, 0, 0}}};
  parseOk(doc);
  // Emitters too; meshes, moving emitters and obstacles are not judged by their pose.
  Json far = {{"shape", "box"}, {"min", {5, 5, 5}}, {"max", {6, 6, 6}}};
  expectOnlyError(with(minimalDoc(), "/emitters", Json::array({far})), "/emitters/0",
                  "this emitter would emit no liquid");
  Json moving = far;
  moving["motion"] = {{"type", "linear"}, {"velocity", {-5, -5, -5}}};
  parseOk(with(minimalDoc(), "/emitters", Json::array({moving})));
  parseOk(with(minimalDoc(), "/obstacles", Json::array({far})));
  parseOk(with(
      minimalDoc(), "/emitters",
      {{{"shape", "mesh"}, {"mesh", "builtin:bunny"}, {"transform", {{"translate", {9, 9, 9}}}}}}));
}

TEST(SceneJson, EmitterTimes) {
  Json doc = minimalDoc();
  doc["time"]["duration"] = 2.0;
  doc["emitters"] = {{{"shape", "sphere"}, {"center", {0.5, 0.9, 0.5}}, {"radius", 0.05}}};
  const Scene s = parseOk(doc);
  EXPECT_DOUBLE_EQ(s.emitters[0].start, 0.0);
  EXPECT_DOUBLE_EQ(s.emitters[0].end, 2.0);  // the duration
  doc["emitters"][0]["start"] = 0.5;
  doc["emitters"][0]["end"] = 0.5;
  expectOnlyError(doc, "/emitters/0/end", "must be greater than start (0.5 s), got 0.5");
  doc["emitters"][0]["start"] = -1;
  doc["emitters"][0].erase("end");
  expectOnlyError(doc, "/emitters/0/start", "must be a number between 0 and 100000 (got -1)");
  doc["emitters"][0]["start"] = 3;
  expectOnlyError(doc, "/emitters/0/start", "must be less than the duration (2 s)");
  doc["emitters"][0]["end"] = 4;
  EXPECT_DOUBLE_EQ(parseOk(doc).emitters[0].end, 4.0);
}

TEST(SceneJson, KeyframeErrors) {
  const Json box = {{"shape", "box"}, {"min", {0.6, 0, 0.4}}, {"max", {0.8, 0.2, 0.6}}};
  const auto withMotion = [&](const Json& motion) {
    Json o = box;
    o["motion"] = motion;
    return with(minimalDoc(), "/obstacles", Json::array({o}));
  };
  expectOnlyError(withMotion({{"type", "keyframes"}, {"keys", Json::array()}}),
                  "/obstacles/0/motion/keys", "must hold at least one key");
  expectOnlyError(withMotion({{"type", "keyframes"}}), "/obstacles/0/motion/keys", "is required");
  expectOnlyError(withMotion({{"type", "keyframes"}, {"keys", {{{"t", -1}}}}}),
                  "/obstacles/0/motion/keys/0/t", "must be a number between 0 and 100000 (got -1)");
  expectOnlyError(withMotion({{"type", "keyframes"}, {"keys", {{{"translate", {0, 0, 0}}}}}}),
                  "/obstacles/0/motion/keys/0/t", "is required");
  expectOnlyError(withMotion({{"type", "keyframes"}, {"keys", {{{"t", 0}, {"tx", 1}}}}}),
                  "/obstacles/0/motion/keys/0/tx", "unknown key");
  expectOnlyError(
      withMotion({{"type", "keyframes"}, {"keys", {{{"t", 1}}, {{"t", 0}}, {{"t", 1.0}}}}}),
      "/obstacles/0/motion/keys/2/t",
      "duplicates the time of /obstacles/0/motion/keys/0/t; each key needs its own t");
  expectOnlyError(
      withMotion({{"type", "keyframes"}, {"keys", {{{"t", 0}}}}, {"velocity", {1, 0, 0}}}),
      "/obstacles/0/motion/velocity",
      "does not belong to a keyframes motion (\"velocity\" is for a linear motion)");
  expectOnlyError(
      withMotion({{"type", "linear"}, {"velocity", {1, 0, 0}}, {"keys", Json::array()}}),
      "/obstacles/0/motion/keys", "does not belong to a linear motion");
  expectOnlyError(withMotion({{"type", "linear"}}), "/obstacles/0/motion/velocity", "is required");
  expectOnlyError(withMotion({{"velocity", {1, 0, 0}}}), "/obstacles/0/motion/type", "is required");
}

TEST(SceneJson, KeyframesAreSortedAndDefaultToTheTransform) {
  Json o = {{"shape", "mesh"},
            {"mesh", "builtin:bunny"},
            {"transform", {{"translate", {0.7, 0, 0.1}}, {"rotate_deg", {0, 90, 0}}}},
            {"motion",
             {{"type", "keyframes"},
              {"keys",
               {{{"t", 2}, {"translate", {0.7, 0.4, 0.1}}},
                {{"t", 0}},
                {{"t", 1}, {"rotate_deg", {0, 0, 45}}}}}}}};
  const Scene s = parseOk(with(minimalDoc(), "/obstacles", Json::array({o})));
  const auto& keys = s.obstacles[0].motion.keys;
  ASSERT_EQ(keys.size(), 3u);
  EXPECT_DOUBLE_EQ(keys[0].t, 0.0);
  EXPECT_DOUBLE_EQ(keys[1].t, 1.0);
  EXPECT_DOUBLE_EQ(keys[2].t, 2.0);
  EXPECT_EQ(keys[0].translate, Vec3d(0.7, 0, 0.1));
  EXPECT_EQ(keys[0].rotateDeg, Vec3d(0, 90, 0));
  EXPECT_EQ(keys[1].translate, Vec3d(0.7, 0, 0.1));
  EXPECT_EQ(keys[1].rotateDeg, Vec3d(0, 0, 45));
  EXPECT_EQ(keys[2].translate, Vec3d(0.7, 0.4, 0.1));
  EXPECT_EQ(keys[2].rotateDeg, Vec3d(0, 90, 0));
}

TEST(SceneJson, EveryNumberTheSolverReadsIsBounded) {
  // issue 13: a fluid at 4e38 m/s (beyond float) or 1e100 m/s passed validation and crashed
  // the solver; each is refused at the element that holds it.
  expectOnlyError(with(minimalDoc(), "/fluids/0/velocity", {4e38, 0, 0}), "/fluids/0/velocity/0",
                  "must be a number between -1000 and 1000 (got 4e+38)");
  expectOnlyError(with(minimalDoc(), "/fluids/0/velocity", {0, -1e100, 0}), "/fluids/0/velocity/1",
                  "between -1000 and 1000");
  parseOk(with(minimalDoc(), "/fluids/0/velocity", {1000, -1000, 1000}));
  expectOnlyError(with(minimalDoc(), "/gravity", {0, -1e308, 0}), "/gravity/1",
                  "must be a number between -1000 and 1000");
  // A 1e308 domain, and one too small to hold a flow this solver models.
  expectOnlyError(with(minimalDoc(), "/domain/max", {1e308, 1, 1}), "/domain/max/0",
                  "between -100000 and 100000");
  expectOnlyError(with(minimalDoc(), "/domain/max", {1e-4, 1e-4, 1e-4}), "/domain/max",
                  "makes the longest side of the domain 0.0001 m; it must be at least 0.001 m");
  expectOnlyError(with(minimalDoc(), "/fluids/0/transform", {{"scale", 1e7}}),
                  "/fluids/0/transform/scale", "between 1e-06 and 1000000");
  expectOnlyError(with(minimalDoc(), "/fluids/0/transform", {{"rotate_deg", {0, 1e9, 0}}}),
                  "/fluids/0/transform/rotate_deg/1", "between -36000 and 36000");
  Json sphere = minimalDoc();
  sphere["fluids"][0] = {{"shape", "sphere"}, {"center", {0.5, 0.5, 0.5}}, {"radius", 1e6}};
  expectOnlyError(sphere, "/fluids/0/radius", "greater than 0 and at most 100000");

  Json emitter = minimalDoc();
  emitter["emitters"] = {{{"shape", "sphere"},
                          {"center", {0.5, 0.5, 0.5}},
                          {"radius", 0.1},
                          {"velocity", {0, -2000, 0}},
                          {"end", 1e9}}};
  const SceneParseResult r = parseScene(emitter);
  ASSERT_EQ(r.errors.size(), 2u) << listErrors(r);
  EXPECT_EQ(r.errors[0].pointer, "/emitters/0/velocity/1");
  EXPECT_EQ(r.errors[1].pointer, "/emitters/0/end");

  Json spin = minimalDoc();
  spin["obstacles"] = {
      {{"shape", "box"},
       {"min", {0, 0, 0}},
       {"max", {0.1, 0.1, 0.1}},
       {"motion",
        {{"type", "linear"}, {"velocity", {0, 0, 0}}, {"angular_velocity_deg", {0, 0, 4e4}}}}}};
  expectOnlyError(spin, "/obstacles/0/motion/angular_velocity_deg/2", "between -36000 and 36000");
}

TEST(SceneJson, KeyframesMayNotMoveFasterThanALinearMotion) {
  // Keys 1 microsecond apart would give the solid a velocity of 1e5 m/s in the pressure solve.
  Json doc = minimalDoc();
  doc["obstacles"] = Json::parse(R"([{"shape": "box", "min": [0, 0, 0], "max": [0.1, 0.1, 0.1],
    "motion": {"type": "keyframes", "keys": [{"t": 0.5, "translate": [0.1, 0, 0]},
                                             {"t": 0, "translate": [0, 0, 0]},
                                             {"t": 0.500001, "translate": [0.2, 0, 0]}]}}])");
  expectOnlyError(doc, "/obstacles/0/motion/keys/2/t",
                  "moves the body 100000 m/s along an axis since t = 0.5, more than 1000 m/s");
  doc["obstacles"][0]["motion"]["keys"][2]["t"] = 0.6;  // 1 m/s
  parseOk(doc);
  doc["obstacles"][0]["motion"]["keys"][2]["rotate_deg"] = {0, 36000, 0};  // 360000 deg/s
  expectOnlyError(doc, "/obstacles/0/motion/keys/2/t", "turns the body 360000 deg/s");
}

TEST(SceneJson, SolverRanges) {
  struct Case {
    const char* pointer;
    Json bad;
    const char* requirement;
    Json good;
  };
  const std::vector<Case> cases = {
      {"/solver/flip_ratio", 1.01, "must be a number between 0 and 1", 0.0},
      {"/solver/particles_per_cell", 65, "must be an integer between 1 and 64", 64},
      {"/solver/particles_per_cell", 0, "between 1 and 64", 1},
      {"/solver/narrow_band/width", 0.5, "must be a number between 1 and 20", 20},
      {"/solver/narrow_band/combination", 0, "greater than 0 and at most 20", 3},
      {"/solver/cfl", 0, "must be a number greater than 0 and at most 20", 20},
      {"/solver/max_substeps", 1001, "must be an integer between 1 and 1000", 1},
      {"/solver/pressure/tolerance", 1, "must be a number greater than 0 and less than 1", 1e-10},
      {"/solver/pressure/max_iterations", 0, "between 1 and 100000", 100000},
      {"/solver/density", 0.5, "must be a number between 1 and 100000", 1.2},
      {"/solver/density", 1e6, "must be a number between 1 and 100000", 13534},
      {"/solver/volume_correction_gain", 0, "must be a number greater than 0 and at most 1000",
       1000},
      {"/solver/seed", -1, "must be an integer of at least 0 (got -1)", 4294967295u},
      {"/solver/seed", 4294967296u, "between 0 and 4294967295 (got 4294967296)", 0},
      {"/output/every", 2147483648u, "between 1 and 2147483647 (got 2147483648)", 1},
      {"/output/every", 0, "must be an integer of at least 1", 1000},
      {"/output/checkpoint_every", -1, "must be an integer of at least 0", 0},
  };
  for (const auto& c : cases) {
    SCOPED_TRACE(c.pointer);
    expectOnlyError(with(minimalDoc(), c.pointer, c.bad), c.pointer, c.requirement);
    parseOk(with(minimalDoc(), c.pointer, c.good));
  }
  EXPECT_EQ(parseOk(with(minimalDoc(), "/solver/seed", 4294967295u)).solver.seed, 4294967295u);
}

TEST(SceneJson, CombinationBandMustFitInTheBand) {
  expectOnlyError(with(minimalDoc(), "/solver/narrow_band", {{"width", 2}, {"combination", 2.5}}),
                  "/solver/narrow_band/combination", "must be at most width (2 cells)");
  // The default r = 2 no longer fits a band of 1.5 cells: say so where it must be set.
  expectOnlyError(with(minimalDoc(), "/solver/narrow_band", {{"width", 1.5}}),
                  "/solver/narrow_band/combination",
                  "defaults to 2 cells, more than width (1.5 cells)");
  const Scene s =
      parseOk(with(minimalDoc(), "/solver/narrow_band", {{"width", 4}, {"combination", 4}}));
  EXPECT_DOUBLE_EQ(s.solver.narrowBand.combination, 4.0);
}

TEST(SceneJson, NameIsShortPrintableText) {
  expectOnlyError(with(minimalDoc(), "/name", ""), "/name",
                  "must be 1 to 100 characters long (got 0)");
  expectOnlyError(with(minimalDoc(), "/name", std::string(101, 'a')), "/name", "(got 101)");
  expectOnlyError(with(minimalDoc(), "/name", "dam\nbreak"), "/name", "no control characters");
  // 100 two-byte characters are 100 characters, not 200.
  std::string accents;
  for (int i = 0; i < 100; ++i)
    accents += "\xc3\xa9";
  EXPECT_EQ(parseOk(with(minimalDoc(), "/name", accents)).name, accents);
  EXPECT_EQ(parseOk(with(minimalDoc(), "/name", "dam break #2")).name, "dam break #2");
}

TEST(SceneJson, EveryProblemIsReportedAtOnce) {
  Json doc = minimalDoc();
  doc["domain"]["resolution"] = 2;
  doc["time"]["fps"] = -1;
  doc["solver"] = {{"method", "sph"}, {"cfl", "3"}};
  doc["fluids"][0]["radius"] = 0.5;
  doc["colour"] = "blue";
  const SceneParseResult r = parseScene(doc);
  ASSERT_EQ(r.errors.size(), 6u) << listErrors(r);
  const std::vector<std::string> expected = {"/domain/resolution", "/time/fps",
                                             "/solver/method",     "/solver/cfl",
                                             "/fluids/0/radius",   "/colour"};
  for (std::size_t i = 0; i < expected.size(); ++i)
    EXPECT_EQ(r.errors[i].pointer, expected[i]);
  EXPECT_FALSE(r.scene.has_value());
}

TEST(SceneJson, TopLevelMustBeAnObject) {
  const SceneParseResult r = parseSceneText("[1, 2]");
  ASSERT_EQ(r.errors.size(), 1u);
  EXPECT_EQ(r.errors[0].pointer, "");
  EXPECT_EQ(r.errors[0].reason, "the scene must be a JSON object {...}, got an array");
}

TEST(SceneJson, MalformedJsonNamesTheBytePosition) {
  // The stray '}' is the 12th byte.
  const SceneParseResult r = parseSceneText(R"({"domain": })");
  ASSERT_EQ(r.errors.size(), 1u) << listErrors(r);
  EXPECT_EQ(r.errors[0].pointer, "");
  EXPECT_THAT(r.errors[0].reason,
              HasSubstr("malformed JSON at byte 12: parse error at line 1, column 12"));
  EXPECT_FALSE(parseSceneText("").ok());
}

TEST(SceneJson, DuplicateKeysInTheTextAreErrors) {
  const std::string text = R"({"domain": {"min": [0, 0, 0], "max": [1, 1, 1], "resolution": 8,
    "resolution": 16}, "time": {"duration": 1},
    "fluids": [{"shape": "box", "min": [0, 0, 0], "max": [1, 1, 1]},
               {"shape": "sphere", "center": [0.5, 0.5, 0.5], "radius": 0.1, "radius": 0.2}]})";
  const SceneParseResult r = parseSceneText(text);
  ASSERT_EQ(r.errors.size(), 2u) << listErrors(r);
  EXPECT_EQ(r.errors[0].pointer, "/domain/resolution");
  EXPECT_THAT(r.errors[0].reason, HasSubstr("appears twice"));
  EXPECT_EQ(r.errors[1].pointer, "/fluids/1/radius");
}

TEST(SceneJson, NestingBeyondTheDepthGuardIsOneProblem) {
  // One level short of the guard still reads (and is then a scene problem, not malformed).
  const std::string shallow = std::string(kMaxSceneDepth, '[') + std::string(kMaxSceneDepth, ']');
  EXPECT_FALSE(readSceneDocument(shallow).malformed);
  const SceneDocument deep = readSceneDocument(std::string(1000000, '['));
  EXPECT_TRUE(deep.malformed);
  EXPECT_EQ(deep.json, nullptr);
  ASSERT_EQ(deep.errors.size(), 1u);
  EXPECT_THAT(deep.errors[0].reason, HasSubstr("nests deeper than 32 levels"));
  EXPECT_EQ(parseSceneText(std::string(1000000, '{')).errors.size(), 1u);
}

template <class T, class Same>
void sameEach(const std::vector<T>& a, const std::vector<T>& b, Same same) {
  ASSERT_EQ(a.size(), b.size());
  for (std::size_t i = 0; i < a.size(); ++i)
    same(a[i], b[i]);
}

/// Field-by-field equality, so a field toJson forgot is caught: comparing documents alone would
/// not see it (the parser would fill the same default into both).
void expectSameScene(const Scene& a, const Scene& b) {
  EXPECT_EQ(a.name, b.name);
  EXPECT_EQ(a.domain.min, b.domain.min);
  EXPECT_EQ(a.domain.max, b.domain.max);
  EXPECT_EQ(a.domain.resolution, b.domain.resolution);
  EXPECT_EQ(a.domain.boundary, b.domain.boundary);
  EXPECT_EQ(a.gravity, b.gravity);
  EXPECT_EQ(a.time.duration, b.time.duration);
  EXPECT_EQ(a.time.fps, b.time.fps);
  const SolverSettings &s = a.solver, &t = b.solver;
  EXPECT_EQ(s.method, t.method);
  EXPECT_EQ(s.flipRatio, t.flipRatio);
  EXPECT_EQ(s.particlesPerCell, t.particlesPerCell);
  EXPECT_EQ(s.narrowBand.width, t.narrowBand.width);
  EXPECT_EQ(s.narrowBand.combination, t.narrowBand.combination);
  EXPECT_EQ(s.cfl, t.cfl);
  EXPECT_EQ(s.maxSubsteps, t.maxSubsteps);
  EXPECT_EQ(s.pressure.tolerance, t.pressure.tolerance);
  EXPECT_EQ(s.pressure.maxIterations, t.pressure.maxIterations);
  EXPECT_EQ(s.pressure.preconditioner, t.pressure.preconditioner);
  EXPECT_EQ(s.density, t.density);
  EXPECT_EQ(s.seed, t.seed);
  const auto sameShape = [](const ShapeSettings& x, const ShapeSettings& y) {
    EXPECT_EQ(x.kind, y.kind);
    EXPECT_EQ(x.min, y.min);
    EXPECT_EQ(x.max, y.max);
    EXPECT_EQ(x.center, y.center);
    EXPECT_EQ(x.radius, y.radius);
    EXPECT_EQ(x.mesh, y.mesh);
    EXPECT_EQ(x.transform.translate, y.transform.translate);
    EXPECT_EQ(x.transform.scale, y.transform.scale);
    EXPECT_EQ(x.transform.rotateDeg, y.transform.rotateDeg);
  };
  const auto sameMotion = [](const MotionSettings& x, const MotionSettings& y) {
    EXPECT_EQ(x.type, y.type);
    EXPECT_EQ(x.velocity, y.velocity);
    EXPECT_EQ(x.angularVelocityDeg, y.angularVelocityDeg);
    sameEach(x.keys, y.keys, [](const Keyframe& p, const Keyframe& q) {
      EXPECT_EQ(p.t, q.t);
      EXPECT_EQ(p.translate, q.translate);
      EXPECT_EQ(p.rotateDeg, q.rotateDeg);
    });
  };
  sameEach(a.fluids, b.fluids, [&](const FluidSettings& x, const FluidSettings& y) {
    sameShape(x.shape, y.shape);
    EXPECT_EQ(x.velocity, y.velocity);
  });
  sameEach(a.emitters, b.emitters, [&](const EmitterSettings& x, const EmitterSettings& y) {
    sameShape(x.shape, y.shape);
    sameMotion(x.motion, y.motion);
    EXPECT_EQ(x.velocity, y.velocity);
    EXPECT_EQ(x.start, y.start);
    EXPECT_EQ(x.end, y.end);
  });
  sameEach(a.obstacles, b.obstacles, [&](const ObstacleSettings& x, const ObstacleSettings& y) {
    sameShape(x.shape, y.shape);
    sameMotion(x.motion, y.motion);
  });
  const OutputSettings &o = a.output, &p = b.output;
  EXPECT_EQ(o.every, p.every);
  EXPECT_EQ(o.surfaceVdb, p.surfaceVdb);
  EXPECT_EQ(o.velocityVdb, p.velocityVdb);
  EXPECT_EQ(o.surfaceMesh, p.surfaceMesh);
  EXPECT_EQ(o.fieldsH5, p.fieldsH5);
  EXPECT_EQ(o.particlesH5, p.particlesH5);
  EXPECT_EQ(o.previewPng, p.previewPng);
  EXPECT_EQ(o.checkpointEvery, p.checkpointEvery);
}

/// Every setting away from its default, every shape and motion kind.
Scene richScene() {
  Scene s;
  s.name = "round trip";
  s.domain.min = Vec3d(-1, 0, 0.5);
  s.domain.max = Vec3d(1, 1.5, 1);
  s.domain.resolution = 48;
  s.domain.boundary = {Boundary::Open, Boundary::Wall, Boundary::Wall,
                       Boundary::Wall, Boundary::Open, Boundary::Wall};
  s.gravity = Vec3d(0.1, -3.7, 0);
  s.time.duration = 1.7;
  s.time.fps = 24;
  s.solver.method = Method::Apic;
  s.solver.flipRatio = 0.95;
  s.solver.particlesPerCell = 12;
  s.solver.narrowBand = {4.5, 3.25};
  s.solver.cfl = 1.5;
  s.solver.maxSubsteps = 40;
  s.solver.pressure = {1e-8, 5000, Preconditioner::None};
  s.solver.density = 997.05;
  s.solver.seed = 123456789;
  FluidSettings f;
  f.shape.kind = ShapeKind::Box;
  f.shape.min = Vec3d(-1, 0, 0.5);
  f.shape.max = Vec3d(-0.2, 0.6, 1);
  f.shape.transform.rotateDeg = Vec3d(0, 0, 10);
  f.velocity = Vec3d(0.5, 0, 0);
  s.fluids.push_back(f);
  f.shape.kind = ShapeKind::Mesh;
  f.shape.min = Vec3d::Zero();
  f.shape.max = Vec3d::Ones();
  f.shape.mesh = "parts/blob.obj";
  f.shape.transform = {Vec3d(0.1, 0.2, 0.7), Vec3d(0.5, 0.25, 2), Vec3d(10, 20, 30)};
  s.fluids.push_back(f);
  EmitterSettings e;
  e.shape.kind = ShapeKind::Sphere;
  e.shape.center = Vec3d(0, 1.2, 0.75);
  e.shape.radius = 0.1 / 3;
  e.velocity = Vec3d(0, -2, 0);
  e.start = 0.25;
  e.end = 1.1;
  e.motion.type = MotionSettings::Type::Linear;
  e.motion.velocity = Vec3d(0.3, 0, 0);
  e.motion.angularVelocityDeg = Vec3d(0, 45, 0);
  s.emitters.push_back(e);
  ObstacleSettings o;
  o.shape.kind = ShapeKind::Mesh;
  o.shape.mesh = "builtin:bunny";
  o.shape.transform = {Vec3d(0.7, 0, 0.75), Vec3d::Constant(0.03), Vec3d(0, 90, 0)};
  o.motion.type = MotionSettings::Type::Keyframes;
  o.motion.keys = {{0, Vec3d(0.7, 0, 0.75), Vec3d(0, 90, 0)},
                   {1, Vec3d(0.7, 0.4, 0.75), Vec3d(0, 180, 0)}};
  s.obstacles.push_back(o);
  o.shape = ShapeSettings{};
  o.shape.kind = ShapeKind::Box;
  o.shape.min = Vec3d(0.2, 0, 0.5);
  o.shape.max = Vec3d(0.3, 0.3, 1);
  o.motion = MotionSettings{};
  s.obstacles.push_back(o);
  s.output.every = 5;
  s.output.velocityVdb = s.output.velocityInSurface = true;
  s.output.surfaceMesh = MeshFormat::Ply;
  s.output.fieldsH5 = s.output.particlesH5 = true;
  s.output.previewPng = false;
  s.output.checkpointEvery = 0;
  s.output.upAxis = UpAxis::Z;
  return s;
}

TEST(SceneJson, NormalisedDocumentRoundTrips) {
  const Scene s = richScene();
  const Json doc = toJson(s);
  const SceneParseResult r = parseScene(doc);
  ASSERT_TRUE(r.ok()) << listErrors(r) << doc.dump(2);
  expectSameScene(*r.scene, s);
  EXPECT_EQ(toJson(*r.scene), doc);
  // Through text as well: the numbers survive printing (0.1/3 has 17 significant digits).
  const SceneParseResult fromText = parseSceneText(doc.dump(2));
  ASSERT_TRUE(fromText.ok()) << listErrors(fromText);
  expectSameScene(*fromText.scene, s);
  // A static obstacle has no "motion"; a moving one has every motion field.
  EXPECT_FALSE(doc["obstacles"][1].contains("motion"));
  EXPECT_EQ(doc["emitters"][0]["motion"]["angular_velocity_deg"], Json::array({0.0, 45.0, 0.0}));
}

TEST(SceneJson, NormalisedDocumentFillsDefaults) {
  Json in = minimalDoc();
  in["time"]["duration"] = 2.5;
  in["emitters"] = {{{"shape", "sphere"}, {"center", {0.5, 0.9, 0.5}}, {"radius", 0.05}}};
  in["obstacles"] = {{{"shape", "box"},
                      {"min", {0.6, 0, 0}},
                      {"max", {0.8, 0.2, 0.2}},
                      {"transform", {{"translate", {0.1, 0, 0}}}},
                      {"motion", {{"type", "keyframes"}, {"keys", {{{"t", 0}}}}}}}};
  const Scene s = parseOk(in);
  const Json out = toJson(s);
  EXPECT_EQ(out["name"], "scene");
  EXPECT_EQ(out["domain"]["resolution"], 64);
  EXPECT_EQ(out["domain"]["boundary"]["y+"], "open");
  EXPECT_EQ(out["time"]["fps"], 30.0);
  EXPECT_EQ(out["emitters"][0]["end"], 2.5);
  EXPECT_EQ(out["emitters"][0]["start"], 0.0);
  EXPECT_EQ(out["obstacles"][0]["motion"]["keys"][0]["translate"], Json::array({0.1, 0.0, 0.0}));
  EXPECT_EQ(out["obstacles"][0]["motion"]["keys"][0]["rotate_deg"], Json::array({0.0, 0.0, 0.0}));
  EXPECT_EQ(out["fluids"][0]["transform"]["scale"], Json::array({1.0, 1.0, 1.0}));
  EXPECT_EQ(out["solver"]["pressure"]["preconditioner"], "multigrid");
  EXPECT_EQ(out["output"]["surface_mesh"], "obj");
  expectSameScene(parseOk(out), s);
}

TEST(SceneJson, DesignExampleParses) {
  // docs/ARCHITECTURE.md section 3, verbatim.
  const std::string text = R"({
  "name": "dam_break",
  "domain": {"min": [0, 0, 0], "max": [1, 1, 0.25], "resolution": 64,
             "boundary": {"x-": "wall", "x+": "wall", "y-": "wall", "y+": "open", "z-": "wall", "z+": "wall"}},
  "gravity": [0, -9.81, 0],
  "time": {"duration": 2.0, "fps": 30},
  "solver": {"method": "nbflip", "flip_ratio": 0.97, "particles_per_cell": 8,
             "narrow_band": {"width": 3, "combination": 2},
             "cfl": 3.0, "max_substeps": 16,
             "pressure": {"tolerance": 1e-6, "max_iterations": 1000, "preconditioner": "mic0"}},
  "fluids":    [{"shape": "box", "min": [0, 0, 0], "max": [0.25, 0.5, 0.25], "velocity": [0, 0, 0]}],
  "emitters":  [{"shape": "sphere", "center": [0.5, 0.9, 0.125], "radius": 0.05, "velocity": [0, -1, 0],
                 "start": 0.0, "end": 1.0}],
  "obstacles": [{"shape": "mesh", "mesh": "builtin:bunny",
                 "transform": {"translate": [0.7, 0, 0.125], "scale": 0.03, "rotate_deg": [0, 90, 0]},
                 "motion": {"type": "keyframes", "keys": [{"t": 0, "translate": [0.7, 0, 0.125]},
                                                          {"t": 1, "translate": [0.7, 0.4, 0.125]}]}}],
  "output": {"every": 1, "surface_vdb": true, "velocity_vdb": false, "surface_mesh": "obj",
             "fields_h5": false, "particles_h5": false, "preview_png": true, "checkpoint_every": 10}
})";
  const SceneParseResult r = parseSceneText(text);
  ASSERT_TRUE(r.ok()) << listErrors(r);
  const Scene& s = *r.scene;
  EXPECT_EQ(s.name, "dam_break");
  EXPECT_EQ(s.time.frameCount(), 60);
  // Cell size 1/64; cells 64 x 64 x 16.
  EXPECT_EQ(s.domain.geometry().cells, Vec3i(64, 64, 16));
  EXPECT_DOUBLE_EQ(s.emitters[0].end, 1.0);
  EXPECT_EQ(s.obstacles[0].shape.transform.scale, Vec3d::Constant(0.03));
  ASSERT_EQ(s.obstacles[0].motion.keys.size(), 2u);
  EXPECT_EQ(s.obstacles[0].motion.keys[1].translate, Vec3d(0.7, 0.4, 0.125));
  EXPECT_EQ(s.obstacles[0].motion.keys[1].rotateDeg, Vec3d(0, 90, 0));
}

TEST(SceneOverrides, FramesMethodResolution) {
  Scene s = parseOk(minimalDoc());
  SceneOverrides o;
  o.frames = 45;
  o.method = Method::Flip;
  o.resolution = 32;
  EXPECT_TRUE(applyOverrides(s, o).empty());
  EXPECT_DOUBLE_EQ(s.time.duration, 1.5);  // 45 frames at 30 fps
  EXPECT_EQ(s.time.frameCount(), 45);
  EXPECT_EQ(s.solver.method, Method::Flip);
  EXPECT_EQ(s.domain.resolution, 32);
}

TEST(SceneOverrides, BadOverridesNameTheFieldAndChangeNothing) {
  const Scene original = parseOk(minimalDoc());
  Scene s = original;
  SceneOverrides o;
  o.frames = 0;
  o.resolution = 3;
  o.method = Method::Pic;
  const auto errors = applyOverrides(s, o);
  ASSERT_EQ(errors.size(), 2u);
  EXPECT_EQ(errors[0].pointer, "/time/duration");
  EXPECT_EQ(errors[0].reason, "--frames must be an integer between 1 and 100000 (got 0)");
  EXPECT_EQ(errors[1].pointer, "/domain/resolution");
  EXPECT_THAT(errors[1].reason, HasSubstr("between 4 and 1024 (got 3)"));
  expectSameScene(s, original);

  SceneLimits tight;
  tight.maxFrames = 50;
  tight.maxCells = 1000;  // 10^3 fits, 11^3 = 1331 does not
  o = {};
  o.frames = 51;
  EXPECT_EQ(applyOverrides(s, o, tight).at(0).pointer, "/time/duration");
  o = {};
  o.resolution = 11;
  const auto cells = applyOverrides(s, o, tight);
  ASSERT_EQ(cells.size(), 1u);
  EXPECT_THAT(cells[0].reason, HasSubstr("11 x 11 x 11 = 1331 cells"));
  o.resolution = 10;
  EXPECT_TRUE(applyOverrides(s, o, tight).empty());
  EXPECT_EQ(s.domain.resolution, 10);
  o = {};
  o.method = static_cast<Method>(99);
  EXPECT_EQ(applyOverrides(s, o).at(0).pointer, "/solver/method");
}

TEST(SceneJson, ParseMethod) {
  EXPECT_EQ(parseMethod("pic"), Method::Pic);
  EXPECT_EQ(parseMethod("flip"), Method::Flip);
  EXPECT_EQ(parseMethod("apic"), Method::Apic);
  EXPECT_EQ(parseMethod("nbflip"), Method::NbFlip);
  EXPECT_EQ(parseMethod("FLIP"), std::nullopt);
  EXPECT_EQ(parseMethod(""), std::nullopt);
}

}  // namespace
}  // namespace nbflip
