#pragma once
// PoseGraphParams' keys (flyvo/config/param.h).

#include "flyvo/config/param.h"
#include "flyvo/loop/pose_graph.h"

namespace flyvo::loop {

template <class V, class C>
requires config::Describes<C, PoseGraphParams>
void visitParams(V& v, C& c) {
  constexpr bool open = true;
  v(c.max_keyframes, {.key = "max_keyframes", .lo = 3, .hi = 1000000, .help = "nodes held; thinned evenly beyond"});
  v(c.max_loops, {.key = "max_loops", .lo = 1, .hi = 1000000, .help = "loop edges held; the oldest goes beyond"});
  v(c.odometry_sigma_translation, {.key = "odometry_sigma_translation",
                                   .lo = 0.0,
                                   .lo_open = open,
                                   .unit = "x keyframe distance",
                                   .help = "odometry position standard deviation"});
  v(c.odometry_sigma_translation_min_m, {.key = "odometry_sigma_translation_min_m",
                                         .lo = 0.0,
                                         .lo_open = open,
                                         .unit = "m",
                                         .help = "odometry position standard deviation at least"});
  v(c.odometry_sigma_rotation_deg, {.key = "odometry_sigma_rotation_deg",
                                    .lo = 0.0,
                                    .hi = 180.0,
                                    .lo_open = open,
                                    .unit = "deg",
                                    .help = "odometry rotation standard deviation"});
  v(c.odometry_sigma_log_scale, {.key = "odometry_sigma_log_scale",
                                 .lo = 0.0,
                                 .hi = 1.0,
                                 .lo_open = open,
                                 .help = "odometry relative scale standard deviation (log)"});
  v(c.loop_huber_scale, {.key = "loop_huber_scale",
                         .lo = 0.0,
                         .lo_open = open,
                         .unit = "sigma",
                         .help = "loop errors beyond pull linearly (Huber)"});
  v(c.outlier_chi2, {.key = "outlier_chi2",
                     .lo = 0.0,
                     .lo_open = open,
                     .help = "a loop's chi-square (7 dof) above this is switched off"});
  v(c.max_solver_time_s, {.key = "max_solver_time_s",
                          .lo = 0.0,
                          .hi = 3600.0,
                          .lo_open = open,
                          .unit = "s",
                          .help = "wall-time budget of one optimisation"});
  v(c.max_iterations, {.key = "max_iterations", .lo = 1, .hi = 10000, .help = "solver iterations per optimisation"});
}

}  // namespace flyvo::loop
