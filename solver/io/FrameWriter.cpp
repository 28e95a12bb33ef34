#include "solver/io/FrameWriter.h"

#include <cstdio>
#include <stdexcept>

#include "solver/io/AtomicFile.h"
#include "solver/io/H5Files.h"
#include "solver/io/PreviewImage.h"
#include "solver/io/SurfaceMesh.h"
#include "solver/io/VdbFiles.h"

namespace nbflip {

std::filesystem::path frameFilePath(const std::filesystem::path& framesDir, const std::string& stem,
                                    int frame, const std::string& ext) {
  if (frame < 0) throw std::runtime_error("frame file '" + stem + "': negative frame number");
  char number[16];
  std::snprintf(number, sizeof number, "%04d", frame);
  return framesDir / (stem + "_" + number + "." + ext);
}

std::vector<WrittenFile> writeFrameFiles(const std::filesystem::path& framesDir,
                                         const OutputSettings& output, const FrameInfo& info,
                                         const FrameData& data) {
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
    const auto path = frameFilePath(framesDir, "surface", info.frame, "vdb");
    record(path, writeLevelSetVdb(path, data.liquidPhi, "surface", data.bandWidth, &info));
  }
  if (output.velocityVdb) {
    const auto path = frameFilePath(framesDir, "velocity", info.frame, "vdb");
    record(path, writeVelocityVdb(path, data.velocity, data.liquidPhi, data.bandWidth, &info));
  }
  if (output.surfaceMesh != MeshFormat::None) {
    const auto path = frameFilePath(framesDir, "surface", info.frame,
                                    output.surfaceMesh == MeshFormat::Ply ? "ply" : "obj");
    record(path, writeSurfaceMesh(path, extractSurfaceMesh(data.liquidPhi, data.bandWidth),
                                  output.surfaceMesh));
  }
  if (output.fieldsH5) {
    const auto path = frameFilePath(framesDir, "fields", info.frame, "h5");
    record(path, writeAtomically(path, [&](const std::filesystem::path& tmp) {
             writeFieldsH5(tmp, info, data);
           }));
  }
  if (output.particlesH5) {
    const auto path = frameFilePath(framesDir, "particles", info.frame, "h5");
    record(path, writeAtomically(path, [&](const std::filesystem::path& tmp) {
             writeParticlesH5(tmp, info, data.particles);
           }));
  }
  if (output.previewPng) {
    const auto path = frameFilePath(framesDir, "preview", info.frame, "png");
    record(path, writePreviewPng(path, renderPreview(data.liquidPhi, data.solidPhi)));
  }
  return written;
}

}  // namespace nbflip
