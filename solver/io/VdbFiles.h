#pragma once
// OpenVDB writers besides the level set (declared in FrameWriter.h); the OpenVDB includes stay
// in VdbFiles.cpp.
#include <cstdint>
#include <filesystem>

#include "solver/grid/MacGrid.h"
#include "solver/io/FrameWriter.h"

namespace nbflip {

/// Cell-centred velocity (average of the two MAC faces of each cell, m/s) as a Vec3fGrid named
/// "velocity", stored where liquidPhi < bandWidth (the liquid and its band), zero elsewhere;
/// positions and vectors in the `up` frame, metadata units "m/s" and up_axis.
std::uint64_t writeVelocityVdb(const std::filesystem::path& path, const MacGrid& velocity,
                               const CellField& liquidPhi, double bandWidth, UpAxis up,
                               const FrameInfo* info);

}  // namespace nbflip
