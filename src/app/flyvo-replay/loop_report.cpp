// The replay's loop-closure report: keyframes_optimised.tum, loops.csv (each accepted loop
// against the ground truth where there is one), the ATE of the odometry alone and of the
// keyframes before and after the final optimisation, and the loop counts in metrics.json.

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <numbers>
#include <string>

#include "flyvo/eval/eval.h"
#include "flyvo/io/trajectory_io.h"
#include "session.h"

namespace flyvo::app {

namespace {

namespace fs = std::filesystem;

std::string number(double v) {
  if (!std::isfinite(v)) return "null";
  char buf[64];
  std::snprintf(buf, sizeof(buf), "%.6g", v);
  return buf;
}

// The ground-truth pose nearest to t_ns within 20 ms, or null.
const StampedPose* groundTruthAt(const Trajectory& gt, std::int64_t t_ns) {
  const StampedPose* best = nullptr;
  std::int64_t best_dt = 20'000'000;
  for (const StampedPose& p : gt) {
    const std::int64_t dt = std::llabs(p.t_ns - t_ns);
    if (dt <= best_dt) {
      best_dt = dt;
      best = &p;
    }
  }
  return best;
}

// Sim(3)-aligned ATE RMSE (m) of a trajectory, NaN without ground truth or poses.
double ate(const Trajectory& estimate, const Trajectory& gt, double* scale = nullptr) {
  if (gt.empty() || estimate.size() < 10) return std::nan("");
  eval::EvalOptions eopt;
  eopt.alignment.mode = eval::AlignMode::kSim3;
  auto m = eval::evaluate(estimate, gt, eopt);
  if (!m) return std::nan("");
  if (scale != nullptr) *scale = m->sim3_scale;
  return m->ate_position_m.rmse;
}

struct LoopError {
  double distance_m = std::nan("");
  double position_error_m = std::nan("");
  double rotation_error_deg = std::nan("");
};

// The loop's relative pose against the ground truth's, the estimate's translation in metres by
// the odometry's Sim(3) scale.
LoopError loopError(const loop::LoopResult& l, const Trajectory& gt, double metres_per_unit) {
  LoopError e;
  const StampedPose* q = groundTruthAt(gt, l.query_t_ns);
  const StampedPose* m = groundTruthAt(gt, l.match_t_ns);
  if (q == nullptr || m == nullptr) return e;
  const SE3 T_m_q = m->T_w_c.inverse() * q->T_w_c;
  e.distance_m = T_m_q.translation().norm();
  e.position_error_m = (metres_per_unit * l.S_mc_qc.translation() - T_m_q.translation()).norm();
  const Eigen::AngleAxisd d(l.S_mc_qc.unitQuaternion().conjugate() * T_m_q.unitQuaternion());
  e.rotation_error_deg = std::abs(d.angle()) * 180.0 / std::numbers::pi;
  return e;
}

}  // namespace

Status writeLoopReport(const ReplaySession& s, const ReplayArgs& args, const ReplayStats& st,
                       std::vector<std::pair<std::string, std::string>>* keys) {
  if (!s.loop_closer) return Status::ok();
  const fs::path out(args.out_dir);
  const loop::PoseGraph& g = s.loop_closer->graph();
  Trajectory optimised, keyframes_vo;
  for (int i = 0; i < g.size(); ++i) {
    optimised.push_back(StampedPose{g.node(i).t_ns, g.node(i).S_w_c.toSE3()});
    keyframes_vo.push_back(StampedPose{g.node(i).t_ns, g.node(i).T_odom_c});
  }
  const std::string kf_path = (out / "keyframes_optimised.tum").string();
  if (Status r = io::writeTum(kf_path, optimised); !r) return {r.code(), r.toString()};

  double metres_per_unit = std::nan("");
  const double ate_vo = ate(st.estimate_vo, s.groundtruth, &metres_per_unit);
  const std::string csv_path = (out / "loops.csv").string();
  std::ofstream csv(csv_path, std::ios::trunc);
  csv << "query_keyframe,match_keyframe,query_t_ns,match_t_ns,matches,inliers,rms_px,bow_score,"
         "translation_sigma,rotation_sigma_deg,scale,tx,ty,tz,qx,qy,qz,qw,distance_m,position_error_m,"
         "rotation_error_deg\n";
  int agree = 0;
  for (const loop::LoopResult& l : st.loops) {
    const LoopError e = loopError(l, s.groundtruth, metres_per_unit);
    if (e.position_error_m < 0.05 * e.distance_m + 0.05 && e.rotation_error_deg < 2.0) ++agree;
    const Sim3& S = l.S_mc_qc;
    const Eigen::Quaterniond& q = S.unitQuaternion();
    csv << l.query_id << ',' << l.match_id << ',' << l.query_t_ns << ',' << l.match_t_ns << ',' << l.matches << ','
        << l.inliers << ',' << number(l.rms_px) << ',' << number(l.bow_score) << ',' << number(l.translation_sigma)
        << ',' << number(l.rotation_sigma_deg) << ',' << number(S.scale()) << ',' << number(S.translation().x()) << ','
        << number(S.translation().y()) << ',' << number(S.translation().z()) << ',' << number(q.x()) << ','
        << number(q.y()) << ',' << number(q.z()) << ',' << number(q.w()) << ',' << number(e.distance_m) << ','
        << number(e.position_error_m) << ',' << number(e.rotation_error_deg) << '\n';
  }
  if (!csv) return {Errc::kIo, csv_path + ": write failed"};

  const loop::LoopDetectorStats& ds = s.loop_closer->detector().stats();
  const double ate_kf_vo = ate(keyframes_vo, s.groundtruth);
  const double ate_kf_opt = ate(optimised, s.groundtruth);
  keys->emplace_back("loop_closure", "true");
  keys->emplace_back("loops_accepted", std::to_string(st.loops.size()));
  keys->emplace_back("loops_agreeing_with_groundtruth", std::to_string(agree));
  keys->emplace_back("loop_verifications", std::to_string(ds.verifications));
  keys->emplace_back("loop_corrections", std::to_string(s.loop_closer->correctionCount()));
  keys->emplace_back("pose_graph_keyframes", std::to_string(g.size()));
  keys->emplace_back("ate_vo_m", number(ate_vo));
  keys->emplace_back("ate_keyframes_vo_m", number(ate_kf_vo));
  keys->emplace_back("ate_keyframes_optimised_m", number(ate_kf_opt));
  std::printf(
      "flyvo-replay: loop closure: %llu keyframes, %llu candidate islands, %llu consistent, %llu verified, %zu loops "
      "accepted (%d agree with ground truth), %d corrections; ATE odometry %.4f m; keyframes %.4f m odometry, "
      "%.4f m optimised\n",
      static_cast<unsigned long long>(ds.keyframes), static_cast<unsigned long long>(ds.candidates),
      static_cast<unsigned long long>(ds.consistent), static_cast<unsigned long long>(ds.verifications),
      st.loops.size(), agree, s.loop_closer->correctionCount(), ate_vo, ate_kf_vo, ate_kf_opt);
  return Status::ok();
}

}  // namespace flyvo::app
