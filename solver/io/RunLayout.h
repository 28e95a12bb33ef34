#pragma once
// Every file name of a run directory, built and parsed in this one place (as leveldb's
// db/filename.h does for a database): the frame loop writes through it, nbflipd lists and serves
// through it, `nbflip compare` reads through it. The layout is the contract of docs/ARCHITECTURE.md section 4
// (docs/ARCHITECTURE.md, "The run directory"):
//   DIR/scene.json               the normalised scene
//   DIR/stats.jsonl              one FrameStats line per frame (solver/sim/FrameStats.h)
//   DIR/checkpoint.h5            the state to resume from
//   DIR/frames/<stem>_NNNN.<ext> the frame files, one kind per row of kFrameFileKinds
//   DIR/meshes/                  nbflipd only: the meshes uploaded with the job
#include <filesystem>
#include <optional>
#include <string>
#include <string_view>

namespace nbflip {

/// The kinds of frame file. A new kind is a value here and a row in kFrameFileKinds.
enum class FrameFile {
  SurfaceVdb,
  VelocityVdb,
  SurfaceObj,
  SurfacePly,
  FieldsH5,
  FieldsXmf,
  ParticlesH5,
  ParticlesXmf,
  PreviewPng,
};

struct FrameFileKind {
  FrameFile file;
  std::string_view stem;       ///< "surface" in frames/surface_0007.vdb
  std::string_view extension;  ///< "vdb"
  std::string_view mediaType;  ///< what nbflipd serves it as
};

/// In the order the REST API lists them. The API's public name of a kind is "<stem>.<extension>"
/// ("surface.vdb"); requests name only these, so no request can reach any other file.
inline constexpr FrameFileKind kFrameFileKinds[] = {
    {FrameFile::SurfaceVdb, "surface", "vdb", "application/octet-stream"},
    {FrameFile::VelocityVdb, "velocity", "vdb", "application/octet-stream"},
    {FrameFile::SurfaceObj, "surface", "obj", "model/obj"},
    {FrameFile::SurfacePly, "surface", "ply", "application/x-ply"},
    {FrameFile::FieldsH5, "fields", "h5", "application/x-hdf5"},
    {FrameFile::FieldsXmf, "fields", "xmf", "application/xml"},  // XDMF: describes the .h5
    {FrameFile::ParticlesH5, "particles", "h5", "application/x-hdf5"},
    {FrameFile::ParticlesXmf, "particles", "xmf", "application/xml"},
    {FrameFile::PreviewPng, "preview", "png", "image/png"},
};

const FrameFileKind& frameFileKind(FrameFile file);
/// "surface.vdb" for FrameFile::SurfaceVdb.
std::string publicName(FrameFile file);
/// The inverse of publicName; nullopt for any other name.
std::optional<FrameFile> frameFileFromPublicName(std::string_view name);
/// The public names, comma-separated, for error messages.
std::string publicFrameFileNames();

/// A frame file as the run directory names it.
struct FrameFileName {
  FrameFile file;
  int frame = 0;
};
/// "frames/surface_0007.vdb" (relative to the run directory; at least four digits, as Blender
/// and Houdini load numbered sequences). Throws std::invalid_argument for a negative frame.
std::string runRelativeName(FrameFileName name);
/// The inverse of runRelativeName: nullopt for anything that is not a frame file of a known
/// kind (checkpoints, temporaries, other directories).
std::optional<FrameFileName> parseRunRelativeName(std::string_view path);

/// The paths of one run directory.
class RunLayout {
 public:
  explicit RunLayout(std::filesystem::path dir) : dir_(std::move(dir)) {}

  const std::filesystem::path& dir() const { return dir_; }
  std::filesystem::path sceneFile() const { return dir_ / "scene.json"; }
  std::filesystem::path statsFile() const { return dir_ / "stats.jsonl"; }
  std::filesystem::path checkpointFile() const { return dir_ / "checkpoint.h5"; }
  std::filesystem::path framesDir() const { return dir_ / "frames"; }
  std::filesystem::path meshesDir() const { return dir_ / "meshes"; }
  std::filesystem::path frameFile(FrameFileName name) const { return dir_ / runRelativeName(name); }

 private:
  std::filesystem::path dir_;
};

}  // namespace nbflip
