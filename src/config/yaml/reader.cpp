#include <arpa/inet.h>

#include <algorithm>
#include <charconv>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <string>
#include <utility>
#include <vector>

#include <yaml-cpp/yaml.h>
#include <Eigen/Geometry>

#include "flyvo/config/yaml/reader.h"

namespace flyvo::config::yaml {

namespace {

namespace fs = std::filesystem;

Status error(const std::string& path, const YAML::Mark& mark, const std::string& key, const std::string& what) {
  return mark.is_null() ? keyError(path, -1, -1, key, what) : keyError(path, mark.line, mark.column, key, what);
}

std::string nodeKind(const YAML::Node& n) {
  switch (n.Type()) {
    case YAML::NodeType::Map: return "a map";
    case YAML::NodeType::Sequence: return "a list";
    case YAML::NodeType::Null: return "nothing";
    default: return n.Tag() == "!" ? "the string \"" + n.Scalar() + "\"" : "'" + n.Scalar() + "'";
  }
}

// " in [a, b]" or " > a": the range as it follows "expected a number".
std::string rangeSuffix(const Param& p) {
  const std::string r = rangeText(p);
  if (r.empty()) return "";
  return (r.front() == '[' || r.front() == '(' ? " in " : " ") + r;
}

std::size_t editDistance(const std::string& a, const std::string& b) {
  std::vector<std::size_t> row(b.size() + 1);
  for (std::size_t j = 0; j <= b.size(); ++j) row[j] = j;
  for (std::size_t i = 1; i <= a.size(); ++i) {
    std::size_t diag = row[0];
    row[0] = i;
    for (std::size_t j = 1; j <= b.size(); ++j) {
      const std::size_t up = row[j];
      row[j] = std::min({row[j] + 1, row[j - 1] + 1, diag + (a[i - 1] == b[j - 1] ? 0 : 1)});
      diag = up;
    }
  }
  return row[b.size()];
}

std::string suggestion(const Table& t, const std::string& key) {
  std::string best;
  std::size_t best_d = std::max<std::size_t>(2, key.size() / 4) + 1;
  for (const Entry& e : t.entries()) {
    const std::size_t d = editDistance(key, e.key);
    if (d < best_d) {
      best_d = d;
      best = e.key;
    }
  }
  return best.empty() ? "" : " (did you mean '" + best + "'?)";
}

// A plain (unquoted) scalar, as numbers and booleans must be.
bool plainScalar(const YAML::Node& n) { return n.IsScalar() && n.Tag() != "!"; }

class Reader {
 public:
  Reader(Table& table, std::string path, const ReadOptions& options)
      : table_(table), path_(std::move(path)), options_(options) {
    base_dir_ = fs::path(path_).parent_path();
    if (base_dir_.empty()) base_dir_ = ".";
  }

  Status walk(const YAML::Node& node, const std::string& prefix) {
    if (!node.IsMap()) {
      return error(path_, node.Mark(), prefix.empty() ? "(top level)" : prefix,
                   "expected a map of keys, got " + nodeKind(node));
    }
    // yaml-cpp keeps every pair of a map, a repeated key too, and a lookup finds one of them:
    // a key given twice (a value or a whole section) is refused rather than one silently won.
    std::vector<std::pair<std::string, YAML::Mark>> seen;
    for (const auto& kv : node) {
      const std::string name = kv.first.Scalar();
      const std::string key = prefix.empty() ? name : prefix + "." + name;
      const auto first = std::find_if(seen.begin(), seen.end(), [&](const auto& k) { return k.first == name; });
      if (first != seen.end()) {
        return error(path_, kv.first.Mark(), key,
                     "duplicate key: also given at line " + std::to_string(first->second.line + 1) +
                         " (each key may appear once in a map)");
      }
      seen.emplace_back(name, kv.first.Mark());
      if (Entry* e = table_.find(key)) {
        if (Status s = value(kv.second, *e); !s) return s;
        e->set = true;
        e->line = kv.first.Mark().line;
        e->column = kv.first.Mark().column;
      } else if (table_.isSection(key)) {
        if (Status s = walk(kv.second, key); !s) return s;
      } else {
        return error(path_, kv.first.Mark(), key, "unknown key" + suggestion(table_, key));
      }
    }
    return Status::ok();
  }

