#include "depth_source.h"

#include <algorithm>
#include <cstdlib>
#include <fstream>

#include <opencv2/imgcodecs.hpp>

#include "flyvo/core/clock.h"
#include "flyvo/core/file.h"
#include "flyvo/io/text_parse.h"

namespace flyvo::app {

namespace fs = std::filesystem;

Status GroundTruthDepthSource::open(const std::string& dataset_root, const CameraModel& cam) {
  cam_ = cam;
  dir_ = fs::path(dataset_root) / "mav0" / "depth0";
  const fs::path csv = dir_ / "data.csv";
  std::error_code ec;
  if (fs::exists(csv, ec)) {
    if (Status s = checkInputFile(csv.string(), "depth map list (data.csv)", io::kMaxTextFileBytes); !s) return s;
  }
  std::ifstream in(csv);
  if (!in) {
    return {Errc::kNotFound, csv.string() +
                                 ": no depth maps (--depth-source groundtruth needs a synthetic render "
                                 "made with flyvo-synth --depth)"};
  }
  std::string line;
  int line_no = 0;
  while (std::getline(in, line)) {
    ++line_no;
    if (!line.empty() && line.back() == '\r') line.pop_back();
    if (line.empty() || line[0] == '#') continue;
    const auto comma = line.find(',');
    char* end = nullptr;
    const long long t = std::strtoll(line.c_str(), &end, 10);
    if (comma == std::string::npos || end != line.c_str() + comma || comma + 1 >= line.size()) {
      return {Errc::kCorrupt, csv.string() + ":" + std::to_string(line_no) + ": expected '<timestamp ns>,<file name>'"};
    }
    entries_.emplace_back(static_cast<std::int64_t>(t), line.substr(comma + 1));
  }
  if (entries_.empty()) return {Errc::kCorrupt, csv.string() + ": lists no depth maps"};
  std::sort(entries_.begin(), entries_.end());
  return Status::ok();
}

bool GroundTruthDepthSource::load(std::int64_t t_ns) const {
  const std::int64_t t0 = nowNs();
  loaded_t_ns_ = t_ns;
  depth_.release();
  auto it = std::lower_bound(entries_.begin(), entries_.end(), std::make_pair(t_ns, std::string()));
  bool ok = false;
  if (it == entries_.end() || it->first != t_ns) {
    error_ = (dir_ / "data.csv").string() + ": no depth map at t = " + std::to_string(t_ns) + " ns";
  } else {
    const fs::path file = dir_ / "data" / it->second;
    try {
      depth_ = cv::imread(file.string(), cv::IMREAD_UNCHANGED);
    } catch (const cv::Exception& e) {
      depth_.release();  // OpenCV throws on some malformed files: reported below like any bad map
    }
    if (depth_.empty() || depth_.type() != CV_16UC1 || depth_.cols != cam_.width || depth_.rows != cam_.height) {
      error_ = file.string() + ": not a 16-bit depth map of the camera size";
      depth_.release();
    } else {
      ok = true;
    }
  }
  load_ns_ += nowNs() - t0;
  return ok;
}

}  // namespace flyvo::app
