#pragma once
// Wall-clock seconds accumulated per named solver phase (docs/ARCHITECTURE.md section 8, rule 1:
// every phase of the step is timed into the stats).
#include <chrono>
#include <map>
#include <string>
#include <string_view>

namespace nbflip {

class PhaseTimer {
 public:
  class Scope {
   public:
    Scope(PhaseTimer& timer, const char* name)
        : timer_(timer), name_(name), start_(std::chrono::steady_clock::now()) {}
    ~Scope() {
      timer_.entry(name_) +=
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
  /// Ordered by name; std::less<> finds a phase by its literal without building a std::string
  /// (an allocation for names past the small-string buffer, such as "advect_particles").
  using Seconds = std::map<std::string, double, std::less<>>;
  const Seconds& seconds() const { return seconds_; }
  void reset() { seconds_.clear(); }

 private:
  double& entry(std::string_view name) {
    const auto it = seconds_.find(name);
    return it != seconds_.end() ? it->second : seconds_.emplace(name, 0.0).first->second;
  }

  Seconds seconds_;
};

}  // namespace nbflip