 private:
  Status expect(const YAML::Node& n, const std::string& key, const Param& p, const std::string& what) const {
    return error(path_, n.Mark(), key, "expected " + what + rangeSuffix(p) + ", got " + nodeKind(n));
  }

  Status number(const YAML::Node& n, const std::string& key, const Param& p, bool integer, double* out) const {
    const char* what = integer ? "an integer" : "a number";
    if (!plainScalar(n)) return expect(n, key, p, what);
    const std::string& text = n.Scalar();
    double v = 0.0;
    if (integer) {
      long long i = 0;
      const auto r = std::from_chars(text.data(), text.data() + text.size(), i);
      if (r.ec != std::errc() || r.ptr != text.data() + text.size()) return expect(n, key, p, what);
      v = static_cast<double>(i);
    } else {
      char* end = nullptr;
      v = std::strtod(text.c_str(), &end);
      if (text.empty() || end != text.c_str() + text.size() || !std::isfinite(v)) return expect(n, key, p, what);
    }
    if (!inRange(p, v)) {
      return error(path_, n.Mark(), key,
                   text + " is out of range: expected " + what + rangeSuffix(p) +
                       (*p.unit == '\0' ? "" : std::string(" (") + p.unit + ")"));
    }
    *out = v;
    return Status::ok();
  }

  Status string(const YAML::Node& n, const Entry& e, std::string* out) const {
    if (!n.IsScalar()) return expect(n, e.key, e.param, "a string");
    *out = n.Scalar();
    return Status::ok();
  }

  Status choice(const YAML::Node& n, const Entry& e, int* index) const {
    std::string text;
    if (Status s = string(n, e, &text); !s) return s;
    const auto& c = e.param.choices;
    const auto it = std::find(c.begin(), c.end(), text);
    if (it == c.end()) {
      std::string list;
      for (const char* ch : c) list += (list.empty() ? "" : ", ") + std::string(ch);
      return error(path_, n.Mark(), e.key, "unknown value '" + text + "': expected one of " + list);
    }
    *index = static_cast<int>(it - c.begin());
    return Status::ok();
  }

  // ${NAME} from the options' env, the process environment, or the options' fallback.
  Status expand(const YAML::Node& n, const Entry& e, const std::string& in, std::string* out) const {
    out->clear();
    std::size_t i = 0;
    while (i < in.size()) {
      const std::size_t open = in.find("${", i);
      if (open == std::string::npos) {
        out->append(in, i, std::string::npos);
        break;
      }
      const std::size_t close = in.find('}', open);
      if (close == std::string::npos)
        return error(path_, n.Mark(), e.key, "'${' without a closing '}' in '" + in + "'");
      out->append(in, i, open - i);
      const std::string name = in.substr(open + 2, close - open - 2);
      const char* value = nullptr;
      if (auto it = options_.env.find(name); it != options_.env.end()) {
        value = it->second.c_str();
      } else if (const char* env = std::getenv(name.c_str()); env != nullptr && *env != '\0') {
        value = env;
      } else if (auto fb = options_.fallback.find(name); fb != options_.fallback.end() && !fb->second.empty()) {
        value = fb->second.c_str();
      }
      if (value == nullptr) {
        return error(path_, n.Mark(), e.key, "environment variable " + name + " (in '" + in + "') is not set");
      }
      out->append(value);
      i = close + 1;
    }
    return Status::ok();
  }

