#include "flyvo/pipeline/memory_budget.h"

#include "flyvo/core/spsc_ring.h"
#include "flyvo/frontend/tracker.h"
#include "flyvo/map/map.h"
#include "flyvo/mapping/depth_filter.h"
#include "flyvo/mapping/mapper.h"
#include "flyvo/output/pose_sink.h"
#include "flyvo/reloc/relocaliser.h"

namespace flyvo::pipeline {

std::vector<MemoryPool> memoryBudget(const PipelineConfig& config, const CameraModel& cam,
                                     const reloc::Vocabulary* vocabulary) {
  const frontend::TrackerConfig& tc = config.odometry.tracker;
  const CameraModel tracking = tc.trackingCamera(cam);
  const auto slots = static_cast<std::size_t>(config.frame_slots);
  const std::size_t frame = static_cast<std::size_t>(cam.width) * static_cast<std::size_t>(cam.height);
  std::vector<MemoryPool> pools;
  pools.push_back({"frames", "camera -> tracker frame slots", slots * frame});
  pools.push_back({"pyramids", "the tracker's frames", frontend::Tracker::imageBytes(tc, cam)});
  pools.push_back({"map", "keyframes with their pyramids, points", map::Map::bytes(tc.mapConfig(tracking))});
  if (tc.use_depth_filter) {
    mapping::MapperConfig mc = tc.mapperConfig(tracking);
    mc.job_slots = config.threaded ? config.mapper_slots : 1;
    pools.push_back({"seeds", "the depth filter", mapping::DepthFilter::bytes(mc.depth_filter)});
    pools.push_back(
        {"mapper jobs", "frames the mapper holds, with their pyramids", mapping::ThreadedMapperLink::bytes(mc)});
  }
  if (vocabulary != nullptr && !vocabulary->empty()) {
    const reloc::Relocaliser::StoreBytes store =
        reloc::Relocaliser::storeBytes(config.relocaliser, vocabulary->words());
    pools.push_back({"keyframe database", "BoW vocabulary and inverted index", vocabulary->bytes() + store.database});
    pools.push_back({"patches", "relocalisation keyframes: descriptors, points, patches", store.keyframes});
  }
  pools.push_back({"rings", "frame and pose rings",
                   2 * DynamicSpscRing<std::int32_t>::bytes(slots) +
                       DynamicSpscRing<output::PoseMsg>::bytes(static_cast<std::size_t>(config.pose_ring))});
  return pools;
}

std::size_t totalBytes(const std::vector<MemoryPool>& pools) {
  std::size_t total = 0;
  for (const MemoryPool& p : pools) total += p.bytes;
  return total;
}

}  // namespace flyvo::pipeline
