#include "flyvo/camera/calibration.h"

#include <algorithm>
#include <cctype>
#include <cerrno>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <opencv2/core.hpp>
#include <sstream>
#include <stdexcept>
#include <string_view>
#include <vector>

#include "flyvo/core/file.h"

namespace flyvo {
namespace {

std::string num(double v) {
  std::ostringstream os;
  os.precision(10);
  os << v;
  return os.str();
}

// cv::Exception::msg repeats OpenCV's own source location. For a parse error the parser puts
// "<name>(<line>): <what>" into func; turn that into "line N: what", shifting N back by
// `added_lines` header lines flyvo put in front.
std::string cvError(const cv::Exception& e, int added_lines = 0) {
  const std::size_t open = e.func.find('(');
  const std::size_t close = e.func.find("): ");
  if (open != std::string::npos && close != std::string::npos && close > open + 1) {
    char* end = nullptr;
    const long line = std::strtol(e.func.c_str() + open + 1, &end, 10);
    if (end == e.func.c_str() + close) {
      return "line " + std::to_string(line - added_lines) + ": " + e.func.substr(close + 3);
    }
  }
  if (e.func.empty()) return e.err;
  return e.err + " (" + e.func + ")";
}

// Calibration files are a few hundred bytes; the budget only keeps a wrong path from being
// read into memory whole.
constexpr std::uintmax_t kMaxCalibrationBytes = std::uintmax_t{1} << 20;

Status checkReadableFile(const std::string& path) {
  if (Status s = checkInputFile(path, "calibration file", kMaxCalibrationBytes); !s) return s;
  std::error_code ec;
  if (std::filesystem::file_size(path, ec) == 0 && !ec) {
    return {Errc::kCorrupt, path + ": file is empty"};
  }
  return Status::ok();
}

// ---- YAML (cv::FileStorage) helpers -------------------------------------------------------

// cv::FileStorage reports parse errors by throwing cv::Exception; every call into it goes
// through here so nothing escapes the library. It also takes any file that does not begin
// with a `%YAML` directive for XML, while Kalibr and hand-written files usually have none: such
// text gets `%YAML:1.0` put in front and is parsed from memory.
// Debian 12's OpenCV YAML parser never returns on a document marker with content after it
// ("--- -a" followed by more lines; found by tests/fuzz/fuzz_calibration). A calibration file
// is one plain document, so such a line is refused before the parser sees it.
Status refuseInlineDocumentMarker(const std::string& yaml, const std::string& path) {
  std::size_t line = 1;
  for (std::size_t at = 0; at < yaml.size(); ++line) {
    const std::size_t end = std::min(yaml.find('\n', at), yaml.size());
    const std::string_view text(yaml.data() + at, end - at);
    if (text.substr(0, 3) == "---") {
      const std::size_t rest = text.find_first_not_of(" \t\r", 3);
      if (rest != std::string_view::npos && text[rest] != '#') {
        return {Errc::kCorrupt, path + ":" + std::to_string(line) +
                                    ": not valid YAML: content after the document marker '---' is not supported"};
      }
    }
    at = end + 1;
  }
  return Status::ok();
}

Status openYaml(const std::string& path, cv::FileStorage* fs) {
  if (Status s = checkReadableFile(path); !s) return s;
  std::ifstream in(path, std::ios::binary);
  if (!in) return {Errc::kIo, path + ": cannot open for reading"};
  std::ostringstream text;
  text << in.rdbuf();
  if (in.bad()) return {Errc::kIo, path + ": read error"};
  std::string yaml = text.str();
  if (Status s = refuseInlineDocumentMarker(yaml, path); !s) return s;
  const bool has_directive = yaml.compare(0, 5, "%YAML") == 0;
  if (!has_directive) yaml.insert(0, "%YAML:1.0\n");
  try {
    if (!fs->open(yaml, cv::FileStorage::READ | cv::FileStorage::MEMORY | cv::FileStorage::FORMAT_YAML)) {
      return {Errc::kCorrupt, path + ": not valid YAML"};
    }
  } catch (const cv::Exception& e) {
    return {Errc::kCorrupt, path + ": not valid YAML: " + cvError(e, has_directive ? 0 : 1)};
  } catch (const std::exception& e) {
    // OpenCV's parser also lets standard exceptions out: std::length_error for an empty key in
    // a nested map (found by tests/fuzz/fuzz_calibration).
    return {Errc::kCorrupt, path + ": not valid YAML (" + e.what() + ")"};
  }
  if (!fs->root().isMap()) return {Errc::kCorrupt, path + ": top level is not a YAML mapping"};
  return Status::ok();
}

std::string where(const std::string& path, std::string_view key) { return path + ": key '" + std::string(key) + "'"; }

Status readNumber(const cv::FileNode& node, const std::string& path, std::string_view key, double* out) {
  if (node.isNone()) return {Errc::kNotFound, where(path, key) + " is missing"};
  if (!node.isInt() && !node.isReal()) return {Errc::kCorrupt, where(path, key) + " is not a number"};
  *out = node.real();
  if (!std::isfinite(*out)) return {Errc::kInvalid, where(path, key) + " is not finite"};
  return Status::ok();
}

Status readInt(const cv::FileNode& node, const std::string& path, std::string_view key, int* out) {
  if (node.isNone()) return {Errc::kNotFound, where(path, key) + " is missing"};
  if (!node.isInt()) return {Errc::kCorrupt, where(path, key) + " is not an integer"};
  *out = static_cast<int>(node);
  return Status::ok();
}

Status readString(const cv::FileNode& node, const std::string& path, std::string_view key, std::string* out) {
  if (node.isNone()) return {Errc::kNotFound, where(path, key) + " is missing"};
  if (!node.isString()) return {Errc::kCorrupt, where(path, key) + " is not a string"};
  *out = node.string();
  return Status::ok();
}

// A flat sequence of numbers. expected < 0 accepts any length.
Status readNumbers(const cv::FileNode& node, const std::string& path, std::string_view key, int expected,
                   std::vector<double>* out) {
  if (node.isNone()) return {Errc::kNotFound, where(path, key) + " is missing"};
  if (!node.isSeq()) return {Errc::kCorrupt, where(path, key) + " is not a list"};
  out->clear();
  int i = 0;
  for (auto it = node.begin(); it != node.end(); ++it, ++i) {
    const cv::FileNode item = *it;
    if (!item.isInt() && !item.isReal()) {
      return {Errc::kCorrupt, where(path, key) + ": element " + std::to_string(i) + " is not a number"};
    }
    const double v = item.real();
    if (!std::isfinite(v)) {
      return {Errc::kInvalid, where(path, key) + ": element " + std::to_string(i) + " is not finite"};
    }
    out->push_back(v);
  }
  if (expected >= 0 && static_cast<int>(out->size()) != expected) {
    return {Errc::kInvalid, where(path, key) + " has " + std::to_string(out->size()) + " numbers, expected " +
                                std::to_string(expected)};
  }
  return Status::ok();
}

// {rows: 4, cols: 4, data: [16 row-major]}: a rigid transform with the last row 0 0 0 1.
Status readTransform(const cv::FileNode& node, const std::string& path, std::string_view key, SE3* out) {
  if (node.isNone()) return {Errc::kNotFound, where(path, key) + " is missing"};
  if (!node.isMap()) return {Errc::kCorrupt, where(path, key) + " is not a {rows, cols, data} map"};
  const std::string k(key);
  int rows = 0, cols = 0;
  if (Status s = readInt(node["rows"], path, k + ".rows", &rows); !s) return s;
  if (Status s = readInt(node["cols"], path, k + ".cols", &cols); !s) return s;
  if (rows != 4 || cols != 4) {
    return {Errc::kInvalid,
            where(path, key) + " is " + std::to_string(rows) + "x" + std::to_string(cols) + ", expected 4x4"};
  }
  std::vector<double> data;
  if (Status s = readNumbers(node["data"], path, k + ".data", 16, &data); !s) return s;
  Eigen::Matrix4d T;
  for (int r = 0; r < 4; ++r) {
    for (int c = 0; c < 4; ++c) T(r, c) = data[static_cast<std::size_t>(4 * r + c)];
  }
  const Eigen::Vector4d last(0.0, 0.0, 0.0, 1.0);
  if ((T.row(3).transpose() - last).cwiseAbs().maxCoeff() > 1e-9) {
    return {Errc::kInvalid, where(path, key) + ": last row must be 0 0 0 1"};
  }
  const Eigen::Matrix3d R = T.topLeftCorner<3, 3>();
  const double ortho = (R.transpose() * R - Eigen::Matrix3d::Identity()).cwiseAbs().maxCoeff();
  // Kalibr writes about 12 digits; 1e-6 catches a transposed or hand-typo'd rotation.
  if (ortho > 1e-6) {
    return {Errc::kInvalid, where(path, key) + ": rotation is not orthonormal (max |R^T R - I| = " + num(ortho) + ")"};
  }
  const double det = R(0, 0) * (R(1, 1) * R(2, 2) - R(1, 2) * R(2, 1)) -
                     R(0, 1) * (R(1, 0) * R(2, 2) - R(1, 2) * R(2, 0)) +
                     R(0, 2) * (R(1, 0) * R(2, 1) - R(1, 1) * R(2, 0));
  if (det < 0.0) return {Errc::kInvalid, where(path, key) + ": rotation is a reflection (det < 0)"};
  *out = SE3(T);
  return Status::ok();
}

// The keys EuRoC and flyvo share: camera_model, intrinsics, distortion_model,
// distortion_coefficients. Fills everything but the size.
Status readPinholeCamera(const cv::FileStorage& fs, const std::string& path, CameraModel* cam) {
  std::string camera_model;
  if (Status s = readString(fs["camera_model"], path, "camera_model", &camera_model); !s) return s;
  if (camera_model != "pinhole") {
    return {Errc::kUnsupported,
            where(path, "camera_model") + ": '" + camera_model + "' is not supported (only pinhole)"};
  }
  std::vector<double> k;
  if (Status s = readNumbers(fs["intrinsics"], path, "intrinsics", 4, &k); !s) return s;
  cam->fx = k[0];
  cam->fy = k[1];
  cam->cx = k[2];
  cam->cy = k[3];

  std::string model_name;
  if (Status s = readString(fs["distortion_model"], path, "distortion_model", &model_name); !s) {
    return s;
  }
  Result<DistortionModel> model = parseDistortionModel(model_name);
  if (!model) return {model.status().code(), where(path, "distortion_model") + ": " + model.status().message()};
  cam->distortion = *model;
  cam->d = {};

  const cv::FileNode dnode = fs["distortion_coefficients"];
  std::vector<double> d;
  if (cam->distortion == DistortionModel::kNone) {
    if (dnode.isNone()) return Status::ok();
    if (Status s = readNumbers(dnode, path, "distortion_coefficients", -1, &d); !s) return s;
    for (double v : d) {
      if (v != 0.0) {
        return {Errc::kInvalid,
                where(path, "distortion_coefficients") + " has non-zero values but distortion_model is none"};
      }
    }
    return Status::ok();
  }
  if (Status s = readNumbers(dnode, path, "distortion_coefficients", -1, &d); !s) return s;
  if (cam->distortion == DistortionModel::kFov) {
    if (d.size() != 1) {
      return {Errc::kInvalid, where(path, "distortion_coefficients") + " has " + std::to_string(d.size()) +
                                  " numbers, fov expects 1 (omega, radians)"};
    }
    cam->d[0] = d[0];
    return Status::ok();
  }
  const char* expected = cam->distortion == DistortionModel::kRadTan ? "k1 k2 p1 p2" : "k1 k2 k3 k4";
  // OpenCV calibrations often carry a fifth radtan term k3 fixed at zero: harmless.
  const bool zero_k3 = cam->distortion == DistortionModel::kRadTan && d.size() == 5 && d[4] == 0.0;
  if (d.size() != 4 && !zero_k3) {
    return {Errc::kInvalid, where(path, "distortion_coefficients") + " has " + std::to_string(d.size()) + " numbers, " +
                                distortionModelName(cam->distortion) + " expects 4 (" + expected + ")"};
  }
  for (std::size_t i = 0; i < 4; ++i) cam->d[i] = d[i];
  return Status::ok();
}

Status validateNamed(const CameraModel& cam, const std::string& context) {
  Status s = cam.validate();
  if (!s) return {s.code(), context + ": " + s.message()};
  return Status::ok();
}

// ---- plain-text helpers (KITTI, UZH) ------------------------------------------------------

// Parses whitespace-separated numbers of one line; names the line and the bad token.
Status parseNumbers(const std::string& text, const std::string& context, std::vector<double>* out) {
  std::istringstream is(text);
  std::string token;
  while (is >> token) {
    errno = 0;
    char* end = nullptr;
    const double v = std::strtod(token.c_str(), &end);
    if (end == token.c_str() || *end != '\0' || errno == ERANGE || !std::isfinite(v)) {
      return {Errc::kCorrupt, context + ": '" + token + "' is not a number"};
    }
    out->push_back(v);
  }
  return Status::ok();
}

// All numbers of a small text file, remembering the line each came from.
Status readNumberFile(const std::string& path, std::vector<double>* values, std::vector<int>* lines) {
  if (Status s = checkReadableFile(path); !s) return s;
  std::ifstream in(path);
  if (!in) return {Errc::kIo, path + ": cannot open for reading"};
  std::string line;
  int line_no = 0;
  while (std::getline(in, line)) {
    ++line_no;
    if (Status s = parseNumbers(line, path + ":" + std::to_string(line_no), values); !s) return s;
    lines->resize(values->size(), line_no);
  }
  if (in.bad()) return {Errc::kIo, path + ": read error"};
  return Status::ok();
}

// An undistorted pinhole model of the given image size and intrinsics.
CameraModel pinhole(int width, int height, double fx, double fy, double cx, double cy) {
  CameraModel cam;
  cam.width = width;
  cam.height = height;
  cam.fx = fx;
  cam.fy = fy;
  cam.cx = cx;
  cam.cy = cy;
  return cam;
}

}  // namespace

Result<DistortionModel> parseDistortionModel(std::string_view name) {
  if (name == "none") return DistortionModel::kNone;
  if (name == "radtan" || name == "radial-tangential" || name == "plumb_bob") {
    return DistortionModel::kRadTan;
  }
  if (name == "equidistant" || name == "equi") return DistortionModel::kEquidistant;
  if (name == "fov") return DistortionModel::kFov;
  return Status(Errc::kUnsupported, "distortion model '" + std::string(name) +
                                        "' is unknown (expected none, radtan/radial-tangential, equidistant or fov)");
}

Result<CameraCalibration> loadEurocSensorYaml(const std::string& path) {
  cv::FileStorage fs;
  if (Status s = openYaml(path, &fs); !s) return s;
  CameraCalibration calib;
  try {
    std::vector<double> res;
    if (Status s = readNumbers(fs["resolution"], path, "resolution", 2, &res); !s) return s;
    if (res[0] != std::floor(res[0]) || res[1] != std::floor(res[1])) {
      return Status(Errc::kInvalid, where(path, "resolution") + " must be whole pixels");
    }
    calib.camera.width = static_cast<int>(res[0]);
    calib.camera.height = static_cast<int>(res[1]);
    if (Status s = readPinholeCamera(fs, path, &calib.camera); !s) return s;
    if (Status s = readTransform(fs["T_BS"], path, "T_BS", &calib.T_imu_cam); !s) return s;
    calib.has_T_imu_cam = true;
    if (Status s = readNumber(fs["rate_hz"], path, "rate_hz", &calib.rate_hz); !s) return s;
    if (!(calib.rate_hz > 0.0)) {
      return Status(Errc::kInvalid, where(path, "rate_hz") + " = " + num(calib.rate_hz) + " must be positive");
    }
  } catch (const cv::Exception& e) {
    return Status(Errc::kCorrupt, path + ": " + cvError(e));
  }
  if (Status s = validateNamed(calib.camera, path + ": keys 'resolution'/'intrinsics'"); !s) return s;
  return calib;
}

Result<CameraModel> loadKittiCalib(const std::string& path, std::string_view name, int width, int height) {
  if (Status s = checkReadableFile(path); !s) return s;
  std::ifstream in(path);
  if (!in) return Status(Errc::kIo, path + ": cannot open for reading");
  const std::string prefix = std::string(name) + ":";
  std::string line, found;
  int line_no = 0;
  while (std::getline(in, line)) {
    ++line_no;
    const std::size_t colon = line.find(':');
    if (colon != std::string::npos) found += (found.empty() ? "" : ", ") + line.substr(0, colon);
    if (line.compare(0, prefix.size(), prefix) != 0) continue;

    const std::string context = path + ":" + std::to_string(line_no) + ": " + std::string(name);
    std::vector<double> P;
    if (Status s = parseNumbers(line.substr(prefix.size()), context, &P); !s) return s;
    if (P.size() != 12) {
      return Status(Errc::kInvalid,
                    context + " has " + std::to_string(P.size()) + " numbers, expected 12 (3x4 row-major)");
    }
    // A rectified projection matrix is K [I | t]: no skew, last row (0 0 1 tz).
    if (P[1] != 0.0 || P[4] != 0.0 || P[8] != 0.0 || P[9] != 0.0 || P[10] != 1.0) {
      return Status(Errc::kInvalid, context +
                                        " is not a rectified projection K [I | t] (expected "
                                        "P[0][1] = P[1][0] = P[2][0] = P[2][1] = 0, P[2][2] = 1)");
    }
    const CameraModel cam = pinhole(width, height, P[0], P[5], P[2], P[6]);
    if (Status s = validateNamed(cam, context); !s) return s;
    return cam;
  }
  if (in.bad()) return Status(Errc::kIo, path + ": read error");
  return Status(Errc::kNotFound,
                path + ": no line '" + prefix + "' (found: " + (found.empty() ? std::string("none") : found) + ")");
}

Result<CameraModel> loadUzhCalib(const std::string& k_path, const std::string& d_path, int width, int height) {
  std::vector<double> K, D;
  std::vector<int> k_lines, d_lines;
  if (Status s = readNumberFile(k_path, &K, &k_lines); !s) return s;
  if (K.size() != 9) {
    return Status(Errc::kInvalid,
                  k_path + ": has " + std::to_string(K.size()) + " numbers, expected 9 (3x3 camera matrix K)");
  }
  // K = [fx s cx; 0 fy cy; 0 0 1]; the course model has no skew.
  const int bad[] = {1, 3, 6, 7};
  for (int i : bad) {
    if (K[static_cast<std::size_t>(i)] != 0.0) {
      return Status(Errc::kInvalid, k_path + ":" + std::to_string(k_lines[static_cast<std::size_t>(i)]) + ": K[" +
                                        std::to_string(i / 3) + "][" + std::to_string(i % 3) + "] must be 0");
    }
  }
  if (K[8] != 1.0) {
    return Status(Errc::kInvalid, k_path + ":" + std::to_string(k_lines[8]) + ": K[2][2] must be 1");
  }
  if (Status s = readNumberFile(d_path, &D, &d_lines); !s) return s;
  if (D.size() != 2) {
    return Status(Errc::kInvalid, d_path + ": has " + std::to_string(D.size()) +
                                      " numbers, expected 2 (k1 k2 of the pixel radial model)");
  }
  CameraModel cam = pinhole(width, height, K[0], K[4], K[2], K[5]);
  if (Status s = validateNamed(cam, k_path); !s) return s;
  // p_d - p0 = (1 + k1 r_px^2 + k2 r_px^4)(p - p0) with r_px^2 ~ fx fy r_n^2 in normalised units.
  const double f2 = cam.fx * cam.fy;
  cam.distortion = DistortionModel::kRadTan;
  cam.d = {D[0] * f2, D[1] * f2 * f2, 0.0, 0.0};
  if (Status s = validateNamed(cam, d_path); !s) return s;
  return cam;
}

Result<CameraModel> loadTumMonoCamera(const std::string& path) {
  if (Status s = checkReadableFile(path); !s) return s;
  std::ifstream in(path);
  if (!in) return Status(Errc::kIo, path + ": cannot open for reading");
  std::string model_line, size_line;
  if (!std::getline(in, model_line))
    return Status(Errc::kInvalid, path + ": empty file (expected the camera model on line 1)");
  if (!std::getline(in, size_line))
    return Status(Errc::kInvalid, path + ":2: missing the image size line ('<width> <height>')");
  const std::string at1 = path + ":1";
  std::istringstream first(model_line);
  std::string name;
  first >> name;
  // DSO writes the model name first; the oldest files (TUM monoVO) give five bare numbers: FOV.
  const bool bare = !name.empty() && (std::isdigit(static_cast<unsigned char>(name[0])) || name[0] == '-' ||
                                      name[0] == '.' || name[0] == '+');
  std::string rest;
  std::getline(first, rest);
  std::vector<double> v;
  if (Status s = parseNumbers(bare ? model_line : rest, at1, &v); !s) return s;
  CameraModel cam;
  std::size_t expected = 0;
  if (bare) {
    if (v.size() == 5) {
      cam.distortion = DistortionModel::kFov;
    } else if (v.size() == 8) {
      cam.distortion = DistortionModel::kRadTan;
    } else {
      return Status(Errc::kInvalid, at1 + ": " + std::to_string(v.size()) +
                                        " numbers without a model name; expected 5 (fx fy cx cy omega: FOV) or 8 "
                                        "(fx fy cx cy k1 k2 p1 p2: RadTan)");
    }
    expected = v.size();
  } else if (name == "FOV") {
    cam.distortion = DistortionModel::kFov;
    expected = 5;
  } else if (name == "Pinhole") {
    cam.distortion = DistortionModel::kNone;
    expected = 5;  // fx fy cx cy 0
  } else if (name == "RadTan" || name == "OpenCV") {
    cam.distortion = DistortionModel::kRadTan;
    expected = 8;
  } else if (name == "EquiDistant" || name == "KannalaBrandt") {
    cam.distortion = DistortionModel::kEquidistant;
    expected = 8;
  } else {
    return Status(Errc::kUnsupported, at1 + ": camera model '" + name +
                                          "' is unknown (expected FOV, Pinhole, RadTan, OpenCV, EquiDistant, "
                                          "KannalaBrandt, or five bare FOV numbers)");
  }
  if (v.size() != expected) {
    return Status(Errc::kInvalid, at1 + ": " + (bare ? std::string("FOV") : name) + " takes " +
                                      std::to_string(expected) + " numbers, found " + std::to_string(v.size()));
  }
  std::vector<double> size;
  if (Status s = parseNumbers(size_line, path + ":2", &size); !s) return s;
  if (size.size() != 2 || size[0] != std::floor(size[0]) || size[1] != std::floor(size[1]) || size[0] < 1 ||
      size[1] < 1 || size[0] > 1e5 || size[1] > 1e5) {
    return Status(Errc::kInvalid, path + ":2: expected the image size as two whole numbers '<width> <height>'");
  }
  cam.width = static_cast<int>(size[0]);
  cam.height = static_cast<int>(size[1]);
  cam.fx = v[0];
  cam.fy = v[1];
  cam.cx = v[2];
  cam.cy = v[3];
  // DSO's convention: a principal point below 1 means intrinsics relative to the image size,
  // with pixel (0, 0)'s corner at the origin, so the centre convention shifts by half a pixel.
  if (cam.cx < 1.0 && cam.cy < 1.0) {
    cam.fx *= cam.width;
    cam.fy *= cam.height;
    cam.cx = cam.cx * cam.width - 0.5;
    cam.cy = cam.cy * cam.height - 0.5;
  }
  switch (cam.distortion) {
    case DistortionModel::kFov: cam.d = {v[4], 0.0, 0.0, 0.0}; break;
    case DistortionModel::kNone:
      if (v[4] != 0.0) return Status(Errc::kInvalid, at1 + ": Pinhole's fifth number must be 0");
      break;
    case DistortionModel::kRadTan:
    case DistortionModel::kEquidistant: cam.d = {v[4], v[5], v[6], v[7]}; break;
  }
  if (Status s = validateNamed(cam, at1); !s) return s;
  return cam;
}

Result<CameraCalibration> loadCameraYaml(const std::string& path) {
  cv::FileStorage fs;
  if (Status s = openYaml(path, &fs); !s) return s;
  CameraCalibration calib;
  try {
    if (Status s = readInt(fs["width"], path, "width", &calib.camera.width); !s) return s;
    if (Status s = readInt(fs["height"], path, "height", &calib.camera.height); !s) return s;
    if (Status s = readPinholeCamera(fs, path, &calib.camera); !s) return s;
    if (!fs["T_B_C"].isNone()) {
      if (Status s = readTransform(fs["T_B_C"], path, "T_B_C", &calib.T_imu_cam); !s) return s;
      calib.has_T_imu_cam = true;
    }
    if (!fs["rate_hz"].isNone()) {
      if (Status s = readNumber(fs["rate_hz"], path, "rate_hz", &calib.rate_hz); !s) return s;
      if (calib.rate_hz < 0.0) {
        return Status(Errc::kInvalid, where(path, "rate_hz") + " = " + num(calib.rate_hz) + " must not be negative");
      }
    }
  } catch (const cv::Exception& e) {
    return Status(Errc::kCorrupt, path + ": " + cvError(e));
  }
  if (Status s = validateNamed(calib.camera, path + ": keys 'width'/'height'/'intrinsics'"); !s) {
    return s;
  }
  return calib;
}

Status saveCameraYaml(const std::string& path, const CameraCalibration& calibration) {
  const CameraModel& cam = calibration.camera;
  if (Status s = validateNamed(cam, "not saving " + path); !s) return s;
  try {
    cv::FileStorage fs;
    if (!fs.open(path, cv::FileStorage::WRITE | cv::FileStorage::FORMAT_YAML)) {
      return {Errc::kIo, path + ": cannot open for writing"};
    }
    fs.writeComment("flyvo camera calibration. T_B_C maps camera-frame points into the body frame.");
    fs << "width" << cam.width << "height" << cam.height;
    fs << "camera_model"
       << "pinhole";
    fs << "distortion_model" << distortionModelName(cam.distortion);
    fs << "intrinsics"
       << "[:" << cam.fx << cam.fy << cam.cx << cam.cy << "]";
    if (cam.distortion == DistortionModel::kFov) {
      fs << "distortion_coefficients"
         << "[:" << cam.d[0] << "]";
    } else if (cam.distortion != DistortionModel::kNone) {
      fs << "distortion_coefficients"
         << "[:" << cam.d[0] << cam.d[1] << cam.d[2] << cam.d[3] << "]";
    }
    if (calibration.rate_hz > 0.0) fs << "rate_hz" << calibration.rate_hz;
    if (calibration.has_T_imu_cam) {
      const Eigen::Matrix4d T = calibration.T_imu_cam.matrix();
      fs << "T_B_C"
         << "{"
         << "rows" << 4 << "cols" << 4 << "data"
         << "[:";
      for (int r = 0; r < 4; ++r) {
        for (int c = 0; c < 4; ++c) fs << T(r, c);
      }
      fs << "]"
         << "}";
    }
    fs.release();
  } catch (const cv::Exception& e) {
    return {Errc::kIo, path + ": " + cvError(e)};
  }
  return Status::ok();
}

Status checkImageSize(const CameraModel& camera, int width, int height, std::string_view where_img) {
  if (width == camera.width && height == camera.height) return Status::ok();
  std::string msg = std::string(where_img) + ": image is " + std::to_string(width) + "x" + std::to_string(height) +
                    " but the calibration is for " + std::to_string(camera.width) + "x" + std::to_string(camera.height);
  if (width > 0 && camera.width > 0 &&
      static_cast<long long>(width) * camera.height == static_cast<long long>(height) * camera.width) {
    msg += " (same aspect ratio: scale the calibration with CameraModel::scaled)";
  }
  return {Errc::kInvalid, msg};
}

}  // namespace flyvo
