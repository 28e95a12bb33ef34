#include "solver/io/RunLayout.h"

#include <algorithm>
#include <charconv>
#include <cstdio>
#include <stdexcept>

namespace nbflip {

namespace {

constexpr std::string_view kFramesPrefix = "frames/";

bool isPublicNameOf(const FrameFileKind& k, std::string_view name) {
  return name.size() == k.stem.size() + 1 + k.extension.size() && name.starts_with(k.stem) &&
         name[k.stem.size()] == '.' && name.ends_with(k.extension);
}

}  // namespace

const FrameFileKind& frameFileKind(FrameFile file) {
  for (const FrameFileKind& k : kFrameFileKinds)
    if (k.file == file) return k;
  throw std::logic_error("a FrameFile without a row in kFrameFileKinds");
}

std::string publicName(FrameFile file) {
  const FrameFileKind& k = frameFileKind(file);
  return std::string(k.stem) + "." + std::string(k.extension);
}

std::optional<FrameFile> frameFileFromPublicName(std::string_view name) {
  for (const FrameFileKind& k : kFrameFileKinds)
    if (isPublicNameOf(k, name)) return k.file;
  return std::nullopt;
}

std::string publicFrameFileNames() {
  std::string names;
  for (const FrameFileKind& k : kFrameFileKinds)
    names += (names.empty() ? "" : ", ") + publicName(k.file);
  return names;
}

std::string runRelativeName(FrameFileName name) {
  const FrameFileKind& k = frameFileKind(name.file);
  if (name.frame < 0)
    throw std::invalid_argument("frame file '" + std::string(k.stem) + "': negative frame number");
  char number[16];
  std::snprintf(number, sizeof number, "_%04d.", name.frame);
  return std::string(kFramesPrefix) + std::string(k.stem) + number + std::string(k.extension);
}

std::optional<FrameFileName> parseRunRelativeName(std::string_view path) {
  if (!path.starts_with(kFramesPrefix)) return std::nullopt;
  const std::string_view file = path.substr(kFramesPrefix.size());
  const auto underscore = file.rfind('_');
  const auto dot = file.rfind('.');
  if (underscore == std::string_view::npos || dot == std::string_view::npos || dot < underscore)
    return std::nullopt;
  const std::string_view digits = file.substr(underscore + 1, dot - underscore - 1);
  if (digits.empty() ||
      !std::all_of(digits.begin(), digits.end(), [](char c) { return c >= '0' && c <= '9'; }))
    return std::nullopt;
  const std::string_view stem = file.substr(0, underscore);
  const std::string_view extension = file.substr(dot + 1);
  for (const FrameFileKind& k : kFrameFileKinds) {
    if (k.stem != stem || k.extension != extension) continue;
    FrameFileName name{k.file, 0};
    const auto [end, ec] =
        std::from_chars(digits.data(), digits.data() + digits.size(), name.frame);
    // Only the spelling runRelativeName gives ("_0007", not "_007" or "_00007").
    if (ec != std::errc() || runRelativeName(name) != path) return std::nullopt;
    return name;
  }
  return std::nullopt;
}

}  // namespace nbflip
