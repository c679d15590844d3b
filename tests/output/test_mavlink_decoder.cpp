// Cross-checks flyvo's MAVLink frames with an independent decoder (node-mavlink, generated from
// the official XML) over real UDP on 127.0.0.1: HEARTBEAT, ODOMETRY and VISION_POSITION_ESTIMATE
// for a known trajectory, plus one corrupted frame that the decoder must reject by its CRC.
// Skipped, with the reason, when Node.js or the npm package is not installed.

#include <gtest/gtest.h>

#include <fcntl.h>
#include <poll.h>
#include <signal.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <array>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <cstdlib>
#include <filesystem>
#include <map>
#include <optional>
#include <string>
#include <vector>

#include "flyvo/output/mavlink.h"
#include "flyvo/output/udp_sender.h"

extern char** environ;

namespace flyvo::mavlink {
namespace {

// ---- a small JSON reader for the decoder's flat lines -----------------------------------

struct JsonValue {
  enum class Kind { kNull, kBool, kNumber, kString, kArray } kind = Kind::kNull;
  double number = 0.0;
  bool boolean = false;
  std::string text;  // strings, and numbers as written
  std::vector<JsonValue> items;
};
using JsonObject = std::map<std::string, JsonValue>;

class JsonReader {
 public:
  explicit JsonReader(const std::string& s) : s_(s) {}

  std::optional<JsonObject> object() {
    JsonObject out;
    if (!eat('{')) return std::nullopt;
    if (eat('}')) return out;
    do {
      std::string key;
      if (!string(key) || !eat(':')) return std::nullopt;
      auto v = value();
      if (!v) return std::nullopt;
      out[key] = std::move(*v);
    } while (eat(','));
    if (!eat('}')) return std::nullopt;
    return out;
  }

 private:
  void skip() {
    while (i_ < s_.size() && (s_[i_] == ' ' || s_[i_] == '\r')) ++i_;
  }
  bool eat(char c) {
    skip();
    if (i_ < s_.size() && s_[i_] == c) {
      ++i_;
      return true;
    }
    return false;
  }
  bool string(std::string& out) {
    if (!eat('"')) return false;
    while (i_ < s_.size() && s_[i_] != '"') {
      if (s_[i_] == '\\') ++i_;  // the decoder writes no escapes that matter here
      if (i_ < s_.size()) out += s_[i_++];
    }
    return eat('"');
  }
  std::optional<JsonValue> value() {
    skip();
    JsonValue v;
    if (i_ >= s_.size()) return std::nullopt;
    const char c = s_[i_];
    if (c == '"') {
      v.kind = JsonValue::Kind::kString;
      if (!string(v.text)) return std::nullopt;
    } else if (c == '[') {
      ++i_;
      v.kind = JsonValue::Kind::kArray;
      if (!eat(']')) {
        do {
          auto item = value();
          if (!item) return std::nullopt;
          v.items.push_back(std::move(*item));
        } while (eat(','));
        if (!eat(']')) return std::nullopt;
      }
    } else if (s_.compare(i_, 4, "null") == 0) {
      i_ += 4;
    } else if (s_.compare(i_, 4, "true") == 0 || s_.compare(i_, 5, "false") == 0) {
      v.kind = JsonValue::Kind::kBool;
      v.boolean = s_[i_] == 't';
      i_ += v.boolean ? 4 : 5;
    } else {
      const char* begin = s_.c_str() + i_;
      char* end = nullptr;
      v.number = std::strtod(begin, &end);
      if (end == begin) return std::nullopt;
      v.kind = JsonValue::Kind::kNumber;
      v.text.assign(begin, static_cast<std::size_t>(end - begin));
      i_ += static_cast<std::size_t>(end - begin);
    }
    return v;
  }

  const std::string& s_;
  std::size_t i_ = 0;
};

// ---- the decoder process --------------------------------------------------------------------

std::optional<std::string> findInPath(const char* exe) {
  const char* path = std::getenv("PATH");
  if (path == nullptr) return std::nullopt;
  std::string p(path);
  std::size_t start = 0;
  while (start <= p.size()) {
    const std::size_t end = p.find(':', start);
    const std::string dir = p.substr(start, end == std::string::npos ? std::string::npos : end - start);
    if (!dir.empty()) {
      const std::string candidate = dir + "/" + exe;
      if (::access(candidate.c_str(), X_OK) == 0) return candidate;
    }
    if (end == std::string::npos) break;
    start = end + 1;
  }
  return std::nullopt;
}

// Runs node on the decoder script with stdout on a pipe; kills it (by its pid) if the test
// ends early.
class DecoderProcess {
 public:
  ~DecoderProcess() {
    if (pid_ > 0) {
      ::kill(pid_, SIGKILL);
      int status = 0;
      ::waitpid(pid_, &status, 0);
    }
    if (fd_ >= 0) ::close(fd_);
  }

