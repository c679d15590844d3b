#pragma once
// The rover scenarios' trajectories (rover.cpp), for scenario.cpp.

#include "flyvo/geometry/se3.h"

namespace flyvo::synth::detail {

// Body pose of rover `robot` (0 or 1) at t_s: one lap of a 4 m x 3 m rectangle every
// kRoverLapS, repeated.
SE3 roverPose(double t_s, int robot);
double roverDurationS();

}  // namespace flyvo::synth::detail
