#pragma once
// The HDF5 file layouts (per-frame fields and particles, the checkpoint). Every HDF5 include of
// the io component lives in H5Files.cpp.
#include <cstdint>
#include <filesystem>

#include "solver/io/Checkpoint.h"
#include "solver/io/FrameWriter.h"

namespace nbflip {

/// The writers fill `path` in place; callers add the atomic rename (writeAtomically).
/// fields_NNNN.h5: /phi, /pressure (cells), /velocity/{u,v,w} (faces), /solid_phi (nodes), each
/// (nz', ny', nx') float32, chunked and gzip-compressed, with units and sample locations; grids,
/// geometry attributes and velocity components in the `up` frame (attribute up_axis).
void writeFieldsH5(const std::filesystem::path& path, const FrameInfo& info, const FrameData& data,
                   UpAxis up = UpAxis::Y);
/// particles_NNNN.h5: /position and /velocity, N x 3 float32 in the `up` frame, /id (uint64).
void writeParticlesH5(const std::filesystem::path& path, const FrameInfo& info,
                      const Particles& particles, UpAxis up = UpAxis::Y);

/// The checkpoint layout, written in place to `file` (writeCheckpoint adds the atomic rename).
void writeCheckpointH5(const std::filesystem::path& file, const CheckpointData& data);
/// Reads the checkpoint layout; checks types and shapes against the stored geometry.
CheckpointData readCheckpointH5(const std::filesystem::path& path);

}  // namespace nbflip
