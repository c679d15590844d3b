#pragma once
// A keyframe pose graph with Sim(3) nodes, solved with Ceres.
//
// Nodes are keyframes, named by their FrameId, each with a similarity pose S_w_c (world from
// camera; the scale is the local scale of the odometry at that keyframe, so scale drift is
// something the graph can undo). Edges are the odometry between consecutive keyframes (the
// VO's relative pose, a similarity of scale 1) and loops (a verified similarity between two
// keyframes). Each edge carries a 7x7 information matrix in the tangent order of Sim3,
// [translation; rotation; log-scale], in the frame of the edge's first keyframe. The oldest
// node is the gauge: it stays where it is.
//
// One wrong loop must not bend the map. Loop edges are solved under a Huber loss first: it is
// convex, so the solution does not depend on where the solver starts, and a single loop's pull
// is bounded. A loop whose chi-square error at that solution stays above `outlier_chi2` is
// switched off, and the graph is solved again without it, from where the first solve stopped
// (the first has half the time budget); a switched-off loop that the new solution agrees with
// comes back for one more solve. Every loop is tested afresh at the next optimisation.
//
// Bounded memory: configure() reserves every node and edge; afterwards the graph allocates
// only inside Ceres, during optimise(). When a new keyframe finds the graph full, the graph
// thins itself evenly: it removes the node whose two odometry edges together span the fewest
// original keyframes (the oldest on a tie), never the oldest node, the newest node, or a node a
// loop touches, and merges its two odometry edges into one (the relative poses composed, the
// covariances added). When every interior node carries a loop, the oldest loop is dropped
// first. When the loop edges are full, the oldest loop is dropped.
//
// Threads: a PoseGraph belongs to one thread (the loop thread); optimise() may take up to the
// configured time budget. The result reaches other threads through a CorrectionChannel (a
// sequence lock: publishing and reading take no lock and never block either side).

#include <cstdint>
#include <memory>
#include <vector>

#include "flyvo/core/frame_id.h"
#include "flyvo/core/seqlock.h"
#include "flyvo/core/status.h"
#include "flyvo/geometry/se3.h"
#include "flyvo/geometry/sim3.h"

namespace flyvo::loop {

struct PoseGraphParams {
  int max_keyframes = 2000;  // nodes held; the graph thins itself beyond
  int max_loops = 200;       // loop edges held; the oldest goes beyond
  // Default odometry information (addKeyframe without an explicit matrix): standard deviations
  // of the relative pose between consecutive keyframes.
  double odometry_sigma_translation = 0.02;         // a fraction of the distance between the keyframes
  double odometry_sigma_translation_min_m = 0.005;  // in the odometry's units
  double odometry_sigma_rotation_deg = 0.5;
  double odometry_sigma_log_scale = 0.01;  // relative scale change between the two keyframes
  // Loops: the Huber loss's threshold on the whitened error, and the chi-square error (7
  // degrees of freedom) above which a loop is switched off after the first solve.
  double loop_huber_scale = 1.0;
  double outlier_chi2 = 50.0;
  // Ceres: the wall-time budget and the iterations of one optimise() (both solves).
  double max_solver_time_s = 0.2;
  int max_iterations = 50;

  Status validate() const;
};

// Odometry information from the parameters' standard deviations, for the relative pose
// T_a_b between two consecutive keyframes.
Matrix7d odometryInformation(const PoseGraphParams& params, const SE3& T_a_b);

// A node as the graph holds it.
struct PoseGraphNode {
  FrameId id;
  std::int64_t t_ns = 0;
  SE3 T_odom_c;  // the pose the odometry gave (its own world, "odom")
  Sim3 S_w_c;    // the optimised pose (initially the odometry pose under the latest correction)
};

struct OptimiseSummary {
  int nodes = 0;
  int odometry_edges = 0;
  int loops = 0;           // loop edges held
  int loops_rejected = 0;  // switched off at this optimisation
  int iterations = 0;      // both solves
  double initial_cost = 0.0;
  double final_cost = 0.0;
  double solve_time_s = 0.0;
  bool converged = false;  // false when the time or iteration budget stopped a solve
};

class PoseGraph {
 public:
  PoseGraph();
  ~PoseGraph();
  PoseGraph(const PoseGraph&) = delete;
  PoseGraph& operator=(const PoseGraph&) = delete;

