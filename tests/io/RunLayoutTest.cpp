// The run directory's names, both ways: what the frame loop writes is what nbflipd serves.
#include <gtest/gtest.h>

#include <set>

#include "solver/io/RunLayout.h"

namespace nbflip {
namespace {

TEST(RunLayout, NamesTheContractFiles) {
  const RunLayout run("out");
  EXPECT_EQ(run.sceneFile().generic_string(), "out/scene.json");
  EXPECT_EQ(run.statsFile().generic_string(), "out/stats.jsonl");
  EXPECT_EQ(run.checkpointFile().generic_string(), "out/checkpoint.h5");
  EXPECT_EQ(run.framesDir().generic_string(), "out/frames");
  EXPECT_EQ(run.frameFile({FrameFile::SurfaceVdb, 7}).generic_string(),
            "out/frames/surface_0007.vdb");
  EXPECT_EQ(run.frameFile({FrameFile::PreviewPng, 12345}).generic_string(),
            "out/frames/preview_12345.png");
  EXPECT_THROW(run.frameFile({FrameFile::SurfaceVdb, -1}), std::invalid_argument);
}

TEST(RunLayout, EveryKindRoundTrips) {
  std::set<std::string> names;
  for (const FrameFileKind& k : kFrameFileKinds) {
    const std::string name = publicName(k.file);
    EXPECT_TRUE(names.insert(name).second) << "two kinds share " << name;
    EXPECT_EQ(frameFileFromPublicName(name), k.file);
    for (const int frame : {0, 7, 12345}) {
      const auto parsed = parseRunRelativeName(runRelativeName({k.file, frame}));
      ASSERT_TRUE(parsed) << name << " " << frame;
      EXPECT_EQ(parsed->file, k.file);
      EXPECT_EQ(parsed->frame, frame);
    }
  }
  EXPECT_EQ(names.size(), std::size(kFrameFileKinds));
  EXPECT_EQ(publicFrameFileNames(),
            "surface.vdb, velocity.vdb, surface.obj, surface.ply, fields.h5, fields.xmf, "
            "particles.h5, particles.xmf, preview.png");
}

TEST(RunLayout, PublicNamesAreAWhitelist) {
  EXPECT_EQ(frameFileFromPublicName("particles.h5"), FrameFile::ParticlesH5);
  for (const char* bad : {"../scene.json", "checkpoint.h5", "surface.vdb/..", "surface", ".vdb",
                          "surface.vdbx", "xsurface.vdb", "stats.jsonl", ""})
    EXPECT_FALSE(frameFileFromPublicName(bad)) << bad;
}

TEST(RunLayout, ParsesOnlyFrameFilesOfKnownKinds) {
  const auto p = parseRunRelativeName("frames/particles_0010.h5");
  ASSERT_TRUE(p);
  EXPECT_EQ(p->file, FrameFile::ParticlesH5);
  EXPECT_EQ(p->frame, 10);
  for (const char* bad : {"checkpoint.h5", "frames/surface_00x3.vdb", "frames/secret_0003.txt",
                          "frames/surface_3.vdb", "frames/surface_00003.vdb", "surface_0003.vdb",
                          "frames/surface_0003.vdb.tmp", "frames/.surface_0003.vdb",
                          "frames/surface_99999999999.vdb", "meshes/surface_0003.vdb"})
    EXPECT_FALSE(parseRunRelativeName(bad)) << bad;
}

}  // namespace
}  // namespace nbflip
