#pragma once
// Writes the per-frame result files of docs/ARCHITECTURE.md section 4 from the solver's grids.
// The OpenVDB, HDF5 and libpng includes stay in the .cpp files behind this header.
#include <cstdint>
#include <filesystem>
#include <string>
#include <vector>

#include "solver/grid/MacGrid.h"
#include "solver/io/RunLayout.h"
#include "solver/particles/Particles.h"
#include "solver/scene/Scene.h"

namespace nbflip {

struct FrameInfo {
  int frame = 0;
  double time = 0.0;
  std::string sceneName;
  std::string method;  ///< "pic", "flip", "apic", "nbflip"
};

/// What the writers read: views of the solver state at the end of a frame.
struct FrameData {
  const CellField& liquidPhi;
  const MacGrid& velocity;
  const CellField& pressure;
  const NodeField& solidPhi;  ///< union obstacle SDF on nodes (+large where none)
  const Particles& particles;
  double bandWidth;  ///< narrow-band half width in metres (VDB background)
};

struct WrittenFile {
  std::filesystem::path path;
  std::uint64_t bytes = 0;
};

/// Writes the run's frames/surface_NNNN.vdb etc. as the scene's output settings ask; returns what
/// it wrote.
std::vector<WrittenFile> writeFrameFiles(const RunLayout& run, const OutputSettings& output,
                                         const FrameInfo& info, const FrameData& data);

/// A cell-centred signed distance field as an OpenVDB level set FloatGrid named `gridName`
/// (voxel size = h, world transform at the grid's cell centres turned to `up`, background =
/// bandWidth), closed at the grid box (see makeLevelSetGrid). With `velocity`, the file also holds
/// the grid "velocity" of writeVelocityVdb (output.velocity_in_surface).
std::uint64_t writeLevelSetVdb(const std::filesystem::path& path, const CellField& phi,
                               const std::string& gridName, double bandWidth, const FrameInfo* info,
                               UpAxis up = UpAxis::Y, const MacGrid* velocity = nullptr);

}  // namespace nbflip