  // Reserves all storage and empties the graph.
  Status configure(const PoseGraphParams& params);
  const PoseGraphParams& params() const { return params_; }
  void clear();

  // Appends a keyframe with its odometry pose. From the second on, an odometry edge links it to
  // the newest node: T_odom_prev^-1 T_odom_c with the parameters' information, or with the
  // given one. Ids must increase. The node starts at correction() * T_odom_c.
  Status addKeyframe(FrameId id, std::int64_t t_ns, const SE3& T_odom_c);
  Status addKeyframe(FrameId id, std::int64_t t_ns, const SE3& T_odom_c, const Matrix7d& odometry_information);

  // A loop: S_a_b maps keyframe b's camera frame into keyframe a's. Both must be held
  // (Errc::kNotFound names the missing one) and differ.
  Status addLoop(FrameId a, FrameId b, const Sim3& S_a_b, const Matrix7d& information);

  // Solves the graph within the time budget and updates every node's S_w_c.
  Result<OptimiseSummary> optimise();

  int size() const { return static_cast<int>(nodes_.size()); }
  int loopCount() const { return static_cast<int>(loops_.size()); }
  bool contains(FrameId id) const { return find(id) >= 0; }
  // Oldest first; index in [0, size()).
  const PoseGraphNode& node(int index) const { return nodes_[static_cast<std::size_t>(index)]; }
  // The node's optimised pose, or Errc::kNotFound.
  Result<Sim3> pose(FrameId id) const;

  // S_w_odom at the newest keyframe: the optimised pose times the inverse of its odometry pose
  // (identity before the first optimisation). A later odometry pose T_odom_c is corrected as
  // correction().applyToPose(T_odom_c).
  Sim3 correction() const;

 private:
  struct OdometryEdge {
    SE3 T_a_b;  // from node i to node i + 1
    Matrix7d information;
    int span = 1;  // original keyframes it covers
  };
  struct LoopEdge {
    FrameId a, b;
    Sim3 S_a_b;
    Matrix7d information;
    bool active = true;
  };

  struct Solver;  // Ceres' problem and the parameter blocks, beside the sources

  int find(FrameId id) const;
  void makeRoom();

  PoseGraphParams params_;
  std::vector<PoseGraphNode> nodes_;
  std::vector<OdometryEdge> odometry_;  // odometry_[i] links nodes_[i] and nodes_[i + 1]
  std::vector<LoopEdge> loops_;
  std::vector<std::uint8_t> scratch_marks_;  // per node, for makeRoom()
  std::unique_ptr<Solver> solver_;
};

// The correction as the tracker side reads it: trivially copyable, so that it passes through
// a sequence lock.
struct Correction {
  std::uint64_t generation = 0;  // 0: no optimisation yet; +1 at each publish
  FrameId keyframe;              // the newest keyframe at that optimisation
  std::int64_t t_ns = 0;         // its time
  double q_xyzw[4] = {0.0, 0.0, 0.0, 1.0};
  double t[3] = {0.0, 0.0, 0.0};
  double scale = 1.0;

  Sim3 S_w_odom() const;
  static Correction from(const Sim3& S_w_odom, FrameId keyframe, std::int64_t t_ns, std::uint64_t generation);
};

// Written by the loop thread after each optimise(), read by any thread (the tracker, the
// outputs); see SeqLock.
using CorrectionChannel = SeqLock<Correction>;

}  // namespace flyvo::loop
