#pragma once
// XDMF side files (frames/fields_NNNN.xmf, frames/particles_NNNN.xmf): XML that tells ParaView and
// VisIt how the datasets of the HDF5 file beside it are laid out, so those open unchanged.
#include <cstddef>
#include <string>

#include "solver/grid/GridGeometry.h"
#include "solver/io/FrameWriter.h"

namespace nbflip {

/// For fields_NNNN.h5 (`h5Name`, a name relative to the .xmf): a spatial collection of uniform
/// co-rectilinear grids, "cells" (phi and pressure per cell, solid_phi per node) and one per
/// velocity component ("u", "v", "w": points on that component's staggered face lattice).
/// `g` is the grid in the file's (output) frame.
std::string encodeFieldsXdmf(const std::string& h5Name, const FrameInfo& info,
                             const GridGeometry& g, UpAxis up);
/// For particles_NNNN.h5: `count` poly-vertices at /position with /velocity and /id.
std::string encodeParticlesXdmf(const std::string& h5Name, const FrameInfo& info, std::size_t count,
                                UpAxis up);

}  // namespace nbflip
