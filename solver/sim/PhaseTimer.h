#pragma once
// Wall-clock seconds accumulated per named solver phase (docs/ARCHITECTURE.md section 8, rule 1:
// every phase of the step is timed into the stats).
#include <chrono>
#include <map>
#include <string>
#include <utility>
#include <vector>

namespace nbflip {

class PhaseTimer {
 public:
  class Scope {
   public:
    Scope(PhaseTimer& timer, const char* name)
        : timer_(timer), name_(name), start_(std::chrono::steady_clock::now()) {}
    ~Scope() {
      timer_.slot(name_) +=
          std::chrono::duration<double>(std::chrono::steady_clock::now() - start_).count();
    }
    Scope(const Scope&) = delete;
    Scope& operator=(const Scope&) = delete;

   private:
    PhaseTimer& timer_;
    const char* name_;
    std::chrono::steady_clock::time_point start_;
  };

  Scope phase(const char* name) { return Scope(*this, name); }
  const std::map<std::string, double>& seconds() const { return seconds_; }
  void reset() {
    seconds_.clear();
    slots_.clear();  // keeps its capacity
  }

 private:
  // The entry of a phase, found by its name's address first: phase names are literals, and a
  // map lookup by const char* would build a std::string per call (an allocation for names past
  // the small-string buffer, such as "advect_particles", twice per phase and substep). Map
  // nodes stay put until reset().
  double& slot(const char* name) {
    for (const auto& [literal, entry] : slots_)
      if (literal == name) return *entry;
    double& entry = seconds_[name];
    slots_.emplace_back(name, &entry);
    return entry;
  }

  std::map<std::string, double> seconds_;
  std::vector<std::pair<const char*, double*>> slots_;
};

}  // namespace nbflip
