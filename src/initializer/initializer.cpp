#include "flyvo/initializer/initializer.h"

#include <algorithm>
#include <array>
#include <string>

#include <opencv2/features2d.hpp>
#include <opencv2/video/tracking.hpp>

#include "flyvo/initializer/initializer_params.h"
#include "median.h"

namespace flyvo::initializer {

namespace {

cv::Mat wrap(const ImageView8& v) {
  // cv::Mat wants a mutable pointer; the wrapped image is only read.
  return cv::Mat(v.height, v.width, CV_8UC1, const_cast<std::uint8_t*>(v.data), static_cast<std::size_t>(v.stride));
}

// Names in the order of the enumerators; `Last` is the last enumerator, so a new one that is
// not named fails to compile.
template <auto Last, std::size_t N>
const char* nameOf(decltype(Last) value, const std::array<const char*, N>& names) {
  static_assert(static_cast<std::size_t>(Last) + 1 == N);
  const auto i = static_cast<std::size_t>(value);
  return i < N ? names[i] : "unknown";
}

}  // namespace

const char* twoViewModelName(TwoViewModel model) {
  static constexpr std::array<const char*, 3> kNames = {"none", "homography", "essential"};
  return nameOf<TwoViewModel::kEssential>(model, kNames);
}

const char* initStateName(InitState state) {
  static constexpr std::array<const char*, 3> kNames = {"no reference", "tracking", "initialised"};
  return nameOf<InitState::kInitialised>(state, kNames);
}

const char* initReasonName(InitReason reason) {
  static constexpr std::array<const char*, 9> kNames = {
      "none",         "too few corners",  "too few tracks", "small disparity", "model fit failed", "too few inliers",
      "low parallax", "ambiguous motion", "bad image"};
  return nameOf<InitReason::kBadImage>(reason, kNames);
}

Status InitializerConfig::validate() const { return config::check(*this, "InitializerConfig."); }

Result<Initializer> Initializer::create(const InitializerConfig& config, const CameraModel& camera) {
  if (Status s = config.validate(); !s) return s;
  if (Status s = camera.validate(); !s) return Status(s.code(), "initializer camera: " + s.message());
  return Initializer(config, camera);
}

struct Initializer::KltTracks {
  cv::Mat ref_image;
  std::vector<cv::Point2f> ref_px;
  std::vector<Eigen::Vector3d> ref_f;
  std::vector<cv::Point2f> cur_px;  // last tracked positions, the next KLT initial guess
};

Initializer::Initializer(const InitializerConfig& config, const CameraModel& camera)
    : config_(config), camera_(camera), klt_(std::make_unique<KltTracks>()) {}

Initializer::~Initializer() = default;
Initializer::Initializer(Initializer&&) noexcept = default;
Initializer& Initializer::operator=(Initializer&&) noexcept = default;

void Initializer::reset() {
  state_ = InitState::kNoReference;
  result_ = TwoViewResult{};
  klt_->ref_px.clear();
  klt_->ref_f.clear();
  klt_->cur_px.clear();
}

InitStep Initializer::setReference(const ImageView8& view, std::int64_t t_ns) {
  const cv::Mat image = wrap(view);
  InitStep step;
  std::vector<cv::KeyPoint> kps;
  cv::FAST(image, kps, config_.fast_threshold, true);
  const int cols = (image.cols + config_.cell_px - 1) / config_.cell_px;
  const int rows = (image.rows + config_.cell_px - 1) / config_.cell_px;
  std::vector<int> best(static_cast<std::size_t>(cols * rows), -1);
  const float lo = static_cast<float>(config_.border_px);
  const float hi_x = static_cast<float>(image.cols - 1 - config_.border_px);
  const float hi_y = static_cast<float>(image.rows - 1 - config_.border_px);
  for (std::size_t i = 0; i < kps.size(); ++i) {
    const cv::Point2f& p = kps[i].pt;
    if (p.x < lo || p.y < lo || p.x > hi_x || p.y > hi_y) continue;
    const int cell = static_cast<int>(p.y) / config_.cell_px * cols + static_cast<int>(p.x) / config_.cell_px;
    int& b = best[static_cast<std::size_t>(cell)];
    if (b < 0 || kps[i].response > kps[static_cast<std::size_t>(b)].response) b = static_cast<int>(i);
  }
  std::vector<int> chosen;
  for (int b : best) {
    if (b >= 0) chosen.push_back(b);
  }
  // Strongest first; ties by index keep the order deterministic.
  std::sort(chosen.begin(), chosen.end(), [&](int x, int y) {
    const float rx = kps[static_cast<std::size_t>(x)].response;
    const float ry = kps[static_cast<std::size_t>(y)].response;
    return rx != ry ? rx > ry : x < y;
  });
  if (static_cast<int>(chosen.size()) > config_.max_corners)
    chosen.resize(static_cast<std::size_t>(config_.max_corners));

  klt_->ref_px.clear();
  klt_->ref_f.clear();
  for (int i : chosen) {
    const cv::Point2f& p = kps[static_cast<std::size_t>(i)].pt;
    Eigen::Vector3d f;
    if (!camera_.unproject(Eigen::Vector2d(p.x, p.y), &f) || f.z() <= 0.0) continue;
    klt_->ref_px.push_back(p);
    klt_->ref_f.push_back(f.normalized());
  }
  step.n_tracks = static_cast<int>(klt_->ref_px.size());
  if (step.n_tracks < config_.min_tracks) {
    state_ = InitState::kNoReference;
    step.state = state_;
    step.reason = InitReason::kTooFewCorners;
    return step;
  }
  image.copyTo(klt_->ref_image);  // the camera buffer is requeued after this call
  ref_t_ns_ = t_ns;
  klt_->cur_px = klt_->ref_px;
  state_ = InitState::kTracking;
  step.state = state_;
  return step;
}

InitStep Initializer::addFrame(const ImageView8& image, std::int64_t t_ns) {
  InitStep step;
  step.state = state_;
  if (image.empty() || image.width != camera_.width || image.height != camera_.height) {
    step.reason = InitReason::kBadImage;
    return step;
  }
  if (state_ == InitState::kInitialised) return step;
  const cv::Mat cur = wrap(image);
  if (state_ == InitState::kNoReference) return setReference(image, t_ns);

  const cv::Size win(config_.klt_window_px, config_.klt_window_px);
  const cv::TermCriteria crit(cv::TermCriteria::COUNT | cv::TermCriteria::EPS, config_.klt_iterations, 0.01);
  std::vector<uchar> status;
  std::vector<float> err;
  cv::calcOpticalFlowPyrLK(klt_->ref_image, cur, klt_->ref_px, klt_->cur_px, status, err, win, config_.klt_levels, crit,
                           cv::OPTFLOW_USE_INITIAL_FLOW);
  std::vector<uchar> status_back(status.size(), 1);
  std::vector<cv::Point2f> back;
  if (config_.klt_forward_backward_px > 0.0) {
    back = klt_->ref_px;
    cv::calcOpticalFlowPyrLK(cur, klt_->ref_image, klt_->cur_px, back, status_back, err, win, config_.klt_levels, crit,
                             cv::OPTFLOW_USE_INITIAL_FLOW);
  }
  std::vector<Correspondence> matches;
  std::vector<double> disparity;
  std::size_t w = 0;
  const double fb2 = config_.klt_forward_backward_px * config_.klt_forward_backward_px;
  for (std::size_t i = 0; i < klt_->ref_px.size(); ++i) {
    if (!status[i] || !status_back[i]) continue;
    const cv::Point2f& p = klt_->cur_px[i];
    if (!back.empty()) {
      const double dx = back[i].x - klt_->ref_px[i].x, dy = back[i].y - klt_->ref_px[i].y;
      if (dx * dx + dy * dy > fb2) continue;
    }
    if (p.x < 0.0f || p.y < 0.0f || p.x > static_cast<float>(image.width - 1) ||
        p.y > static_cast<float>(image.height - 1)) {
      continue;
    }
    Eigen::Vector3d f;
    if (!camera_.unproject(Eigen::Vector2d(p.x, p.y), &f) || f.z() <= 0.0) continue;
    Correspondence m;
    m.px_ref = Eigen::Vector2d(klt_->ref_px[i].x, klt_->ref_px[i].y);
    m.px_cur = Eigen::Vector2d(p.x, p.y);
    m.f_ref = klt_->ref_f[i];
    m.f_cur = f.normalized();
    matches.push_back(m);
    disparity.push_back((m.px_cur - m.px_ref).norm());
    klt_->ref_px[w] = klt_->ref_px[i];
    klt_->ref_f[w] = klt_->ref_f[i];
    klt_->cur_px[w] = klt_->cur_px[i];
    ++w;
  }
  klt_->ref_px.resize(w);
  klt_->ref_f.resize(w);
  klt_->cur_px.resize(w);
  step.n_tracks = static_cast<int>(w);
  if (step.n_tracks < config_.min_tracks) {
    step = setReference(image, t_ns);
    step.reason = step.reason == InitReason::kNone ? InitReason::kTooFewTracks : step.reason;
    return step;
  }
  step.median_disparity_px = detail::median(disparity);
  if (step.median_disparity_px < config_.min_median_disparity_px) {
    step.reason = InitReason::kSmallDisparity;
    return step;
  }
  Result<TwoViewResult> r = solveTwoView(matches, config_, 0.5 * (camera_.fx + camera_.fy), &step.two_view);
  if (r.isOk()) {
    result_ = std::move(r).value();
    state_ = InitState::kInitialised;
    cur_t_ns_ = t_ns;
    step.state = state_;
    return step;
  }
  step.reason = step.two_view.reason;
  if (step.median_disparity_px > config_.restart_disparity_factor * config_.min_median_disparity_px) {
    const InitStep restarted = setReference(image, t_ns);
    step.state = restarted.state;
  }
  return step;
}

}  // namespace flyvo::initializer
