#include <algorithm>
#include <cstdio>
#include <cstdlib>
#include <string>

#include "flyvo/eval/eval.h"

namespace flyvo::eval {
namespace {

std::string seconds(std::int64_t t_ns) {
  char buf[64];
  std::snprintf(buf, sizeof(buf), "%.6f s", static_cast<double>(t_ns) * 1e-9);
  return buf;
}

std::string range(const Trajectory& traj) {
  // Appended piecewise: g++ 12 warns falsely (-Wrestrict) about "literal" + std::string&&.
  std::string out = "[";
  out += seconds(traj.front().t_ns);
  out += ", ";
  out += seconds(traj.back().t_ns);
  out += "]";
  return out;
}

Status checkIncreasing(const Trajectory& traj, const char* what) {
  for (std::size_t i = 1; i < traj.size(); ++i) {
    if (traj[i].t_ns <= traj[i - 1].t_ns) {
      return {Errc::kInvalid, std::string(what) + ": timestamps not strictly increasing at pose " + std::to_string(i) +
                                  " (" + std::to_string(traj[i - 1].t_ns) + " ns then " + std::to_string(traj[i].t_ns) +
                                  " ns)"};
    }
  }
  return Status::ok();
}

}  // namespace

Result<Association> associate(const Trajectory& estimate, const Trajectory& groundtruth,
                              const AssociationOptions& options) {
  if (estimate.empty()) return Status(Errc::kInvalid, "estimate: trajectory is empty");
  if (groundtruth.empty()) return Status(Errc::kInvalid, "ground truth: trajectory is empty");
  if (options.max_dt_ns < 0) {
    return Status(Errc::kInvalid, "association: max_dt_ns must be >= 0, got " + std::to_string(options.max_dt_ns));
  }
  if (Status s = checkIncreasing(estimate, "estimate"); !s) return s;
  if (Status s = checkIncreasing(groundtruth, "ground truth"); !s) return s;

  const std::int64_t tol = options.max_dt_ns;
  if (estimate.back().t_ns + tol < groundtruth.front().t_ns || groundtruth.back().t_ns + tol < estimate.front().t_ns) {
    return Status(Errc::kInvalid, "no time overlap: estimate covers " + range(estimate) + ", ground truth covers " +
                                      range(groundtruth) + " (same clock and units?)");
  }

  Association out;
  out.pairs.reserve(std::min(estimate.size(), groundtruth.size()));
  std::size_t g = 0;  // both are sorted, so the nearest gt index never moves backwards
  for (std::size_t e = 0; e < estimate.size(); ++e) {
    const std::int64_t t = estimate[e].t_ns;
    while (g + 1 < groundtruth.size() && groundtruth[g + 1].t_ns <= t) ++g;
    std::size_t best = g;
    if (g + 1 < groundtruth.size() && std::llabs(groundtruth[g + 1].t_ns - t) < std::llabs(groundtruth[g].t_ns - t)) {
      best = g + 1;
    }
    const std::int64_t dt = t - groundtruth[best].t_ns;
    if (std::llabs(dt) > tol) continue;
    const MatchedPair pair{static_cast<int>(e), static_cast<int>(best), dt};
    if (!out.pairs.empty() && out.pairs.back().gt_index == pair.gt_index) {
      // The estimate is denser than the ground truth here: one gt pose, the closer estimate.
      if (std::llabs(dt) < std::llabs(out.pairs.back().dt_ns)) out.pairs.back() = pair;
      continue;
    }
    out.pairs.push_back(pair);
  }

  if (out.pairs.empty()) {
    return Status(Errc::kInvalid, "no estimate pose within " + std::to_string(tol) +
                                      " ns of a ground-truth pose: estimate covers " + range(estimate) +
                                      ", ground truth covers " + range(groundtruth));
  }
  for (const MatchedPair& p : out.pairs) {
    out.max_abs_dt_ns = std::max<std::int64_t>(out.max_abs_dt_ns, std::llabs(p.dt_ns));
  }
  return out;
}

}  // namespace flyvo::eval
