#pragma once
// Wall-clock seconds accumulated per named solver phase (docs/ARCHITECTURE.md section 8, rule 1: every phase of the
// step is timed into the stats).
#include <chrono>
#include <map>
#include <string>

namespace nbflip {

class PhaseTimer {
 public:
  class Scope {
   public:
    Scope(PhaseTimer& timer, const char* name)
        : timer_(timer), name_(name), start_(std::chrono::steady_clock::now()) {}
    ~Scope() {
      timer_.seconds_[name_] +=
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
  void reset() { seconds_.clear(); }

 private:
  std::map<std::string, double> seconds_;
};

}  // namespace nbflip
