#pragma once
// Sim(3) verification of one loop candidate (see loop_detector.h): descriptor matches,
// 3-D-3-D RANSAC with Eigen::umeyama, guided matching over the candidate's neighbours, a refit
// and the acceptance tests. Buffers are sized by the constructor; verify() allocates nothing
// (Eigen::umeyama runs on matrices of fixed maximum size).

#include <array>
#include <random>

#include <Eigen/Core>

#include "flyvo/camera/camera_model.h"
#include "flyvo/loop/loop_detector.h"
#include "loop_store.h"

namespace flyvo::loop {

class Sim3Verifier {
 public:
  // The most point pairs a fit takes (matrices of this fixed maximum size).
  static constexpr int kMaxPairs = 512;

  // Borrows config, camera and store for its lifetime.
  Sim3Verifier(const LoopDetectorConfig& config, const CameraModel& camera, const LoopStore& store);

  // Verifies keyframe slot q against candidate slot c; fills *out (accepted or the reason).
  bool verify(int q, int c, LoopResult* out);

 private:
  struct Pair {
    int q = 0;         // point index in the query keyframe
    int old_slot = 0;  // the old keyframe holding the matched point
    int old = 0;       // its point index there
  };
  int putativeMatches(int q, int c);
  // Inliers of S among pairs_[0, n) into inlier_; returns their count and the summed squared
  // reprojection error in *sq.
  int countInliers(int q, const Sim3& S, int n, double* sq);
  bool ransac(int q, int n, Sim3* S);
  int guidedMatches(int q, int c, const Sim3& S);
  bool fit(int n_inliers, Sim3* S) const;  // Umeyama on the inlier pairs
  void covariance(int n_inliers, const Sim3& S, int c, LoopResult* out) const;
  bool reprojects(int slot, const Eigen::Vector3d& p_w, const Eigen::Vector2d& px, double* sq) const;

  const LoopDetectorConfig& config_;
  const CameraModel& camera_;
  const LoopStore& store_;
  int q_slot_ = 0;  // the query keyframe of the current verify()
  std::mt19937 rng_;
  std::vector<Pair> pairs_;
  std::vector<int> inlier_;  // indices into pairs_
  std::vector<int> best_inlier_;
  std::vector<int> q_best_;  // guided matching: best candidate distance per query point
  std::vector<Pair> q_pair_;
  std::vector<int> old_claimed_;  // putative matching: query point claiming each old point
};

}  // namespace flyvo::loop
