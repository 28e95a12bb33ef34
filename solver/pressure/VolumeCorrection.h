#pragma once
// Holding the liquid's volume to its target: the account of what the volume should be, and the
// PI controller that turns the relative error into the divergence the pressure projection asks of
// every liquid cell (PressureInput::divergenceSource), after Kim, Song, Ko, "Simulating bubbles"
// (Kim et al. 2007, section 4): div u = -c, c = (kp x + ki integral x dt) with x = (V - V0) / V0.
// It is one of the two halves of solver.volume_correction. The level set rebuilt from particles
// each substep gains volume where they spread into spray and loses it in sheets thinner than the
// grid; the solver moves that surface by one distance so its volume is the target
// (LiquidSolver::holdSurfaceVolume), and feeds the error it found before moving it to this
// controller, which moves the liquid itself back (the particles and NB-FLIP's grid level set), so
// that the shift stays small. Alone, with a one-substep lag, the controller let the 32-cell dam
// break reach 4.7% (gain 10) or 2.7% (gain 40) at a frame; with the shift every frame is within
// 0.01%.

namespace nbflip {

/// The liquid volume the solver is to keep, term by term (each measured by the solver).
struct VolumeAccount {
  double initial = 0.0;  ///< m^3: the level set's volume after initialisation
  double emitted = 0.0;  ///< m^3: the parts of emitter shapes that were not liquid when filled
  double outflow = 0.0;  ///< m^3: liquid carried out through open domain faces
  double errorIntegral = 0.0;  ///< s: the controller's integral of the relative error
  double surfaceArea = 0.0;    ///< m^2: -dV/dd of the last surface hold (seeds the next one)

  double target() const { return initial + emitted - outflow; }
};

/// The divergence source (1/s) for a substep of length dt whose level set measures `volume`,
/// and the integral term advanced by dt. gain is kp (1/s); ki = kp^2 / 10 as in Kim et al. 2007.
/// The proportional step is capped at half the error per substep (kp dt <= 1/2) so that a long
/// substep cannot overshoot, and the integral term at what a 5% error would ask, so that it cannot
/// wind up while the target is unreachable (a liquid that has all left, a sealed full tank).
/// Returns 0 when there is no target (no liquid) to hold.
double volumeCorrectionDivergence(VolumeAccount& account, double volume, double dt, double gain);

}  // namespace nbflip
