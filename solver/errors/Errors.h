#pragma once
// What went wrong, by type, so that every front end answers from the type alone and not from
// where it caught the exception (docs/ARCHITECTURE.md section 2: exit 2 bad input, 1 failure):
//   BadInput  the user can fix it: a mesh that does not load, a shape or option out of range,
//             a checkpoint written for another scene. nbflip exits 2; nbflipd answers 422.
//   Failure   the input was fine but the work could not be done: an unwritable output, a
//             missing data file of the install, a numerical blow-up. nbflip exits 1; nbflipd
//             answers 500 (a job fails).
// Any other exception counts as a Failure. A run stopped on request (cancel, daemon shutdown)
// is not an exception: runSimulation returns it as RunSummary::Outcome::Cancelled or Suspended.
#include <exception>
#include <stdexcept>

namespace nbflip {

class BadInput : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

class Failure : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

inline constexpr int kExitOk = 0, kExitFailure = 1, kExitBadInput = 2;

/// The nbflip exit code of an exception that ended a command.
inline int exitCodeFor(const std::exception& e) {
  return dynamic_cast<const BadInput*>(&e) ? kExitBadInput : kExitFailure;
}

}  // namespace nbflip
