#pragma once
// Box (L-infinity) dilation of a 0/1 cell mask, used to restrict level-set work to the narrow
// band around an interface or around particles.
#include "solver/grid/Array3.h"

namespace nbflip {

/// Sets mask(i,j,k) = 1 wherever some set sample lies within `radius` samples along every axis.
/// Separable (one pass per axis) and O(samples) whatever the radius.
void dilateBox(Array3<unsigned char>& mask, int radius);

}  // namespace nbflip
