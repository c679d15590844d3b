#include <cstdio>
#include <filesystem>
#include <string>
#include <utility>
#include <vector>

#include "flyvo/hal/replay/dataset.h"
#include "session.h"

namespace flyvo::app {

namespace {

Status failed(const std::string& message) { return {Errc::kInvalid, message}; }

// Monocular: the two-view initialiser bootstraps the map and the depth filter adds the points
// of new keyframes. After a long loss the odometry re-initialises in a new world frame at a new
// scale; only the first world's poses are evaluated (see metrics.json: reinitialisations,
// poses_in_later_worlds).
Status setUpOdometry(const ReplaySettings& settings, const std::string& calibration_path, ReplaySession* s) {
  if (Status st = s->odometry.configure(settings.odometry, s->cam_in); !st) {
    return failed("odometry (camera from " + calibration_path + "): " + st.toString());
  }
  if (s->gt_depth) s->odometry.tracker().setDepthSource(&s->depth);
  if (!s->gt_depth && !settings.vocabulary.empty() && settings.vocabulary != "none" &&
      settings.odometry.tracker.use_depth_filter) {
    auto r = reloc::MapRelocaliser::create(settings.relocaliser, settings.vocabulary,
                                           s->odometry.tracker().trackingCamera());
    if (!r) return failed(r.status().toString() + " (--vocabulary none runs without relocalisation)");
    s->relocaliser = std::move(*r);
    if (settings.loop_closure.enabled) {
      auto lc = loop::LoopCloser::create(settings.loop_closure, settings.vocabulary,
                                         s->odometry.tracker().trackingCamera(), /*deterministic=*/true);
      if (!lc) return failed(lc.status().toString() + " (loop_closure: {enabled: false} runs without)");
      s->loop_closer = std::move(*lc);
      s->loop_tap = std::make_unique<LoopTap>(s->relocaliser.get(), s->loop_closer.get(),
                                              settings.loop_closure.detector.max_points_per_keyframe);
      (void)s->odometry.setRelocaliser(s->loop_tap.get());
    } else {
      (void)s->odometry.setRelocaliser(s->relocaliser.get());
    }
  }
  return Status::ok();
}

}  // namespace

Status setUpReplay(const ReplayArgs& args, const ReplaySettings& settings, ReplaySession* s) {
  s->settings = settings;
  s->gt_depth = args.groundTruthDepth();
  hal::DatasetOptions dopt;
  dopt.groundtruth_path = args.groundtruth;
  auto dataset_r = hal::openDataset(args.dataset, dopt);
  if (!dataset_r) return failed("dataset " + args.dataset + ": " + dataset_r.status().toString());
  hal::Dataset dataset = std::move(*dataset_r);
  for (const std::string& w : dataset.warnings) std::fprintf(stderr, "flyvo-replay: warning: %s\n", w.c_str());
  s->cam_in = dataset.camera;
  s->groundtruth = dataset.groundtruth;
  s->format_name = hal::datasetFormatName(dataset.format);
  if (s->gt_depth) {
    if (Status st = s->depth.open(dataset.root, s->cam_in); !st) return failed(st.toString());
  }
  // The planar model stands the camera on the ground with the dataset's mount (T_BS).
  ReplaySettings with_mount = settings;
  with_mount.odometry.tracker.planar.T_body_cam = dataset.T_imu_cam;
  if (Status st = setUpOdometry(with_mount, dataset.calibration_path, s); !st) return st;

  if (static_cast<std::size_t>(args.first_frame) >= dataset.frames.size()) {
    return failed("--first-frame " + std::to_string(args.first_frame) + ": the dataset has " +
                  std::to_string(dataset.frames.size()) + " frames");
  }
  if (args.frame_stride > 1) {
    // Every n-th frame from first_frame: a faster camera over the same scene.
    std::vector<hal::DatasetFrame> kept;
    for (auto i = static_cast<std::size_t>(args.first_frame); i < dataset.frames.size();
         i += static_cast<std::size_t>(args.frame_stride)) {
      kept.push_back(dataset.frames[i]);
    }
    dataset.frames = std::move(kept);
  }
  hal::ReplayOptions ropt;
  ropt.first_frame = args.frame_stride > 1 ? 0 : static_cast<std::size_t>(args.first_frame);
  ropt.max_frames = static_cast<std::size_t>(args.max_frames);
  s->camera = std::make_unique<hal::ReplayCamera>(std::move(dataset), ropt);
  hal::StreamConfig sc;
  sc.width = s->cam_in.width;
  sc.height = s->cam_in.height;
  const hal::ConfigResult cr = s->camera->configure(sc);
  if (cr.status == hal::ConfigStatus::kInvalid) return failed("replay camera: " + cr.message);
  if (Status st = s->camera->start(); !st) return failed("replay camera: " + st.toString());

  std::error_code ec;
  std::filesystem::create_directories(args.out_dir, ec);
  if (ec) return failed(args.out_dir + ": cannot create output folder: " + ec.message());
  std::string removed;
  if (Status st = clearReplayOutputs(args.out_dir, &removed); !st) return failed("--out: " + st.message());
  if (!removed.empty()) {
    std::fprintf(stderr, "flyvo-replay: --out %s: removed the earlier run's %s\n", args.out_dir.c_str(),
                 removed.c_str());
  }
  return Status::ok();
}

}  // namespace flyvo::app
