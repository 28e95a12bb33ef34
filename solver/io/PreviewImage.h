#pragma once
// A quick look at a frame (docs/ARCHITECTURE.md section 4, preview_NNNN.png): the liquid and the obstacles
// ray-marched from a fixed three-quarter camera onto the domain box, with its edges and floor.
#include <array>
#include <cstdint>
#include <filesystem>
#include <string>
#include <vector>

#include "solver/grid/Field3.h"

namespace nbflip {

struct PreviewImage {
  int width = 0;
  int height = 0;
  std::vector<std::uint8_t> rgb;  ///< 8-bit RGB, rows top to bottom

  std::array<std::uint8_t, 3> pixel(int x, int y) const {
    const std::size_t n = 3 * (static_cast<std::size_t>(y) * width + x);
    return {rgb[n], rgb[n + 1], rgb[n + 2]};
  }
};

/// Colours the renderer uses, exposed so tests (and users) can tell materials apart.
struct PreviewPalette {
  static constexpr std::array<float, 3> kLiquid = {0.20f, 0.45f, 0.85f};
  static constexpr std::array<float, 3> kSolid = {0.92f, 0.55f, 0.18f};
  static constexpr std::array<float, 3> kFloor = {0.62f, 0.60f, 0.56f};
};

/// Renders the zero level sets of liquidPhi (cells) and solidPhi (nodes; +large where there is
/// no obstacle) on the same grid, in parallel over image rows.
PreviewImage renderPreview(const CellField& liquidPhi, const NodeField& solidPhi, int width = 512,
                           int height = 384);

/// PNG bytes (libpng, 8-bit RGB).
std::string encodePng(const PreviewImage& image);
/// Writes the PNG atomically; returns the file size.
std::uint64_t writePreviewPng(const std::filesystem::path& path, const PreviewImage& image);

}  // namespace nbflip
