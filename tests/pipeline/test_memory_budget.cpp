// Each pool's bytes() is what its module allocates: the heap bytes counted while the module is
// made from the same configuration. Exact where the pool is all there is; within 2 % where the
// module also keeps a little scratch that no capacity sets.

#include <gtest/gtest.h>

#include "alloc_counter.h"
#include "euroc_camera.h"
#include "flyvo/frontend/tracker.h"
#include "flyvo/map/map.h"
#include "flyvo/mapping/depth_filter.h"
#include "flyvo/mapping/mapper.h"
#include "flyvo/pipeline/memory_budget.h"
#include "flyvo/reloc/keyframe_database.h"
#include "flyvo/vision/pyramid.h"

namespace flyvo::pipeline {
namespace {

using testsupport::AllocWatch;

TEST(MemoryBudget, PyramidAndMapBytesAreWhatTheyAllocate) {
  {
    AllocWatch watch;
    vision::ImagePyramid p;
    ASSERT_TRUE(p.configure(752, 480, 5));
    EXPECT_EQ(watch.bytes(), vision::ImagePyramid::bytes(752, 480, 5));
  }
  map::MapConfig mc;
  mc.max_keyframes = 12;
  mc.max_points = 5000;
  AllocWatch watch;
  map::Map m;
  ASSERT_TRUE(m.configure(mc));
  EXPECT_EQ(watch.bytes(), map::Map::bytes(mc));
}

TEST(MemoryBudget, SeedAndMapperBytesAreWhatTheyAllocate) {
  const CameraModel cam = testsupport::eurocCam0();
  mapping::DepthFilterConfig dc;
  dc.capacity = 3000;
  {
    AllocWatch watch;
    auto df = mapping::DepthFilter::create(dc, cam);
    ASSERT_TRUE(df);
    const double want = static_cast<double>(mapping::DepthFilter::bytes(dc));
    EXPECT_NEAR(static_cast<double>(watch.bytes()), want, 0.02 * want);
  }
  frontend::TrackerConfig tc;
  tc.depth_filter = dc;
  mapping::MapperConfig mc = tc.mapperConfig(cam);
  mc.job_slots = 5;
  AllocWatch watch;
  auto link = mapping::ThreadedMapperLink::create(mc, cam);
  ASSERT_TRUE(link);
  const double want =
      static_cast<double>(mapping::ThreadedMapperLink::bytes(mc) + mapping::DepthFilter::bytes(mc.depth_filter));
  EXPECT_NEAR(static_cast<double>(watch.bytes()), want, 0.02 * want);
}

TEST(MemoryBudget, DatabaseBytesAreWhatItAllocates) {
  reloc::KeyframeDatabaseConfig c;
  c.word_count = 50000;
  c.max_keyframes = 300;
  c.max_postings = 150000;
  AllocWatch watch;
  auto db = reloc::KeyframeDatabase::create(c);
  ASSERT_TRUE(db);
  const double want = static_cast<double>(reloc::KeyframeDatabase::bytes(c));
  EXPECT_NEAR(static_cast<double>(watch.bytes()), want, 0.02 * want);
}

// The budget names every pool the issue lists and grows with each capacity.
TEST(MemoryBudget, NamesThePoolsAndFollowsTheCapacities) {
  PipelineConfig c;
  const CameraModel cam = testsupport::eurocCam0();
  const auto pools = memoryBudget(c, cam, nullptr);
  for (const char* name : {"frames", "pyramids", "map", "seeds", "mapper jobs", "rings"}) {
    bool found = false;
    for (const MemoryPool& p : pools) found = found || (p.name == name && p.bytes > 0);
    EXPECT_TRUE(found) << name;
  }
  PipelineConfig more = c;
  more.frame_slots = 2 * c.frame_slots;
  more.odometry.tracker.depth_filter.capacity = 2 * c.odometry.tracker.depth_filter.capacity;
  EXPECT_GT(totalBytes(memoryBudget(more, cam, nullptr)),
            totalBytes(pools) + mapping::DepthFilter::bytes(c.odometry.tracker.depth_filter));
}

}  // namespace
}  // namespace flyvo::pipeline
