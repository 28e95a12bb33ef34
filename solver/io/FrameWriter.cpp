#include "solver/io/FrameWriter.h"

#include <stdexcept>

#include "solver/io/AtomicFile.h"
#include "solver/io/H5Files.h"
#include "solver/io/PreviewImage.h"
#include "solver/io/SurfaceMesh.h"
#include "solver/io/VdbFiles.h"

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
  if (output.surfaceVdb) {
    const auto path = run.frameFile({FrameFile::SurfaceVdb, info.frame});
    record(path, writeLevelSetVdb(path, data.liquidPhi, "surface", data.bandWidth, &info));
  }
  if (output.velocityVdb) {
    const auto path = run.frameFile({FrameFile::VelocityVdb, info.frame});
    record(path, writeVelocityVdb(path, data.velocity, data.liquidPhi, data.bandWidth, &info));
  }
  if (output.surfaceMesh != MeshFormat::None) {
    const auto path = run.frameFile(
        {output.surfaceMesh == MeshFormat::Ply ? FrameFile::SurfacePly : FrameFile::SurfaceObj,
         info.frame});
    record(path, writeSurfaceMesh(path, extractSurfaceMesh(data.liquidPhi, data.bandWidth),
                                  output.surfaceMesh));
  }
  if (output.fieldsH5) {
    const auto path = run.frameFile({FrameFile::FieldsH5, info.frame});
    record(path, writeAtomically(path, [&](const std::filesystem::path& tmp) {
             writeFieldsH5(tmp, info, data);
           }));
  }
  if (output.particlesH5) {
    const auto path = run.frameFile({FrameFile::ParticlesH5, info.frame});
    record(path, writeAtomically(path, [&](const std::filesystem::path& tmp) {
             writeParticlesH5(tmp, info, data.particles);
           }));
  }
  if (output.previewPng) {
    const auto path = run.frameFile({FrameFile::PreviewPng, info.frame});
    record(path, writePreviewPng(path, renderPreview(data.liquidPhi, data.solidPhi)));
  }
  return written;
}

}  // namespace nbflip
