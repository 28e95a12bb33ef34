#pragma once
// The volume enclosed by a cell-centred level set, sub-cell accurate: phi is read as the piecewise
// linear function on the lattice of cell centres (each brick between eight centres split into six
// tetrahedra along its main diagonal, Kuhn's triangulation), extended to the domain faces by the
// value of the cell beside them, and the part of every tetrahedron where that function is negative
// is integrated exactly. Exact for a planar surface at any position and orientation; second order
// in h for a curved one (a sphere 32 cells across is measured to 0.1%); a droplet smaller than a
// cell counts with its own size, not as a whole cell as a clamp(1/2 - phi/h) h^3 sum does.
#include <vector>

#include "solver/grid/MacGrid.h"

namespace nbflip {

/// Volume (m^3) of {phi < 0} over the whole domain of phi's grid (cell-centred).
double enclosedVolume(const CellField& phi);

/// The part of that volume inside the bricks that read any of the cells lo..hi (inclusive, clamped
/// to the grid): two fields that differ only in those cells differ in enclosedVolume by exactly the
/// difference of this. Empty (0) when lo > hi on some axis.
double enclosedVolumeNear(const CellField& phi, const Vec3i& lo, const Vec3i& hi);

/// The volume of {phi + d < 0} for every shift d in [-reach, reach], from one pass over the grid.
/// A brick whose eight corners all lie deeper than `reach` inside (or farther outside) is full
/// (or empty) whatever the shift: its volume is summed once. Only the bricks near the surface
/// are kept, with their corner values, so that each further shift costs a pass over the surface
/// instead of the box (the volume correction measures two or three shifts per substep). The
/// buffers are kept from one measure to the next: no allocation per substep once warm.
class ShiftedVolume {
 public:
  /// Measures phi (cell-centred); corners in cells marked in `frozen` (on phi's grid) keep their
  /// value under every shift. Returns at(0), which equals enclosedVolume(phi) up to rounding.
  double measure(const CellField& phi, double reach, const CellFlags* frozen = nullptr);
  /// The volume of {phi + d < 0}; |d| <= reach (clamped). The same on any number of threads.
  double at(double d) const;
  double reach() const { return reach_; }
  /// What the last measure returned: at(0) without another pass.
  double measured() const { return measured_; }
  /// Bricks kept for the shifts (for the tests: they should follow the surface, not the box).
  std::size_t surfaceBricks() const;

 private:
  struct Brick {
    float corner[8];  ///< phi at the brick's corners (Kuhn order: offset (c&1, c>>1&1, c>>2&1))
    float weight;     ///< the brick's volume (m^3; half or quarter bricks at the domain's sides)
    unsigned char frozen = 0;  ///< bit c: corner c keeps its value under a shift
  };
  double reach_ = 0.0;
  double measured_ = 0.0;
  std::vector<float> columns_;              ///< per z-plane: min and max of each cell column
  std::vector<float> rowMin_, rowMax_;      ///< per row of cells (y + ny z): min and max of phi
  std::vector<double> fixedPlanes_;         ///< per z-plane: the bricks no shift changes
  std::vector<std::vector<Brick>> planes_;  ///< per z-plane: the bricks near the surface
  /// Per z-plane sums, in order: the result does not depend on the number of threads. Scratch
  /// kept between calls (not thread-safe: one ShiftedVolume per solver).
  mutable std::vector<double> sums_;
};

/// The constant d, |d| <= maxOffset (at most volume.reach()), for which volume.at(d) is target
/// to a relative `tolerance` (secant iterations, usually one or two passes over the surface
/// bricks); the bound when it is out of reach, 0 when target <= 0 or already met. `area` (m^2,
/// -dV/dd) seeds the first step when > 0 and returns the last secant's.
double offsetForVolume(const ShiftedVolume& volume, double target, double maxOffset,
                       double tolerance, double& area);

/// Fraction (0..1) of a tetrahedron where the linear function with these vertex values is
/// negative. Exposed for the tests.
double tetrahedronNegativeFraction(const double value[4]);

}  // namespace nbflip
