#pragma once
// One replay: what setUpReplay() opens (the dataset behind a replay camera, the odometry, the
// relocaliser, the depth source), what runReplay() counts over the frames, and the report
// writeReplayReport() makes of it.

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "args.h"
#include "depth_source.h"
#include "flyvo/camera/camera_model.h"
#include "flyvo/core/status.h"
#include "flyvo/geometry/trajectory.h"
#include "flyvo/hal/replay/replay_camera.h"
#include "flyvo/loop/loop_closure.h"
#include "flyvo/odometry/odometry.h"
#include "flyvo/reloc/map_relocaliser.h"
#include "flyvo/reloc/relocaliser.h"
#include "loop_tap.h"

namespace flyvo::app {

// The configuration sections a replay uses.
struct ReplaySettings {
  odometry::OdometryConfig odometry;
  reloc::RelocaliserConfig relocaliser;
  std::string vocabulary;                // empty or "none": no relocalisation
  loop::LoopClosureConfig loop_closure;  // needs the vocabulary
};

struct ReplaySession {
  ReplaySettings settings;
  CameraModel cam_in;
  std::string format_name;
  Trajectory groundtruth;
  bool gt_depth = false;
  GroundTruthDepthSource depth;
  odometry::Odometry odometry;
  std::unique_ptr<reloc::MapRelocaliser> relocaliser;  // borrowed by odometry (through loop_tap)
  std::unique_ptr<loop::LoopCloser> loop_closer;       // with loop closure on
  std::unique_ptr<LoopTap> loop_tap;
  std::unique_ptr<hal::ReplayCamera> camera;
};

struct RelocEvent {
  std::int64_t t_ns;
  int blackout;
  long frames_after;
};

struct ReplayStats {
  Trajectory estimate;                  // poses of the first world, as published (loop corrections applied)
  Trajectory estimate_vo;               // the same, the odometry's own (loop closure on only)
  std::vector<loop::LoopResult> loops;  // accepted loops
  std::vector<double> track_ms;         // tracker frames
  double init_ms_total = 0.0;           // initialiser frames
  long skipped = 0;                     // unreadable images, left out (the replay drops none: it is lossless)
  long frames = 0, tracked = 0, keyframes = 0, lost_events = 0, later_world_poses = 0, relocalisations = 0;
  std::vector<RelocEvent> reloc_events;
  int reinits = 0;
  frontend::TrackingState last_state = frontend::TrackingState::kInitialising;
  bool init_done = false;
  long init_attempts = 0;
  std::string init_last_reason;
  double wall_s = 0.0;
  int exit_code = 0;
};

// The message of a failure is what flyvo-replay prints after its name.
Status setUpReplay(const ReplayArgs& args, const ReplaySettings& settings, ReplaySession* session);
ReplayStats runReplay(ReplaySession& session, const ReplayArgs& args);
// Removes from `out_dir` every file a replay writes (kReplayOutputs), so no file of an earlier
// run stays beside this run's; other files are left alone. Lists what it removed in `removed`.
extern const char* const kReplayOutputs[7];
Status clearReplayOutputs(const std::string& out_dir, std::string* removed);
Status writeReplayReport(const ReplaySession& session, const ReplayArgs& args, const ReplayStats& stats);
// With loop closure on: keyframes_optimised.tum, loops.csv and the loop keys of metrics.json.
Status writeLoopReport(const ReplaySession& session, const ReplayArgs& args, const ReplayStats& stats,
                       std::vector<std::pair<std::string, std::string>>* keys);

}  // namespace flyvo::app
