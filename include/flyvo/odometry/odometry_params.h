#pragma once
// OdometryConfig's own keys (flyvo/config/param.h); the tracker and the initializer describe
// theirs (tracker_params.h, initializer_params.h).

#include "flyvo/config/param.h"
#include "flyvo/odometry/odometry.h"

namespace flyvo::odometry {

template <class V, class C>
requires config::Describes<C, OdometryConfig>
void visitParams(V& v, C& c) {
  v(c.lost_reinit_frames, {.key = "lost_reinit_frames",
                           .lo = 0,
                           .hi = 1e6,
                           .unit = "frames",
                           .help = "lost this long: re-initialise; 0 = never"});
  v(c.lost_reinit_frames_with_reloc, {.key = "lost_reinit_frames_with_reloc",
                                      .lo = 0,
                                      .hi = 1e7,
                                      .unit = "frames",
                                      .help = "the same with a relocaliser; 0 = never"});
}

}  // namespace flyvo::odometry
