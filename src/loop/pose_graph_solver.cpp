#include "pose_graph_solver.h"

#include <ceres/ceres.h>

#include <cmath>

namespace flyvo::loop {
namespace {

// The error of edge a -> b: S_a_b^-1 (S_w_a^-1 S_w_b), written as [translation; 2 vec(q);
// log-scale], the first-order Sim3 logarithm, and whitened. The measurement's numbers enter as
// plain doubles (a double times a Jet is a fraction of a Jet times a Jet), and the whitening
// skips the zeros below its diagonal.
struct Sim3EdgeCost {
  Sim3EdgeCost(const Sim3& S_a_b, const Matrix7d& sqrt_information)
      : R_m_inv(S_a_b.unitQuaternion().conjugate().toRotationMatrix()),
        q_m_inv(S_a_b.unitQuaternion().conjugate()),
        t_m(S_a_b.translation()),
        inv_s_m(1.0 / S_a_b.scale()),
        log_s_m(std::log(S_a_b.scale())),
        sqrt_info(sqrt_information) {}

  template <class T>
  bool operator()(const T* q_a_ptr, const T* ts_a, const T* q_b_ptr, const T* ts_b, T* residual) const {
    using std::exp;
    using V3 = Eigen::Matrix<T, 3, 1>;
    const Eigen::Map<const Eigen::Quaternion<T>> q_a(q_a_ptr);
    const Eigen::Map<const Eigen::Quaternion<T>> q_b(q_b_ptr);
    const Eigen::Map<const V3> t_a(ts_a);
    const Eigen::Map<const V3> t_b(ts_b);
    const Eigen::Quaternion<T> q_a_inv = q_a.conjugate();
    const Eigen::Quaternion<T> q_ab = q_a_inv * q_b;
    const V3 t_ab = exp(-ts_a[3]) * (q_a_inv * (t_b - t_a));
    T e[7];
    for (int i = 0; i < 3; ++i) {
      e[i] = inv_s_m * (R_m_inv(i, 0) * (t_ab[0] - t_m[0]) + R_m_inv(i, 1) * (t_ab[1] - t_m[1]) +
                        R_m_inv(i, 2) * (t_ab[2] - t_m[2]));
    }
    // The vector part of q_m_inv * q_ab, doubled.
    const double mw = q_m_inv.w(), mx = q_m_inv.x(), my = q_m_inv.y(), mz = q_m_inv.z();
    e[3] = 2.0 * (mw * q_ab.x() + mx * q_ab.w() + my * q_ab.z() - mz * q_ab.y());
    e[4] = 2.0 * (mw * q_ab.y() - mx * q_ab.z() + my * q_ab.w() + mz * q_ab.x());
    e[5] = 2.0 * (mw * q_ab.z() + mx * q_ab.y() - my * q_ab.x() + mz * q_ab.w());
    e[6] = ts_b[3] - ts_a[3] - log_s_m;
    for (int i = 0; i < 7; ++i) {
      T r = sqrt_info(i, i) * e[i];
      for (int j = i + 1; j < 7; ++j) {
        if (sqrt_info(i, j) != 0.0) r += sqrt_info(i, j) * e[j];
      }
      residual[i] = r;
    }
    return true;
  }

