// Kidnap recovery through the real monocular odometry (two-view initialiser, tracker, depth
// filter, relocaliser on the inline mapper): a short rendered flight loops back over the
// ground of its first lap; on the second lap the camera is blacked out for 1 s at a time,
// and each time it must relocalise in the first world (reset_counter unchanged) within
// 5 frames of seeing the ground again, at a position error no more than twice the run's
// tracking ATE (Sim(3)-aligned, as flyvo-replay scores it).
//
// The full 20-kidnap figures come from flyvo-replay on the 60 s revisit flight (README).

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <memory>
#include <vector>

#include "flyvo/eval/eval.h"
#include "flyvo/map/map.h"
#include "flyvo/odometry/odometry.h"
#include "flyvo/reloc/map_relocaliser.h"
#include "flyvo/synth/synth.h"

namespace flyvo::reloc {
namespace {

constexpr double kRateHz = 70.0;
constexpr double kLapS = 6.0;       // one loop of the flight
constexpr double kBlackoutS = 1.0;  // each kidnap
constexpr double kGapS = 0.4;       // seen frames between kidnaps (as in the README's trials)
// Three under qemu too. A one-kidnap flight saved only a quarter of the time (the frames up to
// the first kidnap are most of it) and made the bound ill-posed: its short flight's ATE is
// 3.7 mm, under the relocaliser's own centimetre error (test_relocaliser.cpp), so the native
// build failed it exactly as the ARM one did (0.0103 m against 2 x 0.0037 m).
constexpr int kKidnaps = 3;

// The revisit flight's loop shrunk to kLapS: out 5 m and back (the ~12 m wide footprint at
// 7 m covers the start again), with its attitude wiggles; ~2.6 m/s at the fastest.
SE3 bodyPose(double t) {
  const double th = 2.0 * M_PI * t / kLapS;
  const Eigen::Vector3d p(-2.5 + 2.5 * (1.0 - std::cos(th)), 1.5 * std::sin(th), 7.0 + 0.3 * std::sin(0.4 * t));
  const Eigen::Matrix3d R = (Eigen::AngleAxisd(0.1 * std::sin(0.2 * t), Eigen::Vector3d::UnitZ()) *
                             Eigen::AngleAxisd(0.03 * std::sin(0.8 * t), Eigen::Vector3d::UnitY()) *
                             Eigen::AngleAxisd(0.03 * std::sin(1.1 * t + 1.0), Eigen::Vector3d::UnitX()))
                                .toRotationMatrix();
  return SE3(Eigen::Quaterniond(R), p);
}

double blackoutStart(int k) { return kLapS + 0.5 + k * (kBlackoutS + kGapS); }

// A pixel and the world point it observes (a map observation or a relocaliser inlier).
struct Correspondence {
  std::int64_t t_ns = 0;
  Eigen::Vector2d px;
  Eigen::Vector3d p_w;
};

// Mean and RMS pixel error of correspondences against the ground-truth camera poses brought
// into the estimate's world (a diagnostic: which measurements the relocalised pose rests on).
struct PixelError {
  Eigen::Vector2d mean = Eigen::Vector2d::Zero();
  double rms = std::nan("");
};
PixelError errorAtGroundTruth(const std::vector<Correspondence>& cs, const eval::Sim3Transform& A,
                              const CameraModel& cam, const SE3& T_imu_cam) {
  PixelError pe;
  double sum2 = 0.0;
  int n = 0;
  for (const Correspondence& c : cs) {
    const SE3 gt = bodyPose(static_cast<double>(c.t_ns) * 1e-9) * T_imu_cam;
    const Eigen::Matrix3d R_est = A.R_gt_est.transpose() * gt.rotationMatrix();
    const Eigen::Vector3d p_est = A.R_gt_est.transpose() * (gt.translation() - A.t_gt_est) / A.scale;
    Eigen::Vector2d uv;
    if (!cam.project(SE3(Eigen::Quaterniond(R_est), p_est).inverse() * c.p_w, &uv)) continue;
    pe.mean += c.px - uv;
    sum2 += (c.px - uv).squaredNorm();
    ++n;
  }
  if (n > 0) {
    pe.mean /= n;
    pe.rms = std::sqrt(sum2 / n);
  }
  return pe;
}

TEST(KidnapOdometry, SecondLapKidnapsRelocaliseInTheFirstWorld) {
  const CameraModel cam = synth::defaultCamera();
  synth::TerrainConfig tc;
  tc.seed = 1;
  auto terrain = synth::Terrain::generate(tc);
  ASSERT_TRUE(terrain) << terrain.status().toString();
  auto renderer = synth::Renderer::create(**terrain, cam);
  ASSERT_TRUE(renderer) << renderer.status().toString();

  odometry::Odometry odometry;
  ASSERT_TRUE(odometry.configure(odometry::OdometryConfig{}, cam));
  auto reloc = MapRelocaliser::create(RelocaliserConfig{}, FLYVO_VOCAB_FILE, odometry.tracker().trackingCamera());
  ASSERT_TRUE(reloc) << reloc.status().toString();
  ASSERT_TRUE(odometry.setRelocaliser(reloc->get()));

  const SE3 T_imu_cam = synth::defaultT_flu_cam();
  const double end_s = blackoutStart(kKidnaps - 1) + kBlackoutS + 0.3;
  const int frames = static_cast<int>(end_s * kRateHz);
  Image8 image(cam.width, cam.height);
  Image8 black(cam.width, cam.height);
  std::fill(black.data(), black.data() + cam.width * cam.height, std::uint8_t{0});

  Trajectory estimate, groundtruth;
  std::vector<int> frames_to_recover(kKidnaps, -1);  // seen frames after the blackout
  std::vector<std::int64_t> reloc_t_ns(kKidnaps, 0);
  std::vector<RelocResult> reloc_result(kKidnaps);
  std::vector<std::vector<Correspondence>> reloc_inliers(kKidnaps);
  std::vector<Correspondence> map_obs;  // the tracker's keyframe observations before the first kidnap
  int last_kidnap = -1, seen_since = 0, relocalisations = 0;
  std::uint8_t max_reset_counter = 0;
  for (int i = 0; i < frames; ++i) {
    const double t = i / kRateHz;
    const auto t_ns = static_cast<std::int64_t>(std::llround(t * 1e9));
    const SE3 T_w_c = bodyPose(t) * T_imu_cam;
    groundtruth.push_back(StampedPose{t_ns, T_w_c});
    int kidnap = -1;
    for (int k = 0; k < kKidnaps; ++k)
      if (t >= blackoutStart(k) && t < blackoutStart(k) + kBlackoutS) kidnap = k;
    if (kidnap >= 0) {
      last_kidnap = kidnap;
      seen_since = 0;
    } else {
      ASSERT_TRUE(renderer->get()->render(T_w_c, synth::FrameParams{}, image.view(), {}));
      if (last_kidnap >= 0) ++seen_since;
    }
    if (kidnap == 0 && map_obs.empty()) {
      const map::Map& mp = odometry.tracker().map();
      for (map::KeyframeSlot kf(0); kf.index < mp.maxKeyframes(); ++kf.index) {
        if (!mp.isKeyframe(kf)) continue;
        for (const map::PointId id : mp.keyframe(kf).points) {
          if (!mp.isPoint(id)) continue;
          const map::MapPoint& p = mp.point(id);
          for (int j = 0; j < p.n_obs; ++j)
            if (p.obs[static_cast<std::size_t>(j)].keyframe == kf)
              map_obs.push_back(
                  Correspondence{mp.keyframe(kf).t_ns, p.obs[static_cast<std::size_t>(j)].px.cast<double>(), p.p_w});
        }
      }
    }
    const odometry::OdometryResult o =
        odometry.processFrame(kidnap >= 0 ? std::as_const(black).view() : std::as_const(image).view(), t_ns);
    max_reset_counter = std::max(max_reset_counter, o.reset_counter);
    if (o.init_reference && o.reset_counter == 0) estimate.push_back(*o.init_reference);
    if (o.frame.pose_valid && o.reset_counter == 0) estimate.push_back(StampedPose{t_ns, o.frame.T_w_c});
    if (o.relocalised_now) {
      ++relocalisations;
      if (last_kidnap >= 0 && frames_to_recover[static_cast<std::size_t>(last_kidnap)] < 0) {
        frames_to_recover[static_cast<std::size_t>(last_kidnap)] = seen_since;
        reloc_t_ns[static_cast<std::size_t>(last_kidnap)] = t_ns;
        reloc_result[static_cast<std::size_t>(last_kidnap)] = reloc->get()->lastResult();
        const auto px = reloc->get()->relocaliser().inlierPixels();
        const auto pw = reloc->get()->relocaliser().inlierPoints();
        for (std::size_t j = 0; j < px.size() && j < pw.size(); ++j)
          reloc_inliers[static_cast<std::size_t>(last_kidnap)].push_back(Correspondence{t_ns, px[j], pw[j]});
      }
    }
  }
  // Relocalisation keeps the world: reset_counter never rises (it would on re-initialisation).
  EXPECT_EQ(max_reset_counter, 0);
  EXPECT_EQ(reloc->get()->stats().successes, static_cast<std::uint64_t>(relocalisations));

  eval::EvalOptions eo;
  eo.alignment.mode = eval::AlignMode::kSim3;
  auto m = eval::evaluate(estimate, groundtruth, eo);
  ASSERT_TRUE(m) << m.status().toString();
  const double ate = m->ate_position_m.rmse;
  std::printf("%d frames, %zu poses in the first world, ATE %.4f m, %d relocalisations\n", frames, estimate.size(), ate,
              relocalisations);
  const CameraModel& track_cam = odometry.tracker().trackingCamera();
  const PixelError map_err = errorAtGroundTruth(map_obs, m->alignment.T_gt_est, track_cam, T_imu_cam);
  std::printf(
      "  the window's %zu keyframe observations before the first kidnap: %.3f px RMS (mean %.2f, %.2f) "
      "at the ground-truth poses\n",
      map_obs.size(), map_err.rms, map_err.mean.x(), map_err.mean.y());
  int ok = 0;
  for (int k = 0; k < kKidnaps; ++k) {
    const auto ks = static_cast<std::size_t>(k);
    double err = std::nan(""), rot_err = std::nan(""), before = std::nan(""), after = 0.0;
    int n_after = 0;
    // Which stage loses accuracy: the relocaliser's own pose (this frame's), against the
    // tracking before the blackout and after the bootstrap from its inliers (the next 0.3 s).
    for (std::size_t e = 0; e < m->errors.size(); ++e) {
      const eval::PoseError& pe = m->errors[e];
      if (pe.t_ns < static_cast<std::int64_t>(blackoutStart(k) * 1e9)) before = pe.position_error_m;
      if (pe.t_ns == reloc_t_ns[ks]) {
        err = pe.position_error_m;
        rot_err = pe.rotation_error_deg;
      } else if (reloc_t_ns[ks] > 0 && pe.t_ns > reloc_t_ns[ks] && pe.t_ns <= reloc_t_ns[ks] + 300'000'000) {
        after += pe.position_error_m;
        ++n_after;
      }
    }
    std::printf("  kidnap %d at %.1f s: recovered after %d frames, position error %.4f m (2 x ATE %.4f m)\n", k,
                blackoutStart(k), frames_to_recover[ks], err, 2.0 * ate);
    const PixelError in_err = errorAtGroundTruth(reloc_inliers[ks], m->alignment.T_gt_est, track_cam, T_imu_cam);
    std::printf(
        "    relocaliser: %d inliers, %.2f px RMS (%.2f px, mean %.2f, %.2f at the ground-truth pose), rotation "
        "error %.3f deg; tracked before %.4f m, mean over the next 0.3 s %.4f m\n",
        reloc_result[ks].inliers, reloc_result[ks].rms_px, in_err.rms, in_err.mean.x(), in_err.mean.y(), rot_err,
        before, n_after > 0 ? after / n_after : std::nan(""));
    EXPECT_GE(frames_to_recover[ks], 0) << "kidnap " << k << " not recovered";
    EXPECT_LE(frames_to_recover[ks], 5) << "kidnap " << k;
    EXPECT_LE(err, 2.0 * ate) << "kidnap " << k;  // NaN (no pose at the relocalised frame) fails too
    ok += frames_to_recover[ks] >= 0 && frames_to_recover[ks] <= 5 && err <= 2.0 * ate;
  }
  EXPECT_EQ(ok, kKidnaps);
  // The first lap was tracked and scored too: the ATE is the VO's, not a handful of poses'.
  EXPECT_GT(static_cast<double>(estimate.size()), 0.6 * kLapS * kRateHz);
}

}  // namespace
}  // namespace flyvo::reloc