  bool start(const std::string& node, const std::string& script, int expect, int timeout_ms) {
    int pipefd[2];
    if (::pipe2(pipefd, O_CLOEXEC) != 0) return false;
    posix_spawn_file_actions_t actions;
    posix_spawn_file_actions_init(&actions);
    posix_spawn_file_actions_adddup2(&actions, pipefd[1], STDOUT_FILENO);
    const std::string expect_s = std::to_string(expect);
    const std::string timeout_s = std::to_string(timeout_ms);
    std::vector<char*> argv = {const_cast<char*>(node.c_str()), const_cast<char*>(script.c_str()),
                               const_cast<char*>("--expect"), const_cast<char*>(expect_s.c_str()),
                               const_cast<char*>("--timeout-ms"),
                               const_cast<char*>(timeout_s.c_str()), nullptr};
    const int rc = ::posix_spawn(&pid_, node.c_str(), &actions, nullptr, argv.data(), environ);
    posix_spawn_file_actions_destroy(&actions);
    ::close(pipefd[1]);
    fd_ = pipefd[0];
    if (rc != 0) pid_ = -1;
    return rc == 0;
  }

  // Next full line, or nullopt at EOF or when the deadline passes.
  std::optional<std::string> readLine(std::chrono::steady_clock::time_point deadline) {
    for (;;) {
      const std::size_t nl = buffer_.find('\n');
      if (nl != std::string::npos) {
        std::string line = buffer_.substr(0, nl);
        buffer_.erase(0, nl + 1);
        return line;
      }
      const auto left = std::chrono::duration_cast<std::chrono::milliseconds>(
          deadline - std::chrono::steady_clock::now());
      if (left.count() <= 0) return std::nullopt;
      pollfd pfd{fd_, POLLIN, 0};
      const int pr = ::poll(&pfd, 1, static_cast<int>(left.count()));
      if (pr <= 0) return std::nullopt;
      char chunk[4096];
      const ssize_t n = ::read(fd_, chunk, sizeof chunk);
      if (n <= 0) return std::nullopt;
      buffer_.append(chunk, static_cast<std::size_t>(n));
    }
  }

  // Exit status once the process is done, or -1 if it is still running at the deadline.
  int wait(std::chrono::steady_clock::time_point deadline) {
    while (pid_ > 0) {
      int status = 0;
      const pid_t r = ::waitpid(pid_, &status, WNOHANG);
      if (r == pid_) {
        pid_ = -1;
        return WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status);
      }
      if (std::chrono::steady_clock::now() > deadline) return -1;
      ::usleep(10'000);
    }
    return -1;
  }

