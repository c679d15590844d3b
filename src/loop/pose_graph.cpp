#include "flyvo/loop/pose_graph.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <numbers>
#include <string>

#include "flyvo/loop/pose_graph_params.h"
#include "pose_graph_solver.h"

namespace flyvo::loop {

Status PoseGraphParams::validate() const { return config::check(*this, "PoseGraphParams."); }

Matrix7d odometryInformation(const PoseGraphParams& params, const SE3& T_a_b) {
  const double sigma_t =
      std::max(params.odometry_sigma_translation * T_a_b.translation().norm(), params.odometry_sigma_translation_min_m);
  const double sigma_r = params.odometry_sigma_rotation_deg * std::numbers::pi / 180.0;
  Vector7d d;
  d << Eigen::Vector3d::Constant(1.0 / (sigma_t * sigma_t)), Eigen::Vector3d::Constant(1.0 / (sigma_r * sigma_r)),
      1.0 / (params.odometry_sigma_log_scale * params.odometry_sigma_log_scale);
  return d.asDiagonal();
}

Sim3 Correction::S_w_odom() const {
  return Sim3(Eigen::Quaterniond(q_xyzw[3], q_xyzw[0], q_xyzw[1], q_xyzw[2]), Eigen::Vector3d(t[0], t[1], t[2]), scale);
}

Correction Correction::from(const Sim3& S_w_odom, FrameId keyframe, std::int64_t t_ns, std::uint64_t generation) {
  Correction c;
  c.generation = generation;
  c.keyframe = keyframe;
  c.t_ns = t_ns;
  const Eigen::Quaterniond& q = S_w_odom.unitQuaternion();
  c.q_xyzw[0] = q.x();
  c.q_xyzw[1] = q.y();
  c.q_xyzw[2] = q.z();
  c.q_xyzw[3] = q.w();
  for (int i = 0; i < 3; ++i) c.t[i] = S_w_odom.translation()[i];
  c.scale = S_w_odom.scale();
  return c;
}

PoseGraph::PoseGraph() : solver_(std::make_unique<Solver>()) {}
PoseGraph::~PoseGraph() = default;

Status PoseGraph::configure(const PoseGraphParams& params) {
  if (Status s = params.validate(); !s) return s;
  params_ = params;
  const auto n = static_cast<std::size_t>(params.max_keyframes);
  nodes_.clear();
  odometry_.clear();
  loops_.clear();
  nodes_.reserve(n);
  odometry_.reserve(n);
  loops_.reserve(static_cast<std::size_t>(params.max_loops));
  scratch_marks_.assign(n, 0);
  solver_->reserve(params.max_keyframes, params.max_loops);
  return Status::ok();
}

void PoseGraph::clear() {
  nodes_.clear();
  odometry_.clear();
  loops_.clear();
}

int PoseGraph::find(FrameId id) const {
  const auto it =
      std::lower_bound(nodes_.begin(), nodes_.end(), id, [](const PoseGraphNode& n, FrameId v) { return n.id < v; });
  if (it == nodes_.end() || it->id != id) return -1;
  return static_cast<int>(it - nodes_.begin());
}

Status PoseGraph::addKeyframe(FrameId id, std::int64_t t_ns, const SE3& T_odom_c) {
  const SE3 T_prev_c = nodes_.empty() ? SE3() : nodes_.back().T_odom_c.inverse() * T_odom_c;
  return addKeyframe(id, t_ns, T_odom_c, odometryInformation(params_, T_prev_c));
}

Status PoseGraph::addKeyframe(FrameId id, std::int64_t t_ns, const SE3& T_odom_c,
                              const Matrix7d& odometry_information) {
  if (nodes_.capacity() == 0) return Status(Errc::kInvalid, "PoseGraph::addKeyframe: configure() first");
  if (!id.valid()) return Status(Errc::kInvalid, "PoseGraph::addKeyframe: invalid keyframe id");
  if (!nodes_.empty() && id <= nodes_.back().id) {
    return Status(Errc::kInvalid, "PoseGraph::addKeyframe: keyframe id " + std::to_string(id.value) +
                                      " is not above the newest, " + std::to_string(nodes_.back().id.value));
  }
  if (!odometry_information.allFinite()) {
    return Status(Errc::kInvalid, "PoseGraph::addKeyframe: odometry information of keyframe " +
                                      std::to_string(id.value) + " is not finite");
  }
  if (size() == params_.max_keyframes) makeRoom();
  PoseGraphNode node;
  node.id = id;
  node.t_ns = t_ns;
  node.T_odom_c = T_odom_c;
  if (nodes_.empty()) {
    node.S_w_c = Sim3(T_odom_c);
  } else {
    const PoseGraphNode& prev = nodes_.back();
    const SE3 T_prev_c = prev.T_odom_c.inverse() * T_odom_c;
    node.S_w_c = prev.S_w_c * Sim3(T_prev_c);
    odometry_.push_back({T_prev_c, odometry_information, 1});
  }
  nodes_.push_back(node);
  return Status::ok();
}

Status PoseGraph::addLoop(FrameId a, FrameId b, const Sim3& S_a_b, const Matrix7d& information) {
  for (FrameId id : {a, b}) {
    if (find(id) < 0) {
      return Status(Errc::kNotFound,
                    "PoseGraph::addLoop: keyframe " + std::to_string(id.value) + " is not in the graph");
    }
  }
  if (a == b)
    return Status(Errc::kInvalid, "PoseGraph::addLoop: a loop from keyframe " + std::to_string(a.value) + " to itself");
  if (!information.allFinite() || !(S_a_b.scale() > 0.0) || !S_a_b.translation().allFinite()) {
    return Status(Errc::kInvalid, "PoseGraph::addLoop: loop " + std::to_string(a.value) + "-" +
                                      std::to_string(b.value) + " has a non-finite or non-positive value");
  }
  if (loopCount() == params_.max_loops) loops_.erase(loops_.begin());
  loops_.push_back({a, b, S_a_b, information, true});
  return Status::ok();
}

void PoseGraph::makeRoom() {
  // Mark the nodes a loop holds on to; they are kept.
  std::fill(scratch_marks_.begin(), scratch_marks_.end(), 0);
  const int n = size();
  for (;;) {
    int free_interior = 0;
    for (const LoopEdge& loop : loops_) {
      for (FrameId id : {loop.a, loop.b}) scratch_marks_[static_cast<std::size_t>(find(id))] = 1;
    }
    for (int i = 1; i + 1 < n; ++i) free_interior += scratch_marks_[static_cast<std::size_t>(i)] == 0;
    if (free_interior > 0 || loops_.empty()) break;
    loops_.erase(loops_.begin());
    std::fill(scratch_marks_.begin(), scratch_marks_.end(), 0);
  }
  int best = -1;
  int best_span = 0;
  for (int i = 1; i + 1 < n; ++i) {
    if (scratch_marks_[static_cast<std::size_t>(i)] != 0) continue;
    const int span = odometry_[static_cast<std::size_t>(i - 1)].span + odometry_[static_cast<std::size_t>(i)].span;
    if (best < 0 || span < best_span) {
      best = i;
      best_span = span;
    }
  }
  if (best < 0) return;  // fewer than three nodes: cannot happen with max_keyframes >= 3
  // Merge edges (best - 1 -> best) and (best -> best + 1): with S = S1 S2 and each error on the
  // right, the merged error is Ad(S2^-1) e1 + e2.
  OdometryEdge& e1 = odometry_[static_cast<std::size_t>(best - 1)];
  const OdometryEdge& e2 = odometry_[static_cast<std::size_t>(best)];
  const Matrix7d Ad = Sim3(e2.T_a_b).inverse().adjoint();
  const Matrix7d covariance = Ad * e1.information.inverse() * Ad.transpose() + e2.information.inverse();
  e1.T_a_b = e1.T_a_b * e2.T_a_b;
  e1.information = covariance.inverse();
  e1.information = 0.5 * (e1.information + e1.information.transpose());
  e1.span += e2.span;
  odometry_.erase(odometry_.begin() + best);
  nodes_.erase(nodes_.begin() + best);
}

Result<Sim3> PoseGraph::pose(FrameId id) const {
  const int i = find(id);
  if (i < 0)
    return Status(Errc::kNotFound, "PoseGraph::pose: keyframe " + std::to_string(id.value) + " is not in the graph");
  return nodes_[static_cast<std::size_t>(i)].S_w_c;
}

Sim3 PoseGraph::correction() const {
  if (nodes_.empty()) return Sim3();
  const PoseGraphNode& newest = nodes_.back();
  return newest.S_w_c * Sim3(newest.T_odom_c).inverse();
}

Result<OptimiseSummary> PoseGraph::optimise() {
  OptimiseSummary summary;
  summary.nodes = size();
  summary.odometry_edges = static_cast<int>(odometry_.size());
  summary.loops = loopCount();
  if (size() < 2) return summary;
  const auto start = std::chrono::steady_clock::now();
  const auto elapsed = [&] { return std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count(); };

  solver_->load(nodes_);
  const auto addEdges = [&] {
    for (std::size_t i = 0; i < odometry_.size(); ++i) {
      solver_->addEdge(static_cast<int>(i), static_cast<int>(i + 1), Sim3(odometry_[i].T_a_b), odometry_[i].information,
                       false);
    }
    for (const LoopEdge& loop : loops_) {
      if (loop.active) solver_->addEdge(find(loop.a), find(loop.b), loop.S_a_b, loop.information, true);
    }
  };
  // The first solve, with every loop, only has to show which loops disagree with the rest:
  // half the budget. The second goes on without them, from where the first stopped; a loop
  // the second solution agrees with after all comes back for a third.
  for (LoopEdge& loop : loops_) loop.active = true;
  addEdges();
  Solver::Run run = solver_->solve(0.5 * params_.max_solver_time_s, std::max(1, params_.max_iterations / 2),
                                   params_.loop_huber_scale);
  summary.initial_cost = run.initial_cost;
  summary.iterations = run.iterations;
  const auto agrees = [&](const LoopEdge& loop) {
    return solver_->chi2(find(loop.a), find(loop.b), loop.S_a_b, loop.information) <= params_.outlier_chi2;
  };
  int changed = 0;
  for (LoopEdge& loop : loops_) {
    if (!agrees(loop)) {
      loop.active = false;
      ++changed;
    }
  }
  summary.loops_rejected = changed;
  bool again = changed > 0 || !run.converged;
  for (int pass = 0; pass < 2 && again; ++pass) {
    const double left = params_.max_solver_time_s - elapsed();
    const int iterations_left = params_.max_iterations - summary.iterations;
    if (left <= 0.0 || iterations_left <= 0) break;
    solver_->clearEdges();
    addEdges();
    run = solver_->solve(left, iterations_left, params_.loop_huber_scale);
    summary.iterations += run.iterations;
    changed = 0;
    for (LoopEdge& loop : loops_) {
      if (!loop.active && agrees(loop)) {
        loop.active = true;
        ++changed;
      }
    }
    summary.loops_rejected -= changed;
    again = changed > 0;
  }
  summary.converged = run.converged;
  summary.final_cost = run.final_cost;
  solver_->store(nodes_);
  summary.solve_time_s = elapsed();
  return summary;
}

}  // namespace flyvo::loop
