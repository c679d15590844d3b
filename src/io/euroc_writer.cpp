#include "flyvo/io/euroc_writer.h"

#include <charconv>
#include <cmath>
#include <filesystem>
#include <sstream>
#include <vector>

#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>

#include "flyvo/io/text_parse.h"

namespace flyvo::io {

namespace fs = std::filesystem;

namespace {

std::string num(double value) {
  char buffer[32];
  const auto [ptr, ec] = std::to_chars(buffer, buffer + sizeof(buffer), value);
  return ec == std::errc() ? std::string(buffer, ptr) : std::string("nan");
}

// The subset of CameraModel::validate() the writer needs, kept here so flyvo_io does not
// depend on the camera library.
Status checkCamera(const CameraModel& c) {
  if (c.width <= 0 || c.height <= 0) {
    return Status(Errc::kInvalid, "camera: resolution " + std::to_string(c.width) + "x" + std::to_string(c.height) +
                                      " must be positive");
  }
  const bool finite = std::isfinite(c.fx) && std::isfinite(c.fy) && std::isfinite(c.cx) && std::isfinite(c.cy) &&
                      std::isfinite(c.d[0]) && std::isfinite(c.d[1]) && std::isfinite(c.d[2]) && std::isfinite(c.d[3]);
  if (!finite) return Status(Errc::kInvalid, "camera: intrinsics or distortion are not finite");
  if (!(c.fx > 0.0) || !(c.fy > 0.0)) {
    return Status(Errc::kInvalid, "camera: focal lengths fx=" + num(c.fx) + " fy=" + num(c.fy) + " must be > 0");
  }
  return Status::ok();
}

Status writeTextFile(const fs::path& path, const std::string& text) {
  std::ofstream out(path, std::ios::binary | std::ios::trunc);
  if (!out) return Status(Errc::kIo, path.string() + ": cannot open for writing");
  out << text;
  out.flush();
  if (!out) return Status(Errc::kIo, path.string() + ": write failed");
  return Status::ok();
}

std::string matrixYaml(const SE3& T) {
  const Eigen::Matrix4d M = T.matrix();
  std::ostringstream s;
  s << "  cols: 4\n  rows: 4\n  data: [";
  for (int r = 0; r < 4; ++r) {
    if (r > 0) s << "         ";
    for (int c = 0; c < 4; ++c) {
      s << num(M(r, c));
      if (c < 3) s << ", ";
    }
    s << (r < 3 ? ",\n" : "]\n");
  }
  return s.str();
}

std::string cameraSensorYaml(const EurocWriterOptions& o) {
  const CameraModel& c = o.camera;
  std::ostringstream s;
  s << "%YAML:1.0\n"
    << "# General sensor definitions.\n"
    << "sensor_type: camera\n"
    << "comment: " << o.comment << "\n\n"
    << "# Sensor extrinsics wrt. the body-frame.\n"
    << "T_BS:\n"
    << matrixYaml(o.T_imu_cam) << "\n"
    << "# Camera specific definitions.\n"
    << "rate_hz: " << num(o.rate_hz) << "\n"
    << "resolution: [" << c.width << ", " << c.height << "]\n"
    << "camera_model: pinhole\n"
    << "intrinsics: [" << num(c.fx) << ", " << num(c.fy) << ", " << num(c.cx) << ", " << num(c.cy)
    << "] #fu, fv, cu, cv\n"
    << "distortion_model: " << distortionModelName(c.distortion) << "\n";  // flyvo's names are EuRoC's
  // Kalibr's fov model has one coefficient (omega); the others have four.
  if (c.distortion == DistortionModel::kFov) {
    s << "distortion_coefficients: [" << num(c.d[0]) << "]\n";
  } else {
    s << "distortion_coefficients: [" << num(c.d[0]) << ", " << num(c.d[1]) << ", " << num(c.d[2]) << ", "
      << num(c.d[3]) << "]\n";
  }
  return s.str();
}

std::string groundTruthSensorYaml() {
  std::ostringstream s;
  s << "%YAML:1.0\n"
    << "# General sensor definitions.\n"
    << "sensor_type: visual-inertial\n"
    << "comment: flyvo ground truth (body pose in the world frame)\n\n"
    << "# Sensor extrinsics wrt. the body-frame.\n"
    << "T_BS:\n"
    << matrixYaml(SE3());
  return s.str();
}

}  // namespace

EurocWriter::~EurocWriter() { (void)close(); }

Status EurocWriter::open(const EurocWriterOptions& options) {
  if (open_) return Status(Errc::kInvalid, options.root + ": writer already open on " + options_.root);
  if (options.root.empty()) return Status(Errc::kInvalid, "EurocWriterOptions.root: empty path");
  if (Status s = checkCamera(options.camera); !s) return Status(s.code(), options.root + ": " + s.message());
  if (!(options.rate_hz > 0.0) || !std::isfinite(options.rate_hz)) {
    return Status(Errc::kInvalid, "EurocWriterOptions.rate_hz: must be > 0, got " + num(options.rate_hz));
  }
  if (options.png_compression < 0 || options.png_compression > 9) {
    return Status(Errc::kInvalid,
                  "EurocWriterOptions.png_compression: must be 0..9, got " + std::to_string(options.png_compression));
  }
  if (options.comment.find_first_of("\r\n") != std::string::npos) {
    return Status(Errc::kInvalid, "EurocWriterOptions.comment: must be a single line");
  }
  const fs::path cam = fs::path(options.root) / "mav0" / "cam0";
  std::error_code ec;
  fs::create_directories(cam / "data", ec);
  if (ec) return Status(Errc::kIo, (cam / "data").string() + ": cannot create folder: " + ec.message());

  if (Status s = writeTextFile(cam / "sensor.yaml", cameraSensorYaml(options)); !s) return s;
  if (Status s = writeTextFile(cam.parent_path() / "body.yaml", "%YAML:1.0\ncomment: " + options.comment + "\n"); !s) {
    return s;
  }
  const fs::path csv = cam / "data.csv";
  frames_csv_.open(csv, std::ios::binary | std::ios::trunc);
  if (!frames_csv_) return Status(Errc::kIo, csv.string() + ": cannot open for writing");
  frames_csv_ << "#timestamp [ns],filename\n";

  options_ = options;
  cam_dir_ = cam.string();
  gt_dir_ = (cam.parent_path() / "state_groundtruth_estimate0").string();
  frame_count_ = 0;
  gt_count_ = 0;
  open_ = true;
  return Status::ok();
}

Status encodePng(ImageView8 image, int compression, std::vector<std::uint8_t>* png) {
  if (image.empty() || image.stride < image.width) return Status(Errc::kInvalid, "encodePng: empty image");
  try {
    // The view is only read; OpenCV's header wants a non-const pointer.
    const cv::Mat mat(image.height, image.width, CV_8UC1, const_cast<std::uint8_t*>(image.data),
                      static_cast<std::size_t>(image.stride));
    // Huffman-only deflate: on camera and rendered terrain images it is both faster (8 vs
    // 11 ms per 752x480 frame at level 1) and smaller (15%) than the default LZ77 strategy,
    // since grain-level texture leaves LZ77 few repeats to find.
    std::vector<int> params = {cv::IMWRITE_PNG_STRATEGY, cv::IMWRITE_PNG_STRATEGY_HUFFMAN_ONLY};
    // Level 1 is the speed setting. Given no level, OpenCV uses zlib level 1 with libpng's
    // Sub filter on every row instead of trying all five filters per row, which was half the
    // encoding cost (37 of 71 M instructions per terrain frame) for files ~8% smaller.
    if (compression != 1) params.insert(params.begin(), {cv::IMWRITE_PNG_COMPRESSION, compression});
    if (!cv::imencode(".png", mat, *png, params)) return Status(Errc::kIo, "PNG encoding failed");
  } catch (const cv::Exception& e) {
    return Status(Errc::kIo, std::string("PNG encoding failed: ") + e.what());
  }
  return Status::ok();
}

Status EurocWriter::addFrame(std::int64_t t_ns, ImageView8 image) {
  if (!open_) return Status(Errc::kInvalid, "EurocWriter::addFrame: writer is not open");
  if (image.empty() || image.width != options_.camera.width || image.height != options_.camera.height ||
      image.stride < image.width) {
    return Status(Errc::kInvalid, cam_dir_ + ": frame at " + std::to_string(t_ns) + " ns is " +
                                      std::to_string(image.width) + "x" + std::to_string(image.height) +
                                      ", the camera is " + std::to_string(options_.camera.width) + "x" +
                                      std::to_string(options_.camera.height));
  }
  if (Status s = encodePng(image, options_.png_compression, &png_); !s) {
    return Status(s.code(), cam_dir_ + ": frame at " + std::to_string(t_ns) + " ns: " + s.message());
  }
  return addEncodedFrame(t_ns, png_);
}

Status EurocWriter::addEncodedFrame(std::int64_t t_ns, std::span<const std::uint8_t> png) {
  if (!open_) return Status(Errc::kInvalid, "EurocWriter::addFrame: writer is not open");
  if (frame_count_ > 0 && t_ns <= last_frame_t_ns_) {
    return Status(Errc::kInvalid, cam_dir_ + ": frame timestamp " + std::to_string(t_ns) +
                                      " ns is not after the previous one (" + std::to_string(last_frame_t_ns_) +
                                      " ns)");
  }
  if (t_ns < 0) return Status(Errc::kInvalid, cam_dir_ + ": frame timestamp " + std::to_string(t_ns) + " ns < 0");
  const std::string name = std::to_string(t_ns) + ".png";
  const fs::path png_path = fs::path(cam_dir_) / "data" / name;
  std::ofstream out(png_path, std::ios::binary | std::ios::trunc);
  if (!out) return Status(Errc::kIo, png_path.string() + ": cannot open for writing");
  out.write(reinterpret_cast<const char*>(png.data()), static_cast<std::streamsize>(png.size()));
  out.flush();
  if (!out) return Status(Errc::kIo, png_path.string() + ": write failed");

  frames_csv_ << t_ns << ',' << name << '\n';
  if (!frames_csv_) return Status(Errc::kIo, cam_dir_ + "/data.csv: write failed");
  last_frame_t_ns_ = t_ns;
  ++frame_count_;
  return Status::ok();
}

Status EurocWriter::addGroundTruth(std::int64_t t_ns, const SE3& T_w_b, const Eigen::Vector3d& v_w) {
  if (!open_) return Status(Errc::kInvalid, "EurocWriter::addGroundTruth: writer is not open");
  const std::string csv = gt_dir_ + "/data.csv";
  if (gt_count_ == 0) {
    std::error_code ec;
    fs::create_directories(gt_dir_, ec);
    if (ec) return Status(Errc::kIo, gt_dir_ + ": cannot create folder: " + ec.message());
    if (Status s = writeTextFile(fs::path(gt_dir_) / "sensor.yaml", groundTruthSensorYaml()); !s) return s;
    gt_csv_.open(csv, std::ios::binary | std::ios::trunc);
    if (!gt_csv_) return Status(Errc::kIo, csv + ": cannot open for writing");
    gt_csv_ << "#timestamp, p_RS_R_x [m], p_RS_R_y [m], p_RS_R_z [m], q_RS_w [], q_RS_x [], q_RS_y [], "
               "q_RS_z [], v_RS_R_x [m s^-1], v_RS_R_y [m s^-1], v_RS_R_z [m s^-1], b_w_RS_S_x [rad s^-1], "
               "b_w_RS_S_y [rad s^-1], b_w_RS_S_z [rad s^-1], b_a_RS_S_x [m s^-2], b_a_RS_S_y [m s^-2], "
               "b_a_RS_S_z [m s^-2]\n";
  } else if (t_ns <= last_gt_t_ns_) {
    return Status(Errc::kInvalid, csv + ": ground-truth timestamp " + std::to_string(t_ns) +
                                      " ns is not after the previous one (" + std::to_string(last_gt_t_ns_) + " ns)");
  }
  const Eigen::Vector3d& p = T_w_b.translation();
  const Eigen::Quaterniond& q = T_w_b.unitQuaternion();
  std::string line = std::to_string(t_ns);
  for (double v : {p.x(), p.y(), p.z(), q.w(), q.x(), q.y(), q.z(), v_w.x(), v_w.y(), v_w.z()}) {
    line += ',';
    line += num(v);
  }
  line += ",0,0,0,0,0,0\n";
  gt_csv_ << line;
  if (!gt_csv_) return Status(Errc::kIo, csv + ": write failed");
  last_gt_t_ns_ = t_ns;
  ++gt_count_;
  return Status::ok();
}

Status EurocWriter::addCameraGroundTruth(std::int64_t t_ns, const SE3& T_w_c, const Eigen::Vector3d& v_w) {
  return addGroundTruth(t_ns, T_w_c * options_.T_imu_cam.inverse(), v_w);
}

Status EurocWriter::close() {
  if (!open_) return Status::ok();
  open_ = false;
  Status result;
  frames_csv_.flush();
  if (!frames_csv_) result = Status(Errc::kIo, cam_dir_ + "/data.csv: write failed on close");
  frames_csv_.close();
  if (gt_csv_.is_open()) {
    gt_csv_.flush();
    if (!gt_csv_ && result) result = Status(Errc::kIo, gt_dir_ + "/data.csv: write failed on close");
    gt_csv_.close();
  }
  return result;
}

}  // namespace flyvo::io