  Status path(const YAML::Node& n, const Entry& e, std::string* out) const {
    std::string raw, expanded;
    if (Status s = string(n, e, &raw); !s) return s;
    if (raw.empty()) {
      out->clear();
      return Status::ok();
    }
    if (Status s = expand(n, e, raw, &expanded); !s) return s;
    fs::path resolved(expanded);
    if (resolved.is_relative()) resolved = base_dir_ / resolved;
    resolved = resolved.lexically_normal();
    *out = resolved.string();
    std::error_code ec;
    const std::string shown = "'" + raw + "'" + (raw == *out ? "" : " (" + *out + ")");
    switch (e.param.kind) {
      case Kind::kInputFile:
        if (fs::is_directory(resolved, ec))
          return error(path_, n.Mark(), e.key, shown + " is a folder, expected a file");
        if (!fs::is_regular_file(resolved, ec)) return error(path_, n.Mark(), e.key, "file " + shown + " not found");
        break;
      case Kind::kInputPath:
        if (!fs::exists(resolved, ec)) return error(path_, n.Mark(), e.key, "path " + shown + " not found");
        break;
      default: {  // an output file: its folder must exist
        const fs::path dir = resolved.parent_path();
        if (fs::is_directory(resolved, ec)) {
          return error(path_, n.Mark(), e.key, shown + " is a folder, expected a file name");
        }
        if (!dir.empty() && !fs::is_directory(dir, ec)) {
          return error(path_, n.Mark(), e.key, "folder '" + dir.string() + "' for " + shown + " does not exist");
        }
      }
    }
    return Status::ok();
  }

  Status text(const YAML::Node& n, const Entry& e, std::string* out) const {
    switch (e.param.kind) {
      case Kind::kChoice: {
        int index = 0;
        if (Status s = choice(n, e, &index); !s) return s;
        *out = e.param.choices[static_cast<std::size_t>(index)];
        return Status::ok();
      }
      case Kind::kInputFile:
      case Kind::kInputPath:
      case Kind::kOutputFile: return path(n, e, out);
      case Kind::kAddress: {
        std::string t;
        if (Status s = string(n, e, &t); !s) return s;
        in_addr a{};
        if (::inet_pton(AF_INET, t.c_str(), &a) != 1) {
          return error(path_, n.Mark(), e.key, "'" + t + "' is not an IPv4 address (expected a.b.c.d)");
        }
        *out = t;
        return Status::ok();
      }
      case Kind::kValue:
        if (n.IsNull()) {
          out->clear();
          return Status::ok();
        }
        return string(n, e, out);
    }
    return Status::ok();
  }

  Status numberList(const YAML::Node& n, const std::string& key, std::size_t count, double* out) const {
    if (!n.IsSequence() || n.size() != count) {
      return error(path_, n.Mark(), key,
                   "expected a list of " + std::to_string(count) + " numbers, got " + nodeKind(n));
    }
    const Param any;
    for (std::size_t k = 0; k < count; ++k) {
      if (Status s = number(n[k], key, any, false, &out[k]); !s) return s;
    }
    return Status::ok();
  }

  // 16 numbers (row-major 4x4) or {translation: [x, y, z], rpy_deg: [roll, pitch, yaw]}.
  Status pose(const YAML::Node& n, const Entry& e, SE3* out) const {
    if (n.IsSequence()) {
      double v[16];
      if (Status s = numberList(n, e.key, 16, v); !s) return s;
      Eigen::Matrix4d T;
      for (int r = 0; r < 4; ++r) {
        for (int c = 0; c < 4; ++c) T(r, c) = v[4 * r + c];
      }
      const Eigen::Matrix3d R = T.topLeftCorner<3, 3>();
      const double orth = (R.transpose() * R - Eigen::Matrix3d::Identity()).norm();
      if (orth > 1e-6 || R.determinant() < 0.0 || (T.row(3) - Eigen::RowVector4d(0, 0, 0, 1)).norm() > 1e-12) {
        return error(path_, n.Mark(), e.key,
                     "expected a rigid transform (rotation block orthonormal to 1e-6, last row 0 0 0 1)");
      }
      *out = SE3(T);
      return Status::ok();
    }
    if (!n.IsMap()) {
      return error(
          path_, n.Mark(), e.key,
          "expected 16 numbers (row-major 4x4) or {translation: [x, y, z], rpy_deg: [r, p, y]}, got " + nodeKind(n));
    }
    double t[3] = {0, 0, 0}, rpy[3] = {0, 0, 0};
    for (const auto& kv : n) {
      const std::string name = kv.first.Scalar();
      const std::string key = e.key + "." + name;
      if (name == "translation") {
        if (Status s = numberList(kv.second, key, 3, t); !s) return s;
      } else if (name == "rpy_deg") {
        if (Status s = numberList(kv.second, key, 3, rpy); !s) return s;
      } else {
        return error(path_, kv.first.Mark(), key, "unknown key (expected translation or rpy_deg)");
      }
    }
    constexpr double kDeg = 3.14159265358979323846 / 180.0;
    const Eigen::Matrix3d R = (Eigen::AngleAxisd(rpy[2] * kDeg, Eigen::Vector3d::UnitZ()) *
                               Eigen::AngleAxisd(rpy[1] * kDeg, Eigen::Vector3d::UnitY()) *
                               Eigen::AngleAxisd(rpy[0] * kDeg, Eigen::Vector3d::UnitX()))
                                  .toRotationMatrix();
    *out = SE3(R, Eigen::Vector3d(t[0], t[1], t[2]));
    return Status::ok();
  }

