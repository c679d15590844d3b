// The geometric core of the two-view initialisation: model fit (homography and essential
// matrix), model selection, motion hypotheses, triangulation, disambiguation and scale.
#include <algorithm>
#include <cmath>
#include <numbers>
#include <optional>
#include <string>

#include <Eigen/Eigenvalues>
#include <opencv2/calib3d.hpp>
#include <opencv2/core/eigen.hpp>

#include "flyvo/initializer/initializer.h"
#include "median.h"

namespace flyvo::initializer {

namespace {

using detail::median;

struct Candidate {
  Eigen::Matrix3d R = Eigen::Matrix3d::Identity();
  Eigen::Vector3d t = Eigen::Vector3d::Zero();
  Eigen::Vector3d n = Eigen::Vector3d::UnitZ();  // plane normal (homography only)
};

struct Evaluation {
  int n_good = 0;
  std::vector<int> good;               // indices into the matches
  std::vector<Eigen::Vector3d> p_ref;  // triangulated, parallel to `good`
  double median_parallax_deg = 0.0;
};

// Triangulates the RANSAC inliers under one motion hypothesis and keeps the points in front
// of both cameras whose reprojection error stays below the threshold in both views.
Evaluation evaluate(const Candidate& c, const std::vector<cv::Point2d>& x_ref, const std::vector<cv::Point2d>& x_cur,
                    const std::vector<int>& inliers, double max_err2) {
  Evaluation ev;
  if (inliers.empty()) return ev;
  cv::Mat P1 = cv::Mat::eye(3, 4, CV_64F);
  cv::Mat P2(3, 4, CV_64F);
  for (int r = 0; r < 3; ++r) {
    for (int k = 0; k < 3; ++k) P2.at<double>(r, k) = c.R(r, k);
    P2.at<double>(r, 3) = c.t[r];
  }
  cv::Mat a(2, static_cast<int>(inliers.size()), CV_64F);
  cv::Mat b(2, static_cast<int>(inliers.size()), CV_64F);
  for (std::size_t k = 0; k < inliers.size(); ++k) {
    const auto i = static_cast<std::size_t>(inliers[k]);
    a.at<double>(0, static_cast<int>(k)) = x_ref[i].x;
    a.at<double>(1, static_cast<int>(k)) = x_ref[i].y;
    b.at<double>(0, static_cast<int>(k)) = x_cur[i].x;
    b.at<double>(1, static_cast<int>(k)) = x_cur[i].y;
  }
  cv::Mat X4;
  cv::triangulatePoints(P1, P2, a, b, X4);
  X4.convertTo(X4, CV_64F);
  const Eigen::Vector3d C2 = -c.R.transpose() * c.t;  // current camera centre, ref frame
  std::vector<double> parallax;
  for (std::size_t k = 0; k < inliers.size(); ++k) {
    const int col = static_cast<int>(k);
    const double w = X4.at<double>(3, col);
    if (std::abs(w) < 1e-12) continue;
    const Eigen::Vector3d X(X4.at<double>(0, col) / w, X4.at<double>(1, col) / w, X4.at<double>(2, col) / w);
    if (!X.allFinite() || X.z() <= 0.0) continue;
    const Eigen::Vector3d X2 = c.R * X + c.t;
    if (X2.z() <= 0.0) continue;
    const auto i = static_cast<std::size_t>(inliers[k]);
    const double e1x = X.x() / X.z() - x_ref[i].x, e1y = X.y() / X.z() - x_ref[i].y;
    const double e2x = X2.x() / X2.z() - x_cur[i].x, e2y = X2.y() / X2.z() - x_cur[i].y;
    if (e1x * e1x + e1y * e1y > max_err2 || e2x * e2x + e2y * e2y > max_err2) continue;
    const Eigen::Vector3d ray2 = X - C2;
    const double cos_par = X.dot(ray2) / (X.norm() * ray2.norm());
    parallax.push_back(std::acos(std::clamp(cos_par, -1.0, 1.0)) * 180.0 / std::numbers::pi);
    ev.good.push_back(inliers[k]);
    ev.p_ref.push_back(X);
  }
  ev.n_good = static_cast<int>(ev.good.size());
  ev.median_parallax_deg = median(parallax);
  return ev;
}

// ORB-SLAM's model scores with one pixel of noise: each direction of each match adds
// (th_score - chi2) when chi2 is below the rejection threshold.
double scoreHomography(const Eigen::Matrix3d& H, const std::vector<cv::Point2d>& x_ref,
                       const std::vector<cv::Point2d>& x_cur, double f2) {
  constexpr double kTh = 5.991;  // chi2, 2 dof, 95%
  const Eigen::Matrix3d Hinv = H.inverse();
  double score = 0.0;
  for (std::size_t i = 0; i < x_ref.size(); ++i) {
    const Eigen::Vector3d a(x_ref[i].x, x_ref[i].y, 1.0);
    const Eigen::Vector3d b(x_cur[i].x, x_cur[i].y, 1.0);
    const Eigen::Vector3d ha = H * a;
    const Eigen::Vector3d hb = Hinv * b;
    if (std::abs(ha.z()) > 1e-12) {
      const double chi2 = (ha.head<2>() / ha.z() - b.head<2>()).squaredNorm() * f2;
      if (chi2 < kTh) score += kTh - chi2;
    }
    if (std::abs(hb.z()) > 1e-12) {
      const double chi2 = (hb.head<2>() / hb.z() - a.head<2>()).squaredNorm() * f2;
      if (chi2 < kTh) score += kTh - chi2;
    }
  }
  return score;
}

double scoreEssential(const Eigen::Matrix3d& E, const std::vector<cv::Point2d>& x_ref,
                      const std::vector<cv::Point2d>& x_cur, double f2) {
  constexpr double kTh = 3.841;       // chi2, 1 dof, 95%: distance to the epipolar line
  constexpr double kThScore = 5.991;  // same scale as the homography score
  double score = 0.0;
  for (std::size_t i = 0; i < x_ref.size(); ++i) {
    const Eigen::Vector3d a(x_ref[i].x, x_ref[i].y, 1.0);
    const Eigen::Vector3d b(x_cur[i].x, x_cur[i].y, 1.0);
    const Eigen::Vector3d l2 = E * a;              // line in the current image
    const Eigen::Vector3d l1 = E.transpose() * b;  // line in the reference image
    const double n2 = l2.head<2>().squaredNorm();
    const double n1 = l1.head<2>().squaredNorm();
    if (n2 > 1e-18) {
      const double d = b.dot(l2);
      const double chi2 = d * d / n2 * f2;
      if (chi2 < kTh) score += kThScore - chi2;
    }
    if (n1 > 1e-18) {
      const double d = a.dot(l1);
      const double chi2 = d * d / n1 * f2;
      if (chi2 < kTh) score += kThScore - chi2;
    }
  }
  return score;
}

// Both epipolar distances (pixels) below the 1-dof 95% bound, at one pixel of noise.
bool epipolarInlier(const Eigen::Matrix3d& E, const cv::Point2d& xr, const cv::Point2d& xc, double f2) {
  constexpr double kTh = 3.841;
  const Eigen::Vector3d a(xr.x, xr.y, 1.0), b(xc.x, xc.y, 1.0);
  const Eigen::Vector3d l2 = E * a, l1 = E.transpose() * b;
  const double d = b.dot(l2);
  const double n2 = l2.head<2>().squaredNorm(), n1 = l1.head<2>().squaredNorm();
  if (n1 < 1e-18 || n2 < 1e-18) return false;
  return d * d / n2 * f2 < kTh && d * d / n1 * f2 < kTh;
}

std::vector<int> maskToIndices(const std::vector<uchar>& mask) {
  std::vector<int> idx;
  for (std::size_t i = 0; i < mask.size(); ++i) {
    if (mask[i]) idx.push_back(static_cast<int>(i));
  }
  return idx;
}

Eigen::Matrix3d toEigen3(const cv::Mat& m) {
  Eigen::Matrix3d e;
  cv::Mat d;
  m.convertTo(d, CV_64F);
  cv::cv2eigen(d, e);
  return e;
}

// The matches whose bearings both point forward, on the z = 1 plane.
struct PlaneMatches {
  std::vector<cv::Point2d> x_ref, x_cur;
  std::vector<int> src;  // index into matches
};

PlaneMatches toImagePlane(std::span<const Correspondence> matches) {
  PlaneMatches pm;
  for (std::size_t i = 0; i < matches.size(); ++i) {
    const Correspondence& m = matches[i];
    if (m.f_ref.z() <= 1e-9 || m.f_cur.z() <= 1e-9) continue;
    pm.x_ref.emplace_back(m.f_ref.x() / m.f_ref.z(), m.f_ref.y() / m.f_ref.z());
    pm.x_cur.emplace_back(m.f_cur.x() / m.f_cur.z(), m.f_cur.y() / m.f_cur.z());
    pm.src.push_back(static_cast<int>(i));
  }
  return pm;
}

struct ModelFit {
  cv::Mat H;
  std::vector<uchar> mask_h, mask_e;
  Eigen::Matrix3d E = Eigen::Matrix3d::Zero();
  double s_e = 0.0;
  bool have_e = false;
};

ModelFit fitModels(const PlaneMatches& pm, const InitializerConfig& config, double thr, double f2) {
  ModelFit fit;
  fit.H = cv::findHomography(pm.x_ref, pm.x_cur, cv::RANSAC, thr, fit.mask_h, config.ransac_iterations,
                             config.ransac_confidence);
  // USAC_ACCURATE adds local optimisation and a final fit on all inliers; plain RANSAC returns
  // the minimal 5-point sample's E, about a degree off at half a pixel of noise.
  const cv::Mat E_all = cv::findEssentialMat(pm.x_ref, pm.x_cur, cv::Mat::eye(3, 3, CV_64F), cv::USAC_ACCURATE,
                                             config.ransac_confidence, thr, fit.mask_e);
  // findEssentialMat may stack several solutions (3k x 3); keep the best scoring one.
  for (int k = 0; !E_all.empty() && k + 3 <= E_all.rows; k += 3) {
    const Eigen::Matrix3d Ek = toEigen3(E_all.rowRange(k, k + 3));
    const double s = scoreEssential(Ek, pm.x_ref, pm.x_cur, f2);
    if (!fit.have_e || s > fit.s_e) {
      fit.E = Ek;
      fit.s_e = s;
      fit.have_e = true;
    }
  }
  return fit;
}

// The motion hypotheses of the chosen model.
std::vector<Candidate> motionCandidates(const ModelFit& fit, bool use_h) {
  std::vector<Candidate> cands;
  if (use_h) {
    std::vector<cv::Mat> Rs, ts, ns;
    cv::decomposeHomographyMat(fit.H, cv::Mat::eye(3, 3, CV_64F), Rs, ts, ns);
    for (std::size_t k = 0; k < Rs.size(); ++k) {
      Candidate c;
      c.R = toEigen3(Rs[k]);
      cv::Mat t, n;
      ts[k].convertTo(t, CV_64F);
      ns[k].convertTo(n, CV_64F);
      c.t = Eigen::Vector3d(t.at<double>(0), t.at<double>(1), t.at<double>(2));
      c.n = Eigen::Vector3d(n.at<double>(0), n.at<double>(1), n.at<double>(2));
      cands.push_back(c);
    }
  } else {
    cv::Mat E_cv, R1, R2, t;
    cv::eigen2cv(fit.E, E_cv);
    cv::decomposeEssentialMat(E_cv, R1, R2, t);
    const Eigen::Vector3d te(t.at<double>(0), t.at<double>(1), t.at<double>(2));
    for (const cv::Mat& R : {R1, R2}) {
      for (double sign : {1.0, -1.0}) {
        Candidate c;
        c.R = toEigen3(R);
        c.t = sign * te;
        cands.push_back(c);
      }
    }
  }
  return cands;
}

// Candidate indices, most good points first (stable: ties keep the decomposition's order).
std::vector<std::size_t> rankByGoodPoints(const std::vector<Evaluation>& evals) {
  std::vector<std::size_t> order(evals.size());
  for (std::size_t k = 0; k < order.size(); ++k) order[k] = k;
  std::stable_sort(order.begin(), order.end(),
                   [&](std::size_t a, std::size_t b) { return evals[a].n_good > evals[b].n_good; });
  return order;
}

// Two motions a and b explain the data. For a homography this is the classic two-fold
// ambiguity (n, t) / (n' ~ t, t' ~ n): both reproduce the plane's matches exactly, but only
// the true one has the epipolar geometry of the matches off the plane (rocks, the objects
// around a board), so count the homography's outliers that each motion's E = [t]x R
// explains. Only when they do not decide is the plane-normal prior used (see
// prefer_facing_plane). Returns the winner, or nothing; na and nb are the off-plane counts.
std::optional<std::size_t> resolveTwoMotions(std::size_t a, std::size_t b, const std::vector<Candidate>& cands,
                                             bool use_h, const PlaneMatches& pm, const ModelFit& fit, double f2,
                                             const InitializerConfig& config, TwoViewDiagnostics& diag, int& na,
                                             int& nb) {
  na = 0;
  nb = 0;
  if (use_h) {
    const Eigen::Matrix3d Ea = hat(cands[a].t) * cands[a].R, Eb = hat(cands[b].t) * cands[b].R;
    for (std::size_t i = 0; i < pm.x_ref.size(); ++i) {
      if (fit.mask_h[i]) continue;
      na += epipolarInlier(Ea, pm.x_ref[i], pm.x_cur[i], f2) ? 1 : 0;
      nb += epipolarInlier(Eb, pm.x_ref[i], pm.x_cur[i], f2) ? 1 : 0;
    }
  }
  diag.off_plane_support = std::max(na, nb);
  diag.off_plane_support_second = std::min(na, nb);
  constexpr int kMinOffPlane = 8;
  const double za = std::abs(cands[a].n.z()), zb = std::abs(cands[b].n.z());
  if (use_h && std::max(na, nb) >= kMinOffPlane && std::max(na, nb) >= 2 * std::min(na, nb)) return na > nb ? a : b;
  // A truly planar view (a board on a table, flat ground): fall back on the prior.
  if (use_h && config.prefer_facing_plane && std::abs(za - zb) > 0.1) return za > zb ? a : b;
  return std::nullopt;
}

// Scale: metric from the height prior (distance to the best-fit plane), else median depth.
// Nothing when the fitted ground plane passes through the camera.
std::optional<double> mapScale(const std::vector<Eigen::Vector3d>& p_ref, const InitializerConfig& config) {
  if (config.height_above_ground_m > 0.0) {
    Eigen::Vector3d centroid = Eigen::Vector3d::Zero();
    for (const Eigen::Vector3d& p : p_ref) centroid += p;
    centroid /= static_cast<double>(p_ref.size());
    Eigen::Matrix3d cov = Eigen::Matrix3d::Zero();
    for (const Eigen::Vector3d& p : p_ref) cov += (p - centroid) * (p - centroid).transpose();
    const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eig(cov);
    const Eigen::Vector3d normal = eig.eigenvectors().col(0);  // smallest eigenvalue
    const double dist = std::abs(normal.dot(centroid));
    if (!(dist > 1e-9)) return std::nullopt;
    return config.height_above_ground_m / dist;
  }
  // The median, not the mean: a forward-moving camera triangulates the points near the
  // focus of expansion at almost no parallax, so a few of them land hundreds of times
  // farther than the rest and would set the scale (on KITTI 07 the map came out ~50x small).
  std::vector<double> z;
  z.reserve(p_ref.size());
  for (const Eigen::Vector3d& p : p_ref) z.push_back(p.z());
  return config.map_median_depth / median(std::move(z));
}

// The chosen motion and its triangulated points, at map scale.
void fillResult(const Candidate& c, const Evaluation& ev, std::span<const Correspondence> matches,
                const std::vector<int>& src, TwoViewResult& out) {
  out.T_cur_ref = SE3(c.R, c.t * out.scale);
  out.plane_normal_ref = c.n;
  out.points.reserve(ev.good.size());
  for (std::size_t k = 0; k < ev.good.size(); ++k) {
    const Correspondence& m = matches[static_cast<std::size_t>(src[static_cast<std::size_t>(ev.good[k])])];
    InitPoint p;
    p.px_ref = m.px_ref;
    p.px_cur = m.px_cur;
    p.f_ref = m.f_ref;
    p.f_cur = m.f_cur;
    p.p_ref = ev.p_ref[k] * out.scale;
    out.points.push_back(p);
  }
}

}  // namespace

Result<TwoViewResult> Initializer::solveTwoView(std::span<const Correspondence> matches,
                                                const InitializerConfig& config, double focal_px,
                                                TwoViewDiagnostics* diag_out) {
  TwoViewDiagnostics local;
  TwoViewDiagnostics& diag = diag_out != nullptr ? *diag_out : local;
  diag = TwoViewDiagnostics{};
  auto refuse = [&](InitReason why, const std::string& detail) -> Status {
    diag.reason = why;
    return Status(Errc::kInvalid,
                  std::string("two-view initialisation refused (") + initReasonName(why) + "): " + detail);
  };
  if (!(focal_px > 0.0)) return refuse(InitReason::kModelFitFailed, "focal_px must be > 0");
  const PlaneMatches pm = toImagePlane(matches);
  const std::vector<cv::Point2d>& x_ref = pm.x_ref;
  const std::vector<cv::Point2d>& x_cur = pm.x_cur;
  if (static_cast<int>(x_ref.size()) < config.min_inliers) {
    return refuse(InitReason::kTooFewInliers,
                  std::to_string(x_ref.size()) + " matches, need " + std::to_string(config.min_inliers));
  }
  const double thr = config.ransac_threshold_px / focal_px;
  const double f2 = focal_px * focal_px;

  const ModelFit fit = fitModels(pm, config, thr, f2);
  const bool have_h = !fit.H.empty();
  if (!have_h && !fit.have_e) return refuse(InitReason::kModelFitFailed, "RANSAC found neither H nor E");
  const Eigen::Matrix3d He = have_h ? toEigen3(fit.H) : Eigen::Matrix3d::Identity();
  const double s_h = have_h ? scoreHomography(He, x_ref, x_cur, f2) : 0.0;
  const double ratio = (s_h + fit.s_e) > 0.0 ? s_h / (s_h + fit.s_e) : 0.0;
  const bool use_h = have_h && (ratio > config.homography_ratio || !fit.have_e);

  TwoViewResult out;
  out.model = use_h ? TwoViewModel::kHomography : TwoViewModel::kEssential;
  out.score_ratio_h = ratio;
  diag.model = out.model;
  diag.score_ratio_h = ratio;

  const std::vector<int> inliers = maskToIndices(use_h ? fit.mask_h : fit.mask_e);
  const std::vector<Candidate> cands = motionCandidates(fit, use_h);
  out.model_inliers = static_cast<int>(inliers.size());
  diag.model_inliers = out.model_inliers;
  if (out.model_inliers < config.min_inliers) {
    return refuse(InitReason::kTooFewInliers, std::string(twoViewModelName(out.model)) + " has " +
                                                  std::to_string(inliers.size()) + " RANSAC inliers, need " +
                                                  std::to_string(config.min_inliers));
  }

  // Cheirality: the hypothesis with the most points in front of both cameras wins.
  const double max_err2 = 4.0 * thr * thr;
  std::vector<Evaluation> evals;
  for (const Candidate& c : cands) evals.push_back(evaluate(c, x_ref, x_cur, inliers, max_err2));
  const std::vector<std::size_t> order = rankByGoodPoints(evals);
  if (order.empty() || evals[order[0]].n_good == 0) {
    return refuse(InitReason::kTooFewInliers, "no point lies in front of both cameras");
  }
  diag.good_points = evals[order[0]].n_good;
  diag.second_good_points = order.size() > 1 ? evals[order[1]].n_good : 0;
  std::size_t pick = order[0];
  if (order.size() > 1 && evals[order[1]].n_good > 0.75 * evals[order[0]].n_good) {
    const std::size_t a = order[0], b = order[1];
    int na = 0, nb = 0;
    const std::optional<std::size_t> winner = resolveTwoMotions(a, b, cands, use_h, pm, fit, f2, config, diag, na, nb);
    if (!winner) {
      return refuse(InitReason::kAmbiguous, std::to_string(evals[a].n_good) + " vs " + std::to_string(evals[b].n_good) +
                                                " points in front, " + std::to_string(na) + " vs " +
                                                std::to_string(nb) + " off-plane matches explained");
    }
    pick = *winner;
  }
  const Evaluation& ev = evals[pick];
  out.median_parallax_deg = ev.median_parallax_deg;
  diag.median_parallax_deg = ev.median_parallax_deg;
  diag.good_points = ev.n_good;
  if (ev.median_parallax_deg < config.min_median_parallax_deg) {
    return refuse(InitReason::kLowParallax, "median parallax " + std::to_string(ev.median_parallax_deg) +
                                                " deg, need " + std::to_string(config.min_median_parallax_deg));
  }
  if (ev.n_good < config.min_inliers || ev.n_good < config.min_good_ratio * out.model_inliers) {
    return refuse(InitReason::kTooFewInliers,
                  std::to_string(ev.n_good) + " good points of " + std::to_string(out.model_inliers) + " inliers");
  }
  const std::optional<double> scale = mapScale(ev.p_ref, config);
  if (!scale) return refuse(InitReason::kLowParallax, "the fitted ground plane passes through the camera");
  out.scale = *scale;
  fillResult(cands[pick], ev, matches, pm.src, out);
  diag.reason = InitReason::kNone;
  return out;
}

}  // namespace flyvo::initializer
