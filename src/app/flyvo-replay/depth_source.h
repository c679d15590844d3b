#pragma once
// flyvo-replay's --depth-source groundtruth.

#include <cmath>
#include <cstdint>
#include <filesystem>
#include <string>
#include <utility>
#include <vector>

#include <opencv2/core.hpp>

#include "flyvo/camera/camera_model.h"
#include "flyvo/core/status.h"
#include "flyvo/frontend/tracker.h"

namespace flyvo::app {

// Ground-truth z-depth from the synthetic renderer's mav0/depth0 (16-bit PNG, mm, 0 = none).
// The map of a frame is decoded on first use (initialisation and keyframes only); the time
// spent decoding is kept so it can be taken out of the tracking time.
class GroundTruthDepthSource final : public frontend::DepthSource {
 public:
  Status open(const std::string& dataset_root, const CameraModel& cam);

  bool depthAt(std::int64_t t_ns, const Eigen::Vector2f& px, double* depth_m) const override {
    if (t_ns != loaded_t_ns_ && !load(t_ns)) return false;
    const int u = static_cast<int>(std::lround(px.x()));
    const int v = static_cast<int>(std::lround(px.y()));
    if (u < 0 || v < 0 || u >= depth_.cols || v >= depth_.rows) return false;
    const std::uint16_t mm = depth_.at<std::uint16_t>(v, u);
    if (mm == 0) return false;
    *depth_m = 1e-3 * mm;
    return true;
  }

  std::int64_t takeLoadNs() const { return std::exchange(load_ns_, 0); }
  const std::string& lastError() const { return error_; }

 private:
  bool load(std::int64_t t_ns) const;

  CameraModel cam_;
  std::filesystem::path dir_;
  std::vector<std::pair<std::int64_t, std::string>> entries_;
  mutable std::int64_t loaded_t_ns_ = -1;
  mutable cv::Mat depth_;
  mutable std::int64_t load_ns_ = 0;
  mutable std::string error_;
};

}  // namespace flyvo::app
