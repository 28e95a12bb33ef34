#include "solver/pressure/VolumeCorrection.h"

#include <algorithm>

namespace nbflip {

double volumeCorrectionDivergence(VolumeAccount& account, double volume, double dt, double gain) {
  const double target = account.target();
  if (!(target > 0.0) || !(dt > 0.0) || !(gain > 0.0)) return 0.0;
  const double error = volume / target - 1.0;
  const double kp = std::min(gain, 0.5 / dt);
  const double ki = 0.1 * gain * gain;
  const double integralLimit = 0.05 * gain / ki;
  account.errorIntegral =
      std::clamp(account.errorIntegral + error * dt, -integralLimit, integralLimit);
  // Too much liquid (error > 0) asks for convergence: a negative divergence.
  return -(kp * error + ki * account.errorIntegral);
}

}  // namespace nbflip
