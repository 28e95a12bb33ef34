// The scene's mesh references: what nbflipd matches against uploaded parts.
#include <gtest/gtest.h>

#include "solver/scene/Scene.h"
#include "tests/support/Shapes.h"

namespace nbflip {
namespace {

TEST(MeshReferences, ListsEveryMeshShapeWithItsPointerInDocumentOrder) {
  Scene scene;
  scene.fluids.push_back({testing::meshShape("duck.obj"), Vec3d::Zero()});
  scene.fluids.push_back({ShapeSettings{}, Vec3d::Zero()});  // a box: no mesh
  scene.emitters.emplace_back();
  scene.emitters.back().shape = testing::meshShape("nozzle.stl");
  scene.obstacles.emplace_back();
  scene.obstacles.emplace_back();
  scene.obstacles.back().shape = testing::meshShape("builtin:bunny");
  const std::vector<MeshReference> refs = meshReferences(scene);
  ASSERT_EQ(refs.size(), 3u);
  EXPECT_EQ(refs[0].pointer, "/fluids/0/mesh");
  EXPECT_EQ(refs[0].name, "duck.obj");
  EXPECT_EQ(refs[1].pointer, "/emitters/0/mesh");
  EXPECT_EQ(refs[1].name, "nozzle.stl");
  EXPECT_EQ(refs[2].pointer, "/obstacles/1/mesh");
  EXPECT_EQ(refs[2].name, "builtin:bunny");
  EXPECT_TRUE(meshReferences(Scene{}).empty());
}

}  // namespace
}  // namespace nbflip
