#pragma once
// Shared fixtures of the io tests: a sphere-shaped liquid (scratch directories and grids come
// from tests/support/).
#include <gtest/gtest.h>

#include <filesystem>
#include <string>

#include "solver/grid/Field3.h"
#include "solver/grid/MacGrid.h"
#include "solver/scene/Scene.h"
#include "tests/support/Grids.h"
#include "tests/support/TempDir.h"

namespace nbflip::testing {

/// Exact signed distance to a sphere, sampled at cell centres.
inline CellField sphereCellPhi(const GridGeometry& g, const Vec3d& centre, double radius) {
  CellField phi = makeCellField(g);
  for (int k = 0; k < g.cells.z(); ++k)
    for (int j = 0; j < g.cells.y(); ++j)
      for (int i = 0; i < g.cells.x(); ++i)
        phi(i, j, k) = static_cast<float>((phi.position(i, j, k) - centre).norm() - radius);
  return phi;
}

/// Exact signed distance to a sphere, sampled at nodes (the solid phi layout).
inline NodeField sphereNodePhi(const GridGeometry& g, const Vec3d& centre, double radius) {
  NodeField phi = makeNodeField(g);
  for (int k = 0; k < phi.dims().z(); ++k)
    for (int j = 0; j < phi.dims().y(); ++j)
      for (int i = 0; i < phi.dims().x(); ++i)
        phi(i, j, k) = static_cast<float>((phi.position(i, j, k) - centre).norm() - radius);
  return phi;
}

/// Face velocity u = (a x, b y, c z): every face holds its own position's value, so the cell
/// average is exactly (a, b, c) .* cell centre.
inline MacGrid linearVelocity(const GridGeometry& g, const Vec3d& gain) {
  MacGrid vel(g);
  for (int a = 0; a < 3; ++a) {
    FaceField& f = vel[a];
    for (int k = 0; k < f.dims().z(); ++k)
      for (int j = 0; j < f.dims().y(); ++j)
        for (int i = 0; i < f.dims().x(); ++i)
          f(i, j, k) = static_cast<float>(gain[a] * f.position(i, j, k)[a]);
  }
  return vel;
}

/// Every frame output switched on (OBJ mesh) or off.
inline OutputSettings allOutputs(bool on) {
  OutputSettings out;
  out.surfaceVdb = out.velocityVdb = out.fieldsH5 = out.particlesH5 = out.previewPng = on;
  out.surfaceMesh = on ? MeshFormat::Obj : MeshFormat::None;
  return out;
}

/// A liquid sphere of radius 8h about the centre of a 32^3 unit cube, band 3h, in a scratch dir.
class SphereLiquidTest : public ::testing::Test {
 protected:
  GridGeometry g = unitCube(32);
  Vec3d centre = Vec3d(0.5, 0.5, 0.5);
  double radius = 0.25;
  double band = 3.0 / 32;
  CellField phi = sphereCellPhi(g, centre, radius);
  TempDir dir;
};

}  // namespace nbflip::testing
