// The printer: a table's effective values as YAML the reader reads back.

#include <charconv>
#include <cmath>
#include <cstdio>
#include <sstream>

#include <Eigen/Geometry>

#include "flyvo/config/table.h"

namespace flyvo::config {

namespace {

std::string quoted(const std::string& s) {
  std::string out = "\"";
  for (char ch : s) {
    if (ch == '"' || ch == '\\') out += '\\';
    out += ch;
  }
  return out + "\"";
}

// Roll, pitch, yaw (degrees) of R = Rz(yaw) Ry(pitch) Rx(roll), the reader's rpy_deg.
std::string poseText(const SE3& T) {
  const Eigen::Matrix3d R = T.rotationMatrix();
  constexpr double kDeg = 180.0 / 3.14159265358979323846;
  const double rpy[3] = {std::atan2(R(2, 1), R(2, 2)) * kDeg, std::asin(std::clamp(-R(2, 0), -1.0, 1.0)) * kDeg,
                         std::atan2(R(1, 0), R(0, 0)) * kDeg};
  const Eigen::Vector3d& t = T.translation();
  // 12 digits: the angles went through a rotation matrix, so print what reads back stably.
  auto g = [](double v) {
    char buf[32];
    std::snprintf(buf, sizeof buf, "%.12g", std::abs(v) < 1e-12 ? 0.0 : v);
    return std::string(buf);
  };
  return "{translation: [" + g(t.x()) + ", " + g(t.y()) + ", " + g(t.z()) + "], rpy_deg: [" + g(rpy[0]) + ", " +
         g(rpy[1]) + ", " + g(rpy[2]) + "]}";
}

std::string valueText(const Entry& e) {
  struct Text {
    const Param& p;
    std::string operator()(const int* v) const { return std::to_string(*v); }
    std::string operator()(const std::int64_t* v) const { return std::to_string(*v); }
    std::string operator()(const float* v) const {
      char buf[32];
      const auto r = std::to_chars(buf, buf + sizeof buf, *v);
      return std::string(buf, r.ptr);
    }
    std::string operator()(const double* v) const { return numberText(*v); }
    std::string operator()(const bool* v) const { return *v ? "true" : "false"; }
    std::string operator()(const std::string* v) const { return quoted(*v); }
    std::string operator()(const EnumField& f) const {
      const int i = f.get(f.field);
      return i >= 0 && static_cast<std::size_t>(i) < p.choices.size() ? quoted(p.choices[static_cast<std::size_t>(i)])
                                                                      : "\"?\"";
    }
    std::string operator()(const SE3* v) const { return poseText(*v); }
  };
  return std::visit(Text{e.param}, e.field);
}

std::string commentText(const Param& p) {
  std::string c;
  if (p.kind == Kind::kChoice) {
    for (const char* ch : p.choices) {
      c += c.empty() ? "one of " : ", ";
      c += ch;
    }
  } else {
    c = rangeText(p);
  }
  for (const auto& [text, sep] : {std::pair{p.unit, " "}, std::pair{p.help, "; "}}) {
    if (*text == '\0') continue;
    if (!c.empty()) c += sep;
    c += text;
  }
  return c.empty() ? "" : "  # " + c;
}

}  // namespace

std::string formatYaml(const Table& table, unsigned scope, const std::string& header) {
  std::string out = header;
  std::vector<std::string> open;  // the section path currently open
  for (const Entry& e : table.entries()) {
    if (e.param.scope != 0 && (e.param.scope & scope) == 0) continue;
    std::vector<std::string> parts;
    std::stringstream ks(e.key);
    for (std::string part; std::getline(ks, part, '.');) parts.push_back(part);
    const std::size_t depth = parts.size() - 1;
    std::size_t common = 0;
    while (common < open.size() && common < depth && open[common] == parts[common]) ++common;
    open.resize(common);
    for (std::size_t k = common; k < depth; ++k) {
      out += std::string(2 * k, ' ') + parts[k] + ":\n";
      open.push_back(parts[k]);
    }
    out += std::string(2 * depth, ' ') + parts.back() + ": " + valueText(e) + commentText(e.param) + "\n";
  }
  return out;
}

}  // namespace flyvo::config
