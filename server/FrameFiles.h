#pragma once
// The download whitelist: public file names of a frame ("surface.vdb") <-> the run dir's files
// ("frames/surface_0007.vdb", DESIGN section 4). Requests never name a path; they name an entry
// of this list, so no request can reach any other file.
#include <filesystem>
#include <optional>
#include <string>
#include <string_view>

namespace nbflip::server {

/// Public names, in the order they are listed.
inline constexpr std::string_view kFrameFileNames[] = {
    "surface.vdb", "velocity.vdb", "surface.obj", "surface.ply",
    "fields.h5",   "particles.h5", "preview.png"};

/// "frames/surface_0007.vdb" -> "surface.vdb"; nullopt for anything else (checkpoints, temps).
std::optional<std::string> publicFrameFileName(std::string_view runDirRelativePath);
/// ("surface.vdb", 7) -> "frames/surface_0007.vdb"; nullopt when the name is not whitelisted.
std::optional<std::filesystem::path> frameFilePath(std::string_view publicName, int frame);
/// The media type a download is served with.
const char* frameFileMediaType(std::string_view publicName);

}  // namespace nbflip::server
