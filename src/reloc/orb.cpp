#include "flyvo/reloc/orb.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <numbers>
#include <string>

#include <opencv2/core.hpp>
#include <opencv2/features2d.hpp>
#include <opencv2/imgproc.hpp>

namespace flyvo::reloc {
namespace {

// ORB's patch is 31 px; OpenCV drops keypoints closer than edgeThreshold to the border, and
// the orientation below needs the full circle of radius kHalfPatch inside the image.
constexpr int kPatchSize = 31;
constexpr int kHalfPatch = kPatchSize / 2;
constexpr int kEdgeThreshold = kPatchSize;

// Orientation by intensity centroid over the disc of radius kHalfPatch (Rublee et al.), for
// corners that come from the tracker without one. Callers guarantee the disc is inside.
float intensityCentroidAngleDeg(ImageView8 image, int cx, int cy) {
  long m01 = 0;
  long m10 = 0;
  for (int dy = -kHalfPatch; dy <= kHalfPatch; ++dy) {
    const int half_width = static_cast<int>(std::sqrt(static_cast<double>(kHalfPatch * kHalfPatch - dy * dy)));
    const std::uint8_t* row = image.row(cy + dy);
    for (int dx = -half_width; dx <= half_width; ++dx) {
      const long v = row[cx + dx];
      m10 += dx * v;
      m01 += dy * v;
    }
  }
  float a = static_cast<float>(std::atan2(static_cast<double>(m01), static_cast<double>(m10)) *
                               (180.0 / std::numbers::pi));
  if (a < 0.0f) a += 360.0f;
  return a;
}

}  // namespace

Status OrbExtractorConfig::validate() const {
  if (max_features < 1 || max_features > 100000)
    return {Errc::kInvalid, "orb.max_features = " + std::to_string(max_features) + ": must be 1..100000"};
  if (levels < 1 || levels > 16)
    return {Errc::kInvalid, "orb.levels = " + std::to_string(levels) + ": must be 1..16"};
  if (!(scale_factor > 1.0f) || scale_factor > 2.0f)
    return {Errc::kInvalid, "orb.scale_factor = " + std::to_string(scale_factor) + ": must be in (1, 2]"};
  if (fast_threshold < 1 || fast_threshold > 255)
    return {Errc::kInvalid, "orb.fast_threshold = " + std::to_string(fast_threshold) + ": must be 1..255"};
  if (extra_min_level < 0 || extra_min_level >= levels)
    return {Errc::kInvalid, "orb.extra_min_level = " + std::to_string(extra_min_level) + ": must be 0..levels - 1"};
  if (!(min_distance_px >= 0.0f))
    return {Errc::kInvalid, "orb.min_distance_px must be >= 0"};
  if (width <= 2 * kEdgeThreshold || height <= 2 * kEdgeThreshold)
    return {Errc::kInvalid, "orb image size " + std::to_string(width) + "x" + std::to_string(height) +
                                ": must exceed " + std::to_string(2 * kEdgeThreshold) + " px each way"};
  return Status::ok();
}

struct OrbExtractor::Impl {
  cv::Ptr<cv::ORB> orb;
  // With extra_min_level > 0: ORB over the pyramid from that level up, run on that level's
  // image, built the way cv::ORB builds its own levels so that the keypoints land on the
  // same pixels of the pyramid orb->compute() describes them in.
  cv::Ptr<cv::ORB> detector;
  cv::Mat detect_level;
  cv::Mat scratch_level;
  float detect_scale = 1.0f;  // level-0 pixels per detect_level pixel
  std::vector<cv::KeyPoint> detected;
  std::vector<cv::KeyPoint> keypoints;
  cv::Mat descriptors;
};

OrbExtractor::OrbExtractor(const OrbExtractorConfig& config) : config_(config), impl_(std::make_unique<Impl>()) {}
OrbExtractor::~OrbExtractor() = default;

Result<std::unique_ptr<OrbExtractor>> OrbExtractor::create(const OrbExtractorConfig& config) {
  if (Status s = config.validate(); !s) return s;
  std::unique_ptr<OrbExtractor> e(new OrbExtractor(config));
  e->impl_->orb = cv::ORB::create(config.max_features, config.scale_factor, config.levels, kEdgeThreshold,
                                  0, 2, cv::ORB::HARRIS_SCORE, kPatchSize, config.fast_threshold);
  if (config.extra_min_level > 0) {
    e->impl_->detector = cv::ORB::create(config.max_features, config.scale_factor,
                                         config.levels - config.extra_min_level, kEdgeThreshold, 0, 2,
                                         cv::ORB::HARRIS_SCORE, kPatchSize, config.fast_threshold);
    e->impl_->detect_scale = static_cast<float>(
        std::pow(static_cast<double>(config.scale_factor), static_cast<double>(config.extra_min_level)));
  }
  e->impl_->detected.reserve(static_cast<std::size_t>(config.max_features) * 2);
  e->impl_->keypoints.reserve(static_cast<std::size_t>(config.max_features) * 2);
  return e;
}

Status OrbExtractor::extract(ImageView8 image, std::span<const Corner> given, OrbFeatures* out) {
  if (out == nullptr) return {Errc::kInvalid, "OrbExtractor::extract: out is null"};
  if (image.empty()) return {Errc::kInvalid, "OrbExtractor::extract: empty image"};
  if (image.width != config_.width || image.height != config_.height)
    return {Errc::kInvalid, "OrbExtractor::extract: image is " + std::to_string(image.width) + "x" +
                                std::to_string(image.height) + ", configured for " +
                                std::to_string(config_.width) + "x" + std::to_string(config_.height)};
  const int cap = config_.max_features;
  if (static_cast<int>(out->features.capacity()) < cap || static_cast<int>(out->descriptors.capacity()) < cap)
    return {Errc::kFull, "OrbExtractor::extract: output capacity below max_features = " + std::to_string(cap)};

  // cv::Mat over the caller's pixels: no copy (ORB only reads it).
  const cv::Mat mat(image.height, image.width, CV_8UC1, const_cast<std::uint8_t*>(image.data),
                    static_cast<std::size_t>(image.stride));
  Impl& im = *impl_;
  im.keypoints.clear();
  const int border = kEdgeThreshold + 1;
  for (std::size_t i = 0; i < given.size() && static_cast<int>(im.keypoints.size()) < cap; ++i) {
    const int x = static_cast<int>(std::lround(given[i].x));
    const int y = static_cast<int>(std::lround(given[i].y));
    if (x < border || y < border || x >= image.width - border || y >= image.height - border) continue;
    cv::KeyPoint kp(given[i].x, given[i].y, static_cast<float>(kPatchSize),
                    intensityCentroidAngleDeg(image, x, y), 0.0f, 0, static_cast<int>(i));
    im.keypoints.push_back(kp);
  }
  const std::size_t n_given = im.keypoints.size();
  if (static_cast<int>(n_given) < cap) {
    im.detected.clear();
    if (im.detector) {
      // cv::ORB's chain: each level resampled from the one below, sizes rounded from level 0.
      cv::Mat prev = mat;
      for (int l = 1; l <= config_.extra_min_level; ++l) {
        const float inv =
            1.0f / static_cast<float>(std::pow(static_cast<double>(config_.scale_factor), static_cast<double>(l)));
        const cv::Size size(cvRound(static_cast<float>(image.width) * inv),
                            cvRound(static_cast<float>(image.height) * inv));
        // Two buffers in turn, the last level landing in detect_level.
        cv::Mat& next = (config_.extra_min_level - l) % 2 != 0 ? im.scratch_level : im.detect_level;
        cv::resize(prev, next, size, 0, 0, cv::INTER_LINEAR_EXACT);
        prev = next;
      }
      im.detector->detect(im.detect_level, im.detected);
      for (cv::KeyPoint& kp : im.detected) {
        kp.pt *= im.detect_scale;
        kp.size *= im.detect_scale;
        kp.octave += config_.extra_min_level;
      }
    } else {
      im.orb->detect(mat, im.detected);
    }
    // Strongest first; ties by position so the order never depends on the sort's whims.
    std::sort(im.detected.begin(), im.detected.end(), [](const cv::KeyPoint& a, const cv::KeyPoint& b) {
      if (a.response != b.response) return a.response > b.response;
      if (a.pt.y != b.pt.y) return a.pt.y < b.pt.y;
      return a.pt.x < b.pt.x;
    });
    const float r2 = config_.min_distance_px * config_.min_distance_px;
    for (const cv::KeyPoint& kp : im.detected) {
      if (static_cast<int>(im.keypoints.size()) >= cap) break;
      bool duplicate = false;
      for (std::size_t g = 0; g < n_given && !duplicate; ++g) {
        const float dx = kp.pt.x - im.keypoints[g].pt.x;
        const float dy = kp.pt.y - im.keypoints[g].pt.y;
        duplicate = dx * dx + dy * dy < r2;
      }
      if (duplicate) continue;
      cv::KeyPoint extra = kp;
      extra.class_id = -1;
      im.keypoints.push_back(extra);
    }
  }
  im.orb->compute(mat, im.keypoints, im.descriptors);

  out->features.clear();
  out->descriptors.clear();
  if (im.keypoints.empty()) return Status::ok();
  if (im.descriptors.rows != static_cast<int>(im.keypoints.size()) || im.descriptors.cols != 32 ||
      im.descriptors.type() != CV_8UC1)
    return {Errc::kInvalid, "OrbExtractor::extract: cv::ORB returned an unexpected descriptor matrix"};
  for (std::size_t i = 0; i < im.keypoints.size() && static_cast<int>(i) < cap; ++i) {
    const cv::KeyPoint& kp = im.keypoints[i];
    OrbFeature f;
    f.x = kp.pt.x;
    f.y = kp.pt.y;
    f.angle_deg = kp.angle;
    f.response = kp.response;
    f.level = static_cast<std::int16_t>(kp.octave);
    f.given_index = kp.class_id;
    out->features.push_back(f);
    OrbDescriptor d;
    std::memcpy(d.data(), im.descriptors.ptr<std::uint8_t>(static_cast<int>(i)), sizeof(OrbDescriptor));
    out->descriptors.push_back(d);
  }
  return Status::ok();
}

}  // namespace flyvo::reloc
