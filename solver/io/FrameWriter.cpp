#include "solver/io/FrameWriter.h"

#include <stdexcept>

#include "solver/io/AtomicFile.h"
#include "solver/io/H5Files.h"
#include "solver/io/OutputFrame.h"
#include "solver/io/PreviewImage.h"
#include "solver/io/SurfaceMesh.h"
#include "solver/io/VdbFiles.h"
#include "solver/io/XdmfFiles.h"

namespace nbflip {

std::vector<WrittenFile> writeFrameFiles(const RunLayout& run, const OutputSettings& output,
                                         const FrameInfo& info, const FrameData& data) {
  const std::filesystem::path framesDir = run.framesDir();
  std::error_code ec;
  std::filesystem::create_directories(framesDir, ec);
  if (ec) {
    throw std::runtime_error("cannot create frames directory '" + framesDir.string() +
                             "': " + ec.message());
  }
  std::vector<WrittenFile> written;
  auto record = [&](const std::filesystem::path& path, std::uint64_t bytes) {
    written.push_back({path, bytes});
  };
  const UpAxis up = output.upAxis;
  if (output.surfaceVdb) {
    const auto path = run.frameFile({FrameFile::SurfaceVdb, info.frame});
    record(path, writeLevelSetVdb(path, data.liquidPhi, "surface", data.bandWidth, &info, up,
                                  output.velocityInSurface ? &data.velocity : nullptr));
  }
  if (output.velocityVdb) {
    const auto path = run.frameFile({FrameFile::VelocityVdb, info.frame});
    record(path, writeVelocityVdb(path, data.velocity, data.liquidPhi, data.bandWidth, up, &info));
  }
  if (output.surfaceMesh != MeshFormat::None) {
    const bool ply = output.surfaceMesh == MeshFormat::Ply;
    const auto path =
        run.frameFile({ply ? FrameFile::SurfacePly : FrameFile::SurfaceObj, info.frame});
    SurfaceMesh mesh = extractSurfaceMesh(data.liquidPhi, data.bandWidth);
    if (ply) sampleVertexVelocities(mesh, data.velocity);  // OBJ has no per-vertex attributes
    toOutputFrame(mesh, up);
    record(path, writeSurfaceMesh(path, mesh, output.surfaceMesh));
  }
  // Each HDF5 file is followed by its XDMF description, so a reader never finds an .xmf whose
  // data are not there yet.
  if (output.fieldsH5) {
    const auto path = run.frameFile({FrameFile::FieldsH5, info.frame});
    record(path, writeAtomically(path, [&](const std::filesystem::path& tmp) {
             writeFieldsH5(tmp, info, data, up);
           }));
    const auto xmf = run.frameFile({FrameFile::FieldsXmf, info.frame});
    record(xmf, writeFileAtomically(
                    xmf, encodeFieldsXdmf(path.filename().string(), info,
                                          toOutputFrame(data.liquidPhi.geometry(), up), up)));
  }
  if (output.particlesH5) {
    const auto path = run.frameFile({FrameFile::ParticlesH5, info.frame});
    record(path, writeAtomically(path, [&](const std::filesystem::path& tmp) {
             writeParticlesH5(tmp, info, data.particles, up);
           }));
    const auto xmf = run.frameFile({FrameFile::ParticlesXmf, info.frame});
    record(xmf, writeFileAtomically(xmf, encodeParticlesXdmf(path.filename().string(), info,
                                                             data.particles.size(), up)));
  }
  if (output.previewPng) {
    const auto path = run.frameFile({FrameFile::PreviewPng, info.frame});
    record(path, writePreviewPng(path, renderPreview(data.liquidPhi, data.solidPhi)));
  }
  return written;
}

}  // namespace nbflip
