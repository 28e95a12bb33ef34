// The tools users open a run with: the XDMF side files as XML against their HDF5 files (always),
// ParaView's pvpython reading phi and the particles through them, and Blender importing the mesh
// and VDB sequences with client_examples/blender_import.py (where those are installed;
// scripts/setup.sh installs both).
#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include <fstream>

#include "RunFixture.h"

namespace nbflip {
namespace {

const std::string kSource = NBFLIP_SOURCE_DIR;

Scene smallRun(UpAxis up) {
  Scene s = testing::outputScene(Vec3d(1, 1, 0.5), 16, Vec3d(0, 0, 0), Vec3d(0.3, 0.5, 0.5), 3);
  s.output.upAxis = up;
  return s;
}

TEST(ViewerTools, XdmfIsXmlThatMatchesItsHdf5Files) {
  if (testing::shell("/usr/bin/python3 -c 'import h5py'").first != 0)
    GTEST_SKIP() << "/usr/bin/python3 cannot import h5py (scripts/setup.sh installs python3-h5py)";
  testing::RunDir dir;
  for (UpAxis up : {UpAxis::Y, UpAxis::Z}) {
    const auto out = dir / toString(up);
    testing::runScene(smallRun(up), out);
    const auto [rc, text] =
        testing::shell("/usr/bin/python3 " + kSource + "/tests/outputs/xdmf_check.py " +
                       (out / "frames").string() + " " + toString(up));
    EXPECT_EQ(rc, 0) << text;
    EXPECT_NE(text.find("ok: 8 XDMF files"), std::string::npos) << text;
  }
}

TEST(ViewerTools, ParaViewReadsPhiAndParticlesThroughXdmf) {
  if (!testing::haveProgram("pvpython"))
    GTEST_SKIP() << "pvpython is not installed (scripts/setup.sh installs paraview)";
  testing::RunDir dir;
  for (UpAxis up : {UpAxis::Y, UpAxis::Z}) {
    const auto run = dir / toString(up);
    testing::runScene(smallRun(up), run);
    const auto [rc, text] =
        testing::shell("pvpython --force-offscreen-rendering " + kSource +
                       "/tests/outputs/paraview_read.py " + (run / "frames").string());
    EXPECT_EQ(rc, 0) << text;
    EXPECT_NE(text.find("ok: ParaView read 4 fields and 4 particles files"), std::string::npos)
        << text;
  }
}

/// Blender's view of a run: the JSON report of blender_import.py.
nlohmann::json importIntoBlender(const std::filesystem::path& run) {
  const auto report = run / "blender.json";
  const auto [rc, text] = testing::shell("blender -b --factory-startup --python " + kSource +
                                         "/client_examples/blender_import.py -- " + run.string() +
                                         " --start 1 --report " + report.string());
  EXPECT_EQ(rc, 0) << text;
  std::ifstream in(report);
  if (!in) {
    ADD_FAILURE() << "no report: " << text;
    return {};
  }
  return nlohmann::json::parse(in);
}

TEST(ViewerTools, BlenderImportLinesUpMeshAndVolumeOnEveryFrame) {
  if (!testing::haveProgram("blender"))
    GTEST_SKIP() << "blender is not installed (scripts/setup.sh installs it)";
  testing::RunDir dir;
  for (UpAxis up : {UpAxis::Y, UpAxis::Z}) {
    const auto run = dir / toString(up);
    const Scene scene = smallRun(up);
    testing::runScene(scene, run);
    const nlohmann::json r = importIntoBlender(run);
    ASSERT_FALSE(r.is_null());
    EXPECT_EQ(r["fps"], 30.0);
    EXPECT_EQ(r["frame_start"], 1);
    EXPECT_EQ(r["frame_end"], 4);  // frames 0..3
    ASSERT_EQ(r["meshes"].size(), 4u);
    ASSERT_EQ(r["volumes"].size(), 1u);  // one sequence of 4 files
    EXPECT_EQ(r["volumes"][0]["files"], 4);
    // The volume object turns y-up VDB space by +90 degrees about x, exactly as the OBJ importer
    // turns the mesh (the io tests show the VDB and the mesh agree in the files' own frame);
    // z-up files are taken as they are.
    const auto& m = r["volumes"][0]["matrix"];
    const double c = up == UpAxis::Y ? 0.0 : 1.0, sn = up == UpAxis::Y ? 1.0 : 0.0;
    const double expected[3][3] = {{1, 0, 0}, {0, c, -sn}, {0, sn, c}};
    for (int i = 0; i < 3; ++i)
      for (int j = 0; j < 3; ++j)
        EXPECT_NEAR(m[i][j].get<double>(), expected[i][j], 1e-6) << i << "," << j;
    for (int frame = 0; frame <= 3; ++frame) {
      const auto& shown = r["bounds"][std::to_string(frame)];
      // Exactly this frame's mesh is visible on Blender frame 1 + frame, and the volume.
      ASSERT_EQ(shown["mesh"].size(), 1u) << "frame " << frame;
      EXPECT_EQ(shown["mesh"][0]["object"], "surface_000" + std::to_string(frame));
      ASSERT_EQ(shown["volume"].size(), 1u) << "frame " << frame;
      const auto& mesh = shown["mesh"][0]["bounds"];
      const auto& volume = shown["volume"][0]["bounds"];
      for (int a = 0; a < 3; ++a) {
        // Blender bounds a volume by its active leaf nodes (8^3 voxels), so its box holds the
        // mesh with up to a leaf and the band to spare on each side.
        const double slack = (8.0 + scene.solver.narrowBand.width + 1.0) / 16.0;
        EXPECT_LE(volume[0][a].get<double>(), mesh[0][a].get<double>() + 1e-4) << "axis " << a;
        EXPECT_GE(volume[1][a].get<double>(), mesh[1][a].get<double>() - 1e-4) << "axis " << a;
        EXPECT_NEAR(volume[0][a].get<double>(), mesh[0][a].get<double>(), slack) << "axis " << a;
        EXPECT_NEAR(volume[1][a].get<double>(), mesh[1][a].get<double>(), slack) << "axis " << a;
      }
      // In Blender z is up whatever the files' convention: the column (0.5 m high, 0.5 m deep
      // along the solver's z) stands on z = 0 and spans y in [-0.5, 0], x in [0, 0.3].
      EXPECT_NEAR(mesh[0][2].get<double>(), 0.0, 1e-4);
      EXPECT_NEAR(mesh[0][1].get<double>(), -0.5, 1e-4);
      EXPECT_NEAR(mesh[1][1].get<double>(), 0.0, 1e-4);
      EXPECT_NEAR(mesh[0][0].get<double>(), 0.0, 1e-4);
      if (frame == 0) {
        EXPECT_NEAR(mesh[1][2].get<double>(), 0.5, 1.5 / 16);
      }
    }
  }
}

}  // namespace
}  // namespace nbflip
