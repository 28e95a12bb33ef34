#include "server/JobLimits.h"

#include <algorithm>
#include <cmath>
#include <cstdio>

#include "solver/shapes/Shape.h"

namespace nbflip::server {

namespace {

// Measured with `/usr/bin/time -f %M nbflip run --threads 1` on a 1 m cube, one frame, NB-FLIP,
// ppc 8, surface VDB + OBJ + preview written: peak RSS 66 MB at 16^3, 77 MB at 32^3, 137 MB at
// 64^3 with a 10 % fill and 162 MB at 64^3 with a 95 % fill. The slope is ~290 bytes per cell
// (every MAC and level-set grid, the PCG vectors, the output buffers) and ~15 bytes per seeded
// particle (NB-FLIP keeps particles in the band only). The coefficients below round these up
// for the other methods: FLIP/PIC/APIC keep every particle, resampling keeps up to 2 ppc per
// cell, an emitter adds more, multigrid adds levels.
constexpr double kBytesPerCell = 400.0;
/// Position, velocity and G2P's sample for the next trace (12 bytes each), id (8), and the
/// sort by cell's scratch (12 + 8).
constexpr double kBytesPerParticle = 64.0;
constexpr double kParticlesPerCellFactor = 2.0;
/// A parsed mesh (vertices, triangles, the BVH) against its file: a text OBJ is the densest
/// file per triangle, a binary STL the sparsest (50 bytes a triangle, ~150 in memory).
constexpr double kMeshBytesPerFileByte = 16.0;
/// A builtin mesh is not in the job's folder: data/bunny.obj is 110 kB.
constexpr double kBuiltinMeshBytes = 32.0 * (1 << 20);

// The address space of the process itself, which RLIMIT_AS counts too: nbflipd's libraries
// (OpenVDB, HDF5, TBB, Eigen's code) mapped at start, and per solver thread its stack (8 MB)
// and a glibc malloc arena's reservation (64 MB). Measured VmPeak of job processes (one
// thread, "job finished" log line): 308 MB for a 16^3 job, 396 MB at 64^3 NB-FLIP, 478 MB at
// 64^3 FLIP, whose limits from this file are 911 MB, 1.2 GB and 1.2 GB.
constexpr double kProcessBytes = 768.0 * (1 << 20);
constexpr double kBytesPerThread = 96.0 * (1 << 20);

}  // namespace

std::uint64_t estimateJobMemoryBytes(const Scene& scene, std::uint64_t meshBytes) {
  const double cells = static_cast<double>(scene.domain.geometry().cellCount());
  const double particles = cells * scene.solver.particlesPerCell * kParticlesPerCellFactor;
  double bytes = cells * kBytesPerCell + particles * kBytesPerParticle +
                 static_cast<double>(meshBytes) * kMeshBytesPerFileByte;
  for (const MeshReference& mesh : meshReferences(scene)) {
    if (isBuiltinMeshName(mesh.name)) bytes += kBuiltinMeshBytes;
  }
  return static_cast<std::uint64_t>(std::ceil(bytes));
}

JobLimits jobLimits(const Scene& scene, std::uint64_t meshBytes, int threads,
                    const JobLimitSettings& settings) {
  JobLimits limits;
  limits.threads = std::max(1, threads);
  limits.wallSeconds = settings.wallSeconds;
  if (settings.memoryBytes > 0) {
    limits.addressSpaceBytes = settings.memoryBytes;
  } else {
    const double need = static_cast<double>(estimateJobMemoryBytes(scene, meshBytes));
    limits.addressSpaceBytes = static_cast<std::uint64_t>(
        need * settings.memoryScale + kProcessBytes + kBytesPerThread * limits.threads);
  }
  return limits;
}

std::string formatBytes(std::uint64_t bytes) {
  char text[32];
  const double b = static_cast<double>(bytes);
  if (b >= 1e9)
    std::snprintf(text, sizeof text, "%.1f GB", b / 1e9);
  else
    std::snprintf(text, sizeof text, "%.0f MB", b / 1e6);
  return text;
}

}  // namespace nbflip::server