  Eigen::Matrix3d R_m_inv;
  Eigen::Quaterniond q_m_inv;
  Eigen::Vector3d t_m;
  double inv_s_m;
  double log_s_m;
  Matrix7d sqrt_info;  // upper triangular
};

Matrix7d sqrtInformation(const Matrix7d& information) {
  // information = L L^T, so L^T is the whitening: |L^T e|^2 = e^T information e.
  return Matrix7d(information.llt().matrixL().transpose());
}

}  // namespace

void PoseGraph::Solver::reserve(int nodes, int loops) {
  q_xyzw.reserve(static_cast<std::size_t>(nodes));
  t_log_s.reserve(static_cast<std::size_t>(nodes));
  edges.reserve(static_cast<std::size_t>(nodes + loops));
}

void PoseGraph::Solver::load(const std::vector<PoseGraphNode>& nodes) {
  q_xyzw.clear();
  t_log_s.clear();
  edges.clear();
  for (const PoseGraphNode& n : nodes) {
    const Eigen::Quaterniond& q = n.S_w_c.unitQuaternion();
    const Eigen::Vector3d& t = n.S_w_c.translation();
    q_xyzw.push_back({q.x(), q.y(), q.z(), q.w()});
    t_log_s.push_back({t.x(), t.y(), t.z(), std::log(n.S_w_c.scale())});
  }
}

void PoseGraph::Solver::store(std::vector<PoseGraphNode>& nodes) const {
  for (std::size_t i = 0; i < nodes.size(); ++i) {
    const auto& q = q_xyzw[i];
    const auto& t = t_log_s[i];
    nodes[i].S_w_c =
        Sim3(Eigen::Quaterniond(q[3], q[0], q[1], q[2]), Eigen::Vector3d(t[0], t[1], t[2]), std::exp(t[3]));
  }
}

void PoseGraph::Solver::addEdge(int a, int b, const Sim3& S_a_b, const Matrix7d& information, bool robust) {
  edges.push_back({a, b, S_a_b, sqrtInformation(information), robust});
}

PoseGraph::Solver::Run PoseGraph::Solver::solve(double budget_s, int max_iterations, double huber_scale) {
  ceres::Problem::Options problem_options;
  problem_options.manifold_ownership = ceres::DO_NOT_TAKE_OWNERSHIP;
  problem_options.loss_function_ownership = ceres::DO_NOT_TAKE_OWNERSHIP;
  ceres::Problem problem(problem_options);
  ceres::EigenQuaternionManifold quaternion;
  ceres::HuberLoss huber(huber_scale);
  for (const Edge& e : edges) {
    auto* cost =
        new ceres::AutoDiffCostFunction<Sim3EdgeCost, 7, 4, 4, 4, 4>(new Sim3EdgeCost(e.S_a_b, e.sqrt_information));
    const auto a = static_cast<std::size_t>(e.a);
    const auto b = static_cast<std::size_t>(e.b);
    problem.AddResidualBlock(cost, e.robust ? &huber : nullptr, q_xyzw[a].data(), t_log_s[a].data(), q_xyzw[b].data(),
                             t_log_s[b].data());
  }
  for (auto& q : q_xyzw) {
    if (problem.HasParameterBlock(q.data())) problem.SetManifold(q.data(), &quaternion);
  }
  if (problem.HasParameterBlock(q_xyzw[0].data())) {
    problem.SetParameterBlockConstant(q_xyzw[0].data());
    problem.SetParameterBlockConstant(t_log_s[0].data());
  }

  ceres::Solver::Options options;
  options.linear_solver_type = ceres::SPARSE_NORMAL_CHOLESKY;
  // Dogleg keeps its factorisation when a step fails, and from a drifted start it needs fewer
  // iterations than Levenberg-Marquardt on these graphs.
  options.trust_region_strategy_type = ceres::DOGLEG;
  options.max_num_iterations = max_iterations;
  options.max_solver_time_in_seconds = budget_s;
  options.num_threads = 1;  // deterministic, and the loop thread is one thread
  options.logging_type = ceres::SILENT;
  options.minimizer_progress_to_stdout = false;
  ceres::Solver::Summary summary;
  ceres::Solve(options, &problem, &summary);

  Run run;
  run.initial_cost = summary.initial_cost;
  run.final_cost = summary.final_cost;
  run.iterations = static_cast<int>(summary.iterations.size());
  run.converged = summary.termination_type == ceres::CONVERGENCE;
  for (auto& q : q_xyzw) Eigen::Map<Eigen::Quaterniond>(q.data()).normalize();
  return run;
}

double PoseGraph::Solver::chi2(int a, int b, const Sim3& S_a_b, const Matrix7d& information) const {
  const Sim3EdgeCost cost(S_a_b, sqrtInformation(information));
  Vector7d r;
  const auto ia = static_cast<std::size_t>(a);
  const auto ib = static_cast<std::size_t>(b);
  cost(q_xyzw[ia].data(), t_log_s[ia].data(), q_xyzw[ib].data(), t_log_s[ib].data(), r.data());
  return r.squaredNorm();
}

}  // namespace flyvo::loop
