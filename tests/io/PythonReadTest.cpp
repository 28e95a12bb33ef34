// Reads the frame files the way a user's script would: Debian's pyopenvdb and h5py.
#include <gtest/gtest.h>

#include <cstdlib>
#include <fstream>

#include "IoTestUtil.h"
#include "solver/io/FrameWriter.h"
#include "tests/support/Files.h"

namespace nbflip {
namespace {

bool pythonCanRead() {
  return std::system("/usr/bin/python3 -c 'import pyopenvdb, h5py, numpy' >/dev/null 2>&1") == 0;
}

constexpr const char* kScript = R"PY(
import sys, os
import numpy as np
import h5py
import pyopenvdb as vdb

frames = sys.argv[1]
h = 1.0 / 32

surface = vdb.read(os.path.join(frames, "surface_0005.vdb"), "surface")
assert surface.gridClass == "level set", surface.gridClass
assert surface.name == "surface"
assert abs(surface.transform.voxelSize()[0] - h) < 1e-12
x = surface.transform.indexToWorld((16, 16, 24))
assert np.allclose(x, (16.5 * h, 16.5 * h, 24.5 * h)), x
value = surface.getConstAccessor().getValue((16, 16, 24))
assert abs(value - (np.sqrt(0.5 + 8.5 ** 2) - 8.0) * h) < 1e-6, value
assert surface["frame"] == 5 and surface["scene"] == "py" and surface["method"] == "flip"

velocity = vdb.read(os.path.join(frames, "velocity_0005.vdb"), "velocity")
assert velocity["staggering"] == "cell-centred"
v = velocity.getConstAccessor().getValue((16, 16, 16))
assert np.allclose(v, (16.5 * h, -2 * 16.5 * h, 3 * 16.5 * h), atol=1e-6), v

with h5py.File(os.path.join(frames, "fields_0005.h5"), "r") as f:
    assert f["phi"].shape == (32, 32, 32)
    assert f["velocity/u"].shape == (32, 32, 33)
    assert f["velocity/v"].shape == (32, 33, 32)
    assert f["velocity/w"].shape == (33, 32, 32)
    assert f["solid_phi"].shape == (33, 33, 33)
    assert f["phi"].dtype == np.float32
    assert f.attrs["cell_size"] == h and f.attrs["frame"] == 5
    assert np.allclose(f.attrs["origin"], (0, 0, 0)) and f.attrs["time"] == 0.5
    assert f["pressure"].attrs["units"] == "Pa"
    assert f["phi"].compression == "gzip"
    phi = f["phi"][...]
    k, j, i = 24, 16, 16
    assert abs(phi[k, j, i] - value) < 1e-7
    u = f["velocity/u"][...]
    assert abs(u[3, 2, 7] - 7 * h) < 1e-6  # u = x on x-faces: face i sits at x = i h

with h5py.File(os.path.join(frames, "particles_0005.h5"), "r") as f:
    p = f["position"][...]
    assert p.shape == (3, 3) and p.dtype == np.float32
    assert np.allclose(p[1], (0.25, 0.5, 0.75))
    assert np.allclose(f["velocity"][2], (0, 0, -1))
print("ok")
)PY";

TEST(PythonRead, PyopenvdbAndH5pyReadTheFrameFiles) {
  if (!pythonCanRead()) GTEST_SKIP() << "/usr/bin/python3 cannot import pyopenvdb, h5py, numpy";
  testing::TempDir dir;
  const GridGeometry g = testing::unitCube(32);
  const CellField phi = testing::sphereCellPhi(g, Vec3d(0.5, 0.5, 0.5), 0.25);
  const MacGrid vel = testing::linearVelocity(g, Vec3d(1.0, -2.0, 3.0));
  const CellField pressure = makeCellField(g);
  const NodeField solid = makeNodeField(g, 1e6f);
  Particles particles;
  particles.add(Vec3f(0, 0, 0), Vec3f(1, 0, 0));
  particles.add(Vec3f(0.25f, 0.5f, 0.75f), Vec3f(0, 1, 0));
  particles.add(Vec3f(1, 1, 1), Vec3f(0, 0, -1));
  OutputSettings out;
  out.velocityVdb = out.fieldsH5 = out.particlesH5 = true;
  out.previewPng = false;
  writeFrameFiles(RunLayout(dir.path()), out, FrameInfo{5, 0.5, "py", "flip"},
                  FrameData{phi, vel, pressure, solid, particles, 3.0 / 32});
  std::ofstream(dir / "read.py") << kScript;
  const std::string cmd = "/usr/bin/python3 " + (dir / "read.py").string() + " " +
                          (dir / "frames").string() + " > " + (dir / "out.txt").string() + " 2>&1";
  const int rc = std::system(cmd.c_str());
  const std::string output = testing::readFile(dir / "out.txt");
  EXPECT_EQ(rc, 0) << output;
  EXPECT_EQ(output, "ok\n");
}

}  // namespace
}  // namespace nbflip
