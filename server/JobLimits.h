#pragma once
// The resources a job process may use, fixed before it starts (docs/ARCHITECTURE.md section 7):
// its address space from the scene's estimated need plus headroom, its solver threads, and an
// optional wall-time limit that the daemon enforces by killing it.
#include <cstdint>
#include <string>

#include "solver/scene/Scene.h"

namespace nbflip::server {

/// The daemon's knobs for the limits (DaemonConfig: --job-memory-scale, --job-memory-mb,
/// --job-wall-seconds).
struct JobLimitSettings {
  double memoryScale = 1.0;       ///< multiplies the estimate (more headroom for odd scenes)
  std::uint64_t memoryBytes = 0;  ///< replaces the estimate when > 0
  double wallSeconds = 0.0;       ///< 0 = no wall-time limit
};

struct JobLimits {
  std::uint64_t addressSpaceBytes = 0;  ///< RLIMIT_AS of the job process
  int threads = 1;                      ///< solver threads (the job's task arena)
  double wallSeconds = 0.0;             ///< 0 = none
};

/// Bytes of memory a run of `scene` needs at most, meshes included (`meshBytes`: the size of
/// its mesh files on disk), not counting the process itself. See JobLimits.cpp for how the
/// coefficients were measured.
std::uint64_t estimateJobMemoryBytes(const Scene& scene, std::uint64_t meshBytes);

/// The limits of one job: the estimate scaled, plus the fixed cost of the process and of each
/// solver thread, unless the settings give the memory outright.
JobLimits jobLimits(const Scene& scene, std::uint64_t meshBytes, int threads,
                    const JobLimitSettings& settings);

/// "2.1 GB", "350 MB": a size for a person (decimal units, as `df -H` prints).
std::string formatBytes(std::uint64_t bytes);

}  // namespace nbflip::server
