#include "solver/levelset/LevelSetWorkspace.h"

namespace nbflip {

LevelSetWorkspace::LevelSetWorkspace() : buffers_(std::make_unique<Buffers>()) {}
LevelSetWorkspace::~LevelSetWorkspace() = default;
LevelSetWorkspace::LevelSetWorkspace(LevelSetWorkspace&&) noexcept = default;
LevelSetWorkspace& LevelSetWorkspace::operator=(LevelSetWorkspace&&) noexcept = default;

}  // namespace nbflip
