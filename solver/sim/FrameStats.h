#pragma once
// The stats schema: one FrameStats per frame, one JSON line of DIR/stats.jsonl
// (docs/ARCHITECTURE.md section 4). Written by the frame loop and read back by the resume,
// nbflipd's /stats and `nbflip compare`, all through to_json/from_json here. A new field is a
// member and its row in kStatsFields below.
#include <cstdint>
#include <filesystem>
#include <map>
#include <string>
#include <tuple>
#include <vector>

#include <nlohmann/json_fwd.hpp>

namespace nbflip {

/// The phase the frame loop times for writing frame files and checkpoints: not solver time.
inline constexpr const char* kOutputPhase = "output";

struct FrameStats {
  int frame = 0;
  double time = 0.0;  ///< simulated seconds at the end of the frame
  std::size_t particles = 0;
  double liquidVolume = 0.0;  ///< m^3, from the level set
  double targetVolume = 0.0;  ///< m^3, initial + emitted - outflow (docs/ARCHITECTURE.md section 4)
  double volumeError = 0.0;   ///< liquidVolume / targetVolume - 1 (0 with no target)
  double emittedVolume = 0.0;  ///< m^3, what the emitters have added since the start
  double outflowVolume = 0.0;  ///< m^3, what has left through open domain faces
  double kineticEnergy = 0.0;  ///< J, 1/2 rho |u|^2 over liquid cells
  int substeps = 0;
  int pcgIterations = 0;     ///< max over the frame's substeps
  double pcgResidual = 0.0;  ///< max over the frame's substeps
  double wallSeconds = 0.0;
  std::map<std::string, double> phaseSeconds;
  std::uint64_t bytesWritten = 0;
  std::vector<std::string> files;  ///< paths written for this frame, relative to the run dir

  /// Wall time less the output phase: what the solver itself took.
  double solverSeconds() const;
};

/// One member of FrameStats and its key in the JSON line.
template <class T>
struct StatsField {
  const char* key;
  T FrameStats::*member;
};
/// The schema: to_json and from_json walk this table.
inline constexpr std::tuple kStatsFields{StatsField{"frame", &FrameStats::frame},
                                         StatsField{"time", &FrameStats::time},
                                         StatsField{"particles", &FrameStats::particles},
                                         StatsField{"liquid_volume", &FrameStats::liquidVolume},
                                         StatsField{"target_volume", &FrameStats::targetVolume},
                                         StatsField{"volume_error", &FrameStats::volumeError},
                                         StatsField{"emitted_volume", &FrameStats::emittedVolume},
                                         StatsField{"outflow_volume", &FrameStats::outflowVolume},
                                         StatsField{"kinetic_energy", &FrameStats::kineticEnergy},
                                         StatsField{"substeps", &FrameStats::substeps},
                                         StatsField{"pcg_iterations", &FrameStats::pcgIterations},
                                         StatsField{"pcg_residual", &FrameStats::pcgResidual},
                                         StatsField{"wall_seconds", &FrameStats::wallSeconds},
                                         StatsField{"phase_seconds", &FrameStats::phaseSeconds},
                                         StatsField{"bytes_written", &FrameStats::bytesWritten},
                                         StatsField{"files", &FrameStats::files}};

void to_json(nlohmann::json& j, const FrameStats& s);
/// Every key is required; a missing or mistyped one throws nlohmann::json::exception naming it.
void from_json(const nlohmann::json& j, FrameStats& s);

/// What a stats.jsonl holds, one entry per frame in frame order. A frame recomputed after a hard
/// kill appears twice in the file: the last line wins.
struct StatsLog {
  std::vector<FrameStats> frames;
  /// "line 7: <reason>" for each line that is not a stats object: a torn last line after a
  /// crash is expected; `nbflip compare` treats any as an error.
  std::vector<std::string> unreadLines;
};

/// Reads a stats file; a missing file reads as empty.
StatsLog readStatsLog(const std::filesystem::path& file);
/// Appends one line in a single write (crash-safe: a reader sees whole lines or a torn last one).
void appendStats(const std::filesystem::path& file, const FrameStats& stats);
/// Rewrites the file atomically with the frames <= lastFrame (a resumed run rewrites the rest).
void truncateStatsLog(const std::filesystem::path& file, int lastFrame);

}  // namespace nbflip
