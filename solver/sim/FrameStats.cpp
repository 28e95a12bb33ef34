#include "solver/sim/FrameStats.h"

#include <fstream>

#include <nlohmann/json.hpp>

#include "solver/io/AtomicFile.h"

namespace nbflip {

double FrameStats::solverSeconds() const {
  const auto out = phaseSeconds.find(kOutputPhase);
  return wallSeconds - (out == phaseSeconds.end() ? 0.0 : out->second);
}

void to_json(nlohmann::json& j, const FrameStats& s) {
  j = nlohmann::json::object();
  std::apply([&](const auto&... field) { ((j[field.key] = s.*field.member), ...); }, kStatsFields);
}

void from_json(const nlohmann::json& j, FrameStats& s) {
  std::apply([&](const auto&... field) { (j.at(field.key).get_to(s.*field.member), ...); },
             kStatsFields);
}

StatsLog readStatsLog(const std::filesystem::path& file) {
  std::map<int, FrameStats> byFrame;
  StatsLog log;
  std::ifstream in(file);
  std::string line;
  for (int lineNo = 1; std::getline(in, line); ++lineNo) {
    if (line.empty()) continue;
    try {
      FrameStats s = nlohmann::json::parse(line).get<FrameStats>();
      const int frame = s.frame;
      byFrame[frame] = std::move(s);
    } catch (const nlohmann::json::exception& e) {
      log.unreadLines.push_back("line " + std::to_string(lineNo) + ": " + e.what());
    }
  }
  for (auto& [frame, s] : byFrame)
    log.frames.push_back(std::move(s));
  return log;
}

void appendStats(const std::filesystem::path& file, const FrameStats& stats) {
  appendLine(file, nlohmann::json(stats).dump());
}

void truncateStatsLog(const std::filesystem::path& file, int lastFrame) {
  std::string kept;
  for (const FrameStats& s : readStatsLog(file).frames)
    if (s.frame <= lastFrame) kept += nlohmann::json(s).dump() + '\n';
  writeFileAtomically(file, kept);
}

}  // namespace nbflip
