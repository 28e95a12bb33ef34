#include "solver/io/PreviewImage.h"

#include <gtest/gtest.h>
#include <png.h>
#include <tbb/global_control.h>

#include <chrono>

#include "IoTestUtil.h"

namespace nbflip {
namespace {

/// Decodes a PNG file with libpng's simplified reader into 8-bit RGB.
PreviewImage decodePng(const std::filesystem::path& path) {
  png_image png{};
  png.version = PNG_IMAGE_VERSION;
  if (!png_image_begin_read_from_file(&png, path.c_str())) {
    ADD_FAILURE() << "libpng cannot open " << path << ": " << png.message;
    return {};
  }
  png.format = PNG_FORMAT_RGB;
  PreviewImage img;
  img.width = static_cast<int>(png.width);
  img.height = static_cast<int>(png.height);
  img.rgb.resize(PNG_IMAGE_SIZE(png));
  if (!png_image_finish_read(&png, nullptr, img.rgb.data(), 0, nullptr)) {
    ADD_FAILURE() << "libpng cannot decode " << path << ": " << png.message;
  }
  return img;
}

/// Pixels whose hue is that of the liquid (blue dominant) or of the solid (orange: red well
/// above blue). Shading scales the colour, so compare channels rather than exact values.
struct Census {
  int liquid = 0, solid = 0, other = 0;
};
Census census(const PreviewImage& img) {
  Census c;
  for (int y = 0; y < img.height; ++y) {
    for (int x = 0; x < img.width; ++x) {
      const auto p = img.pixel(x, y);
      if (p[2] > p[0] + 60) {
        ++c.liquid;
      } else if (p[0] > p[2] + 80) {
        ++c.solid;
      } else {
        ++c.other;
      }
    }
  }
  return c;
}

class Preview : public testing::SphereLiquidTest {
 protected:
  NodeField noSolid = makeNodeField(g, 1e6f);
};

TEST_F(Preview, DecodesToDefaultSizeWithLiquidInTheMiddle) {
  const auto path = dir / "preview_0000.png";
  const std::uint64_t bytes = writePreviewPng(path, renderPreview(phi, noSolid));
  EXPECT_EQ(bytes, std::filesystem::file_size(path));
  const PreviewImage img = decodePng(path);
  ASSERT_EQ(img.width, 512);
  ASSERT_EQ(img.height, 384);
  const Census c = census(img);
  // The box fills ~90% of the frame, so the sphere (diameter half the box side) projects near the
  // image centre as a disc of ~55 px radius: ~9500 liquid pixels measured, bounds kept loose.
  const auto centre = img.pixel(256, 192);
  EXPECT_GT(centre[2], centre[0] + 60)
      << int(centre[0]) << "," << int(centre[1]) << "," << int(centre[2]);
  EXPECT_GT(c.liquid, 3000);
  EXPECT_LT(c.liquid, 30000);
  EXPECT_EQ(c.solid, 0);
  // Shading varies across the sphere (not a flat disc) and the corner is background.
  const auto a = img.pixel(256, 170), b = img.pixel(256, 214);
  EXPECT_NE(a, b);
  EXPECT_EQ(img.pixel(0, 0), img.pixel(511, 0));
}

TEST_F(Preview, ObstacleHasItsOwnColourAndEmptyDomainHasNoLiquid) {
  const NodeField solid = testing::sphereNodePhi(g, Vec3d(0.5, 0.15, 0.5), 0.12);
  const CellField liquid = testing::sphereCellPhi(g, Vec3d(0.5, 0.7, 0.5), 0.15);
  const Census both = census(renderPreview(liquid, solid));
  EXPECT_GT(both.solid, 1000);
  EXPECT_GT(both.liquid, 1000);

  const CellField dry = makeCellField(g, 1.0f);
  const Census empty = census(renderPreview(dry, noSolid));
  EXPECT_EQ(empty.liquid, 0);
  EXPECT_EQ(empty.solid, 0);
}

TEST_F(Preview, LiquidAgainstTheWallsIsCutFlat) {
  // A full box of liquid: every ray entering the domain starts inside the liquid.
  const CellField full = makeCellField(g, -1.0f);
  const PreviewImage img = renderPreview(full, noSolid, 128, 96);
  const Census c = census(img);
  EXPECT_GT(c.liquid, 128 * 96 / 5);
}

TEST_F(Preview, SameImageOnOneThreadAndMany) {
  const NodeField solid = testing::sphereNodePhi(g, Vec3d(0.3, 0.2, 0.6), 0.1);
  const PreviewImage many = renderPreview(phi, solid, 160, 120);
  PreviewImage one;
  {
    tbb::global_control serial(tbb::global_control::max_allowed_parallelism, 1);
    one = renderPreview(phi, solid, 160, 120);
  }
  EXPECT_EQ(many.rgb, one.rgb);
}

TEST_F(Preview, BadInputIsRejected) {
  EXPECT_THROW(renderPreview(phi, noSolid, 0, 10), std::runtime_error);
  const NodeField otherGrid = makeNodeField(testing::unitCube(16), 1e6f);
  EXPECT_THROW(renderPreview(phi, otherGrid), std::runtime_error);
  PreviewImage broken;
  broken.width = 4;
  broken.height = 4;
  EXPECT_THROW(encodePng(broken), std::runtime_error);
}

TEST(PreviewTiming, Sphere64Cubed) {
  const GridGeometry g = testing::unitCube(64);
  const CellField phi = testing::sphereCellPhi(g, Vec3d(0.5, 0.4, 0.5), 0.3);
  const NodeField solid = testing::sphereNodePhi(g, Vec3d(0.8, 0.1, 0.3), 0.15);
  const auto start = std::chrono::steady_clock::now();
  const PreviewImage img = renderPreview(phi, solid);
  const double render =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  const auto mid = std::chrono::steady_clock::now();
  const std::string png = encodePng(img);
  const double encode =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - mid).count();
  std::printf("preview 512x384 at 64^3: render %.3f s, PNG encode %.3f s, %zu bytes\n", render,
              encode, png.size());
  RecordProperty("render_seconds", std::to_string(render));
  EXPECT_LT(render, 5.0);
}

}  // namespace
}  // namespace nbflip