 private:
  pid_t pid_ = -1;
  int fd_ = -1;
  std::string buffer_;
};

// ---- what was sent --------------------------------------------------------------------------

struct Sent {
  std::uint32_t msgid = 0;
  std::uint8_t seq = 0;
  bool corrupted = false;
  Heartbeat heartbeat;
  Odometry odometry;
  VisionPositionEstimate vision;
  SE3 truth_T_ned_b;
};

// Known trajectory: a climbing, yawing circle over the origin, flown with a downward camera.
SE3 truthBodyPoseNed(int k) {
  const double t = k / 70.0;
  const double yaw = 0.8 * t - 1.0;
  const double pitch = 0.1 * std::sin(2.0 * t);
  const double roll = -0.08 * std::cos(3.0 * t);
  const Eigen::Matrix3d R = (Eigen::AngleAxisd(yaw, Eigen::Vector3d::UnitZ()) *
                             Eigen::AngleAxisd(pitch, Eigen::Vector3d::UnitY()) *
                             Eigen::AngleAxisd(roll, Eigen::Vector3d::UnitX()))
                                .toRotationMatrix();
  const Eigen::Vector3d p(5.0 * std::cos(0.5 * t), 5.0 * std::sin(0.5 * t), -2.0 - 0.3 * t);
  return SE3(R, p);
}

FrameConvention downwardCameraInEnuWorld() {
  FrameConvention conv;
  Eigen::Matrix3d R_b_c;
  R_b_c.col(0) = Eigen::Vector3d(0, 1, 0);
  R_b_c.col(1) = Eigen::Vector3d(-1, 0, 0);
  R_b_c.col(2) = Eigen::Vector3d(0, 0, 1);
  conv.T_b_c = SE3(R_b_c, Eigen::Vector3d(0.08, -0.02, 0.04));
  conv.R_ned_w = rotationNedFromEnu();
  return conv;
}

// JSON number (or null for NaN) -> the float that was on the wire.
void expectFloat(const JsonObject& o, const std::string& key, float sent, int index) {
  auto it = o.find(key);
  ASSERT_NE(it, o.end()) << "datagram " << index << ": no field " << key;
  if (std::isnan(sent)) {
    EXPECT_EQ(it->second.kind, JsonValue::Kind::kNull) << "datagram " << index << " " << key;
    return;
  }
  ASSERT_EQ(it->second.kind, JsonValue::Kind::kNumber) << "datagram " << index << " " << key;
  EXPECT_EQ(static_cast<float>(it->second.number), sent) << "datagram " << index << " " << key;
}

template <std::size_t N>
void expectFloats(const JsonObject& o, const std::string& key, const std::array<float, N>& sent,
                  int index) {
  auto it = o.find(key);
  ASSERT_NE(it, o.end()) << "datagram " << index << ": no field " << key;
  ASSERT_EQ(it->second.kind, JsonValue::Kind::kArray);
  ASSERT_EQ(it->second.items.size(), N) << key;
  for (std::size_t i = 0; i < N; ++i) {
    const JsonValue& v = it->second.items[i];
    if (std::isnan(sent[i])) {
      EXPECT_EQ(v.kind, JsonValue::Kind::kNull) << "datagram " << index << " " << key << "[" << i << "]";
    } else {
      ASSERT_EQ(v.kind, JsonValue::Kind::kNumber);
      EXPECT_EQ(static_cast<float>(v.number), sent[i]) << "datagram " << index << " " << key << "[" << i << "]";
    }
  }
}

double num(const JsonObject& o, const std::string& key) {
  auto it = o.find(key);
  return it == o.end() ? std::nan("") : it->second.number;
}
std::string str(const JsonObject& o, const std::string& key) {
  auto it = o.find(key);
  return it == o.end() ? std::string() : it->second.text;
}

#ifndef FLYVO_MAVLINK_DECODER_DIR
#error "FLYVO_MAVLINK_DECODER_DIR must point at tests/output/mavlink_decoder"
#endif

TEST(MavlinkDecoder, IndependentDecoderAgreesOnTrajectoryStream) {
  const std::filesystem::path dir = FLYVO_MAVLINK_DECODER_DIR;
  const auto node = findInPath("node");
  if (!node) GTEST_SKIP() << "node (Node.js) not found in PATH: independent MAVLink decoder check skipped";
  if (!std::filesystem::exists(dir / "node_modules" / "node-mavlink" / "package.json")) {
    GTEST_SKIP() << "npm package node-mavlink not installed in " << dir.string()
                 << ": run tests/output/mavlink_decoder/install.sh";
  }

  // Build the stream first so the decoder knows how many datagrams to expect.
  const FrameConvention conv = downwardCameraInEnuWorld();
  const SE3 T_w_ned(conv.R_ned_w.transpose(), Eigen::Vector3d::Zero());
  Encoder enc(1, kMavCompIdVisualInertialOdometry);
  std::vector<Sent> sent;
  std::vector<std::vector<std::uint8_t>> datagrams;
  std::array<std::uint8_t, kMaxFrameLen> buf{};
  auto push = [&](Sent s, std::size_t n) {
    datagrams.emplace_back(buf.begin(), buf.begin() + static_cast<std::ptrdiff_t>(n));
    sent.push_back(s);
  };
  constexpr int kPoses = 60;
  constexpr int kCorruptAt = 31;
  const std::int64_t t0_ns = 1'700'000'000'123'456'789;  // a boot-time-like large stamp
  for (int k = 0; k < kPoses; ++k) {
    if (k % 10 == 0) {
      Sent s;
      s.msgid = kHeartbeatInfo.id;
      s.seq = enc.nextSequence();
      s.heartbeat.custom_mode = static_cast<std::uint32_t>(k);
      auto n = enc.encode(s.heartbeat, buf);
      ASSERT_TRUE(n);
      push(s, *n);
    }
    const SE3 truth = truthBodyPoseNed(k);
    const SE3 T_w_c = T_w_ned * truth * conv.T_b_c;  // what the VO front end would report
    const SE3 T_ned_b = bodyPoseNed(T_w_c, conv);
    const std::int64_t t_ns = t0_ns + k * 14'285'714LL;
    Sent s;
    s.msgid = kOdometryInfo.id;
    s.seq = enc.nextSequence();
    s.truth_T_ned_b = truth;
    s.odometry = makeOdometry(t_ns, T_ned_b, static_cast<std::uint8_t>(k / 20),
                              static_cast<std::int8_t>(50 + k % 50));
    s.odometry.vx = static_cast<float>(0.01 * k);  // a known velocity for a few fields
    auto n = enc.encode(s.odometry, buf);
    ASSERT_TRUE(n);
    if (k == kCorruptAt) {
      buf[kHeaderLen + 9] ^= 0x10;  // inside x: only the CRC can tell
      s.corrupted = true;
    }
    push(s, *n);
    if (k % 6 == 0) {
      Sent v;
      v.msgid = kVisionPositionEstimateInfo.id;
      v.seq = enc.nextSequence();
      v.truth_T_ned_b = truth;
      v.vision = makeVisionPositionEstimate(t_ns, T_ned_b, 0);
      auto m = enc.encode(v.vision, buf);
      ASSERT_TRUE(m);
      push(v, *m);
    }
  }

  DecoderProcess decoder;
  const int expect = static_cast<int>(datagrams.size());
  ASSERT_TRUE(decoder.start(*node, (dir / "decoder.js").string(), expect, 20000))
      << "could not start " << *node;
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(30);

  int port = 0;
  while (port == 0) {
    auto line = decoder.readLine(deadline);
    ASSERT_TRUE(line) << "decoder did not report its port";
    JsonReader r(*line);
    auto o = r.object();
    if (o && o->count("listening")) port = static_cast<int>(num(*o, "listening"));
  }
  ASSERT_GT(port, 0);

  auto sender = UdpSender::open({"127.0.0.1", static_cast<std::uint16_t>(port), "127.0.0.1", 0});
  ASSERT_TRUE(sender) << sender.status().toString();
  for (const auto& d : datagrams) {
    ASSERT_TRUE(sender->send(std::span<const std::uint8_t>(d.data(), d.size())))
        << sender->lastError().toString();
    ::usleep(200);  // pace like a 5 kHz link; loopback would take it all at once anyway
  }

  std::map<int, JsonObject> decoded;
  std::optional<JsonObject> summary;
  while (!summary) {
    auto line = decoder.readLine(deadline);
    ASSERT_TRUE(line) << "decoder output ended before its summary";
    JsonReader r(*line);
    auto o = r.object();
    if (!o) continue;  // not one of ours (a library log line)
    if (o->count("summary")) {
      summary = std::move(o);
    } else if (o->count("i")) {
      decoded[static_cast<int>(num(*o, "i"))] = std::move(*o);
    }
  }
  EXPECT_EQ(decoder.wait(deadline), 0) << "decoder exit status";

  EXPECT_EQ(static_cast<int>(num(*summary, "datagrams")), expect);
  EXPECT_EQ(static_cast<int>(num(*summary, "valid")), expect - 1);
  // The splitter counts every failed start-byte candidate: after rejecting the corrupt frame it
  // rescans that datagram's remaining bytes, so one bad datagram may count more than once. That
  // exactly one datagram was rejected, by its CRC, is checked line by line below.
  EXPECT_GE(static_cast<int>(num(*summary, "invalid")), 1);
  EXPECT_EQ(static_cast<int>(num(*summary, "unknown")), 0);
  ASSERT_EQ(static_cast<int>(decoded.size()), expect) << "one line per datagram";

  int odometry_checked = 0;
  for (int i = 0; i < expect; ++i) {
    const JsonObject& o = decoded[i];
    const Sent& s = sent[static_cast<std::size_t>(i)];
    if (s.corrupted) {
      EXPECT_EQ(str(o, "rejected"), "crc") << "datagram " << i << " had a flipped payload bit";
      continue;
    }
    ASSERT_EQ(o.count("rejected"), 0u) << "datagram " << i << " rejected: " << str(o, "rejected");
    EXPECT_EQ(static_cast<std::uint32_t>(num(o, "msgid")), s.msgid) << "datagram " << i;
    EXPECT_EQ(static_cast<int>(num(o, "seq")), s.seq) << "datagram " << i;
    EXPECT_EQ(static_cast<int>(num(o, "sysid")), 1);
    EXPECT_EQ(static_cast<int>(num(o, "compid")), kMavCompIdVisualInertialOdometry);
    if (s.msgid == kHeartbeatInfo.id) {
      EXPECT_EQ(str(o, "name"), "HEARTBEAT");
      EXPECT_EQ(static_cast<std::uint32_t>(num(o, "custom_mode")), s.heartbeat.custom_mode);
      EXPECT_EQ(static_cast<int>(num(o, "type")), kMavTypeOnboardController);
      EXPECT_EQ(static_cast<int>(num(o, "autopilot")), kMavAutopilotInvalid);
      EXPECT_EQ(static_cast<int>(num(o, "system_status")), kMavStateActive);
      EXPECT_EQ(static_cast<int>(num(o, "mavlink_version")), 3);
    } else if (s.msgid == kOdometryInfo.id) {
      const Odometry& m = s.odometry;
      EXPECT_EQ(str(o, "name"), "ODOMETRY");
      EXPECT_EQ(str(o, "time_usec"), std::to_string(m.time_usec)) << "datagram " << i;
      expectFloat(o, "x", m.x, i);
      expectFloat(o, "y", m.y, i);
      expectFloat(o, "z", m.z, i);
      expectFloats(o, "q", m.q, i);
      expectFloat(o, "vx", m.vx, i);
      expectFloat(o, "vy", m.vy, i);
      expectFloat(o, "yawspeed", m.yawspeed, i);
      expectFloats(o, "pose_covariance", m.pose_covariance, i);
      expectFloats(o, "velocity_covariance", m.velocity_covariance, i);
      EXPECT_EQ(static_cast<int>(num(o, "frame_id")), kMavFrameLocalNed);
      EXPECT_EQ(static_cast<int>(num(o, "child_frame_id")), kMavFrameBodyFrd);
      EXPECT_EQ(static_cast<int>(num(o, "reset_counter")), m.reset_counter);
      EXPECT_EQ(static_cast<int>(num(o, "estimator_type")), kMavEstimatorTypeVision);
      EXPECT_EQ(static_cast<int>(num(o, "quality")), m.quality);
      // End to end: what the decoder read is the trajectory's body pose in NED.
      const Eigen::Vector3d p(num(o, "x"), num(o, "y"), num(o, "z"));
      EXPECT_LT((p - s.truth_T_ned_b.translation()).norm(), 1e-5) << "datagram " << i;
      const auto& q = o.at("q").items;
      const Eigen::Quaterniond qd(q[0].number, q[1].number, q[2].number, q[3].number);
      EXPECT_GT(std::abs(qd.dot(s.truth_T_ned_b.unitQuaternion())), 1.0 - 1e-6) << "datagram " << i;
      ++odometry_checked;
    } else {
      const VisionPositionEstimate& v = s.vision;
      EXPECT_EQ(str(o, "name"), "VISION_POSITION_ESTIMATE");
      EXPECT_EQ(str(o, "usec"), std::to_string(v.usec));
      expectFloat(o, "x", v.x, i);
      expectFloat(o, "roll", v.roll, i);
      expectFloat(o, "pitch", v.pitch, i);
      expectFloat(o, "yaw", v.yaw, i);
      expectFloats(o, "covariance", v.covariance, i);
      const Eigen::Vector3d rpy = eulerZyx(s.truth_T_ned_b.rotationMatrix());
      EXPECT_NEAR(num(o, "yaw"), rpy.z(), 1e-6);
    }
  }
  EXPECT_EQ(odometry_checked, kPoses - 1);
}

}  // namespace
}  // namespace flyvo::mavlink