  Status boolean(const YAML::Node& n, const Entry& e, bool* out) const {
    if (!plainScalar(n)) return expect(n, e.key, e.param, "true or false");
    std::string t = n.Scalar();
    std::transform(t.begin(), t.end(), t.begin(), [](unsigned char ch) { return std::tolower(ch); });
    if (t == "true" || t == "yes" || t == "on") {
      *out = true;
    } else if (t == "false" || t == "no" || t == "off") {
      *out = false;
    } else {
      return expect(n, e.key, e.param, "true or false");
    }
    return Status::ok();
  }

  Status value(const YAML::Node& n, Entry& e) const {
    const bool plain_string = std::holds_alternative<std::string*>(e.field) && e.param.kind == Kind::kValue;
    if (n.IsNull() && !plain_string) return error(path_, n.Mark(), e.key, "has no value");
    return std::visit(Visit{*this, n, e}, e.field);
  }

 private:
  struct Visit {
    const Reader& r;
    const YAML::Node& n;
    const Entry& e;
    template <class T>
    Status integer(T* f) const {
      double v = 0.0;
      if (Status s = r.number(n, e.key, e.param, true, &v); !s) return s;
      *f = static_cast<T>(v);
      return Status::ok();
    }
    template <class T>
    Status real(T* f) const {
      double v = 0.0;
      if (Status s = r.number(n, e.key, e.param, false, &v); !s) return s;
      *f = static_cast<T>(v);
      return Status::ok();
    }
    Status operator()(int* f) const { return integer(f); }
    Status operator()(std::int64_t* f) const { return integer(f); }
    Status operator()(float* f) const { return real(f); }
    Status operator()(double* f) const { return real(f); }
    Status operator()(bool* f) const { return r.boolean(n, e, f); }
    Status operator()(std::string* f) const { return r.text(n, e, f); }
    Status operator()(const EnumField& f) const {
      int index = 0;
      if (Status s = r.choice(n, e, &index); !s) return s;
      f.set(f.field, index);
      return Status::ok();
    }
    Status operator()(SE3* f) const { return r.pose(n, e, f); }
  };

  Table& table_;
  std::string path_;
  const ReadOptions& options_;
  fs::path base_dir_;
};

}  // namespace

Status readYaml(const std::string& text, const std::string& path, Table& table, const ReadOptions& options) {
  try {
    const YAML::Node root = YAML::Load(text);
    if (root.IsNull()) return Status(Errc::kInvalid, path + ": empty configuration (expected a YAML map)");
    Reader reader(table, path, options);
    return reader.walk(root, "");
  } catch (const YAML::Exception& e) {
    const std::string where = e.mark.is_null() ? path : at(path, e.mark.line, e.mark.column);
    return Status(Errc::kCorrupt, where + ": not valid YAML: " + e.msg);
  } catch (const std::exception& e) {
    return Status(Errc::kCorrupt, path + ": " + e.what());
  }
}

}  // namespace flyvo::config::yaml
