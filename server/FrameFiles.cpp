#include "server/FrameFiles.h"

#include <algorithm>
#include <cstdio>

namespace nbflip::server {

namespace {

bool whitelisted(std::string_view name) {
  return std::find(std::begin(kFrameFileNames), std::end(kFrameFileNames), name) !=
         std::end(kFrameFileNames);
}

}  // namespace

std::optional<std::string> publicFrameFileName(std::string_view path) {
  constexpr std::string_view dir = "frames/";
  if (path.substr(0, dir.size()) != dir) return std::nullopt;
  const std::string_view file = path.substr(dir.size());
  const auto underscore = file.rfind('_');
  const auto dot = file.rfind('.');
  if (underscore == std::string_view::npos || dot == std::string_view::npos || dot < underscore)
    return std::nullopt;
  const std::string_view digits = file.substr(underscore + 1, dot - underscore - 1);
  if (digits.empty() ||
      !std::all_of(digits.begin(), digits.end(), [](char c) { return c >= '0' && c <= '9'; }))
    return std::nullopt;
  std::string name(file.substr(0, underscore));
  name += file.substr(dot);
  if (!whitelisted(name)) return std::nullopt;
  return name;
}

std::optional<std::filesystem::path> frameFilePath(std::string_view publicName, int frame) {
  if (!whitelisted(publicName) || frame < 0) return std::nullopt;
  const auto dot = publicName.rfind('.');
  char number[16];
  std::snprintf(number, sizeof number, "_%04d", frame);
  std::string file(publicName.substr(0, dot));
  file += number;
  file += publicName.substr(dot);
  return std::filesystem::path("frames") / file;
}

const char* frameFileMediaType(std::string_view name) {
  if (name.ends_with(".png")) return "image/png";
  if (name.ends_with(".obj")) return "model/obj";
  if (name.ends_with(".ply")) return "application/x-ply";
  if (name.ends_with(".h5")) return "application/x-hdf5";
  return "application/octet-stream";
}

}  // namespace nbflip::server
