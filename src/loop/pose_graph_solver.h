#pragma once
// PoseGraph's solver: the nodes' parameter blocks, the edges of one solve, and Ceres behind
// them. Each node is two blocks: its rotation (a unit quaternion, on Ceres' quaternion
// manifold) and [translation; log-scale], so the scale stays positive and drifts
// multiplicatively.

#include <array>
#include <vector>

#include "flyvo/loop/pose_graph.h"

namespace flyvo::loop {

struct PoseGraph::Solver {
  struct Run {
    double initial_cost = 0.0;
    double final_cost = 0.0;
    int iterations = 0;
    bool converged = false;
  };
  struct Edge {
    int a = 0;
    int b = 0;
    Sim3 S_a_b;
    Matrix7d sqrt_information;  // upper triangular, information = sqrt^T sqrt
    bool robust = false;
  };

  void reserve(int nodes, int loops);
  void load(const std::vector<PoseGraphNode>& nodes);
  void store(std::vector<PoseGraphNode>& nodes) const;
  void clearEdges() { edges.clear(); }
  void addEdge(int a, int b, const Sim3& S_a_b, const Matrix7d& information, bool robust);
  // Node 0 is held fixed.
  Run solve(double budget_s, int max_iterations, double huber_scale);
  // The edge's squared whitened error at the current values.
  double chi2(int a, int b, const Sim3& S_a_b, const Matrix7d& information) const;

  std::vector<std::array<double, 4>> q_xyzw;
  std::vector<std::array<double, 4>> t_log_s;
  std::vector<Edge> edges;
};

}  // namespace flyvo::loop
