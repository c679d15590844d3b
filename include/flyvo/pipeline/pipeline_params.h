#pragma once
// PipelineConfig's own keys and a thread's (flyvo/config/param.h). The odometry and the
// relocaliser describe theirs.

#include "flyvo/config/param.h"
#include "flyvo/pipeline/pipeline.h"

namespace flyvo::pipeline {

template <class V, class C>
requires config::Describes<C, PipelineConfig>
void visitParams(V& v, C& c) {
  v(c.frame_slots, {.key = "frame_slots", .lo = 2, .hi = 64, .help = "camera -> tracker frames in flight"});
  v(c.pose_ring, {.key = "pose_ring", .lo = 2, .hi = 65536, .help = "tracker -> output messages"});
  v(c.mapper_slots, {.key = "mapper_slots", .lo = 1, .hi = 16, .help = "frames the mapper may hold"});
  v(c.threaded, {.key = "threaded"});
  v(c.lossless, {.key = "lossless", .help = "no frame dropped (replays)"});
  v(c.flush_period_s, {.key = "flush_period_s", .lo = 0.01, .hi = 60.0, .unit = "s"});
}

template <class V, class C>
requires config::Describes<C, ThreadSettings>
void visitParams(V& v, C& c) {
  v(c.fifo_priority, {.key = "fifo_priority", .lo = 0, .hi = 99, .help = "0 = default scheduler"});
  v(c.cpu, {.key = "cpu", .lo = -1, .hi = 1023, .help = "-1 = any"});
}

}  // namespace flyvo::pipeline
