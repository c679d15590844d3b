// Whole synthetic sequences written as EuRoC/ASL folders.
//
// Frames are rendered on worker threads (frame j by worker j mod W, each with its own
// Renderer) into a ring of slots, and the calling thread encodes and writes them in order.
// Every frame is a pure function of (config, tick), so the bytes do not depend on W.

#include <algorithm>
#include <cmath>
#include <condition_variable>
#include <filesystem>
#include <fstream>
#include <mutex>
#include <thread>

#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>

#include "flyvo/core/clock.h"
#include "flyvo/io/euroc_writer.h"
#include "flyvo/synth/synth.h"
#include "hash.h"

namespace flyvo::synth {

namespace fs = std::filesystem;

namespace {

std::string fmt(double v) {
  char buf[64];
  std::snprintf(buf, sizeof(buf), "%.17g", v);
  return buf;
}

}  // namespace

Result<std::vector<ExposureStep>> parseExposureSteps(std::string_view text) {
  std::vector<ExposureStep> steps;
  std::size_t pos = 0;
  int item = 0;
  while (pos <= text.size() && !text.empty()) {
    const std::size_t comma = text.find(',', pos);
    const std::string_view part =
        text.substr(pos, comma == std::string_view::npos ? std::string_view::npos : comma - pos);
    ++item;
    const std::size_t colon = part.find(':');
    const auto bad = [&](const std::string& why) {
      return Status(Errc::kInvalid, "exposure step " + std::to_string(item) + " '" + std::string(part) + "': " + why +
                                        " (expected t_s:gain, e.g. 2.0:1.5)");
    };
    if (colon == std::string_view::npos) return bad("no ':'");
    const std::string t_str(part.substr(0, colon)), g_str(part.substr(colon + 1));
    char* end = nullptr;
    const double t = std::strtod(t_str.c_str(), &end);
    if (t_str.empty() || *end != '\0' || !std::isfinite(t)) return bad("time is not a number");
    const double g = std::strtod(g_str.c_str(), &end);
    if (g_str.empty() || *end != '\0' || !std::isfinite(g)) return bad("gain is not a number");
    if (t < 0.0) return bad("time is negative");
    if (!(g > 0.0 && g <= 100.0)) return bad("gain must be in (0, 100]");
    if (!steps.empty() && t <= steps.back().t_s) return bad("times must increase");
    steps.push_back({t, g});
    if (comma == std::string_view::npos) break;
    pos = comma + 1;
  }
  return steps;
}

double SequenceConfig::effectiveDurationS() const { return duration_s < 0.0 ? defaultDurationS(scenario) : duration_s; }

TerrainConfig SequenceConfig::effectiveTerrain() const {
  TerrainConfig t = scenarioTerrain(scenario, terrain);
  t.seed = seed;
  return isRover(scenario) ? roverTerrain(t, deck) : t;
}

Status SequenceConfig::validate() const {
  if (!std::isfinite(duration_s)) return Status(Errc::kInvalid, "duration: not a number");
  if (!(rate_hz > 0.0 && rate_hz <= 1000.0)) {
    return Status(Errc::kInvalid, "rate: " + fmt(rate_hz) + " Hz, must be in (0, 1000]");
  }
  if (effectiveDurationS() * rate_hz > 1e7) {
    return Status(Errc::kInvalid, "duration: " + fmt(effectiveDurationS()) + " s at " + fmt(rate_hz) +
                                      " Hz is more than 10 million frames");
  }
  if (t0_ns < 0) return Status(Errc::kInvalid, "t0_ns: must be >= 0");
  if (!(read_noise_dn >= 0.0 && read_noise_dn <= 100.0)) {
    return Status(Errc::kInvalid, "noise: " + fmt(read_noise_dn) + " DN, must be in [0, 100]");
  }
  if (!(shot_dn_per_e >= 0.0 && shot_dn_per_e <= 10.0)) {
    return Status(Errc::kInvalid, "shot_dn_per_e: " + fmt(shot_dn_per_e) + ", must be in [0, 10]");
  }
  if (motion_blur) {
    if (blur_samples < 2 || blur_samples > Renderer::kMaxBlurSamples) {
      return Status(Errc::kInvalid, "blur_samples: " + std::to_string(blur_samples) + ", must be in [2, " +
                                        std::to_string(Renderer::kMaxBlurSamples) + "]");
    }
    if (!(exposure_s > 0.0 && exposure_s * rate_hz <= 1.0)) {
      return Status(Errc::kInvalid, "exposure: " + fmt(exposure_s) + " s, must be > 0 and at most one frame period");
    }
  }
  if (drop_every < 0 || drop_every == 1) {
    return Status(Errc::kInvalid, "drop-every: " + std::to_string(drop_every) + ", must be 0 (none) or >= 2");
  }
  for (std::size_t i = 0; i < exposure_steps.size(); ++i) {
    if (!(exposure_steps[i].gain > 0.0) || exposure_steps[i].t_s < 0.0 ||
        (i > 0 && exposure_steps[i].t_s <= exposure_steps[i - 1].t_s)) {
      return Status(Errc::kInvalid,
                    "exposure step " + std::to_string(i + 1) + ": times must be >= 0 and increasing, gains > 0");
    }
  }
  if (png_compression < 0 || png_compression > 9) {
    return Status(Errc::kInvalid, "png_compression: " + std::to_string(png_compression) + ", must be in [0, 9]");
  }
  if (threads < 0 || threads > 256) return Status(Errc::kInvalid, "threads: must be in [0, 256]");
  if (deck && !isRover(scenario)) return Status(Errc::kInvalid, "deck: only for the rover scenarios");
  if (robot < 0 || robot > 1) return Status(Errc::kInvalid, "robot: " + std::to_string(robot) + ", must be 0 or 1");
  if (Status s = camera.validate(); !s) return Status(s.code(), "camera: " + s.message());
  return effectiveTerrain().validate();
}

std::vector<FramePlan> planFrames(const SequenceConfig& c) {
  std::vector<FramePlan> plan;
  if (c.effectiveDurationS() < 0.0 || !(c.rate_hz > 0.0)) return plan;
  const auto ticks = static_cast<std::int64_t>(std::floor(c.effectiveDurationS() * c.rate_hz + 1e-9));
  plan.reserve(static_cast<std::size_t>(std::max<std::int64_t>(ticks, 0)));
  for (std::int64_t i = 0; i < ticks; ++i) {
    FramePlan f;
    f.index = i;
    f.t_ns = c.t0_ns + std::llround(static_cast<double>(i) * 1e9 / c.rate_hz);
    const double t_s = static_cast<double>(i) / c.rate_hz;
    for (const ExposureStep& s : c.exposure_steps) {
      if (t_s + 1e-12 >= s.t_s) f.gain = s.gain;
    }
    f.dropped = c.drop_every > 0 && (i + 1) % c.drop_every == 0;
    plan.push_back(f);
  }
  return plan;
}

std::uint64_t frameNoiseKey(std::uint64_t seed, std::int64_t index) {
  return detail::hash(seed, 0x6e6f697365ULL, static_cast<std::uint64_t>(index));
}

FrameParams frameParams(const SequenceConfig& c, const FramePlan& plan) {
  FrameParams p;
  p.gain = plan.gain;
  if (c.read_noise_dn > 0.0) {
    p.read_noise_dn = c.read_noise_dn;
    p.shot_dn_per_e = c.shot_dn_per_e;
  }
  p.noise_key = frameNoiseKey(c.seed, plan.index);
  return p;
}

int subFramePoses(const SequenceConfig& c, const Scenario& scenario, std::int64_t t_ns, SE3* out, int capacity) {
  const double t_s = static_cast<double>(t_ns - c.t0_ns) * 1e-9;
  if (!c.motion_blur) {
    if (capacity < 1) return 0;
    out[0] = scenario.T_w_c(t_s);
    return 1;
  }
  const int n = std::min(c.blur_samples, capacity);
  for (int i = 0; i < n; ++i) {
    const double f = n == 1 ? 0.0 : static_cast<double>(i) / (n - 1) - 0.5;
    out[i] = scenario.T_w_c(t_s + f * c.exposure_s);
  }
  return n;
}

namespace {

struct Slot {
  Image8 image;
  ImageT<float> depth;
  std::int64_t frame = -1;  // which rendered frame the slot holds, -1 when free
  Status status;
  std::vector<std::uint8_t> png;  // the image, encoded by the worker that rendered it
};

Status writeDepthYaml(const fs::path& dir, double rate_hz) {
  std::ofstream out(dir / "sensor.yaml", std::ios::binary | std::ios::trunc);
  if (!out) return Status(Errc::kIo, (dir / "sensor.yaml").string() + ": cannot open for writing");
  out << "%YAML:1.0\n"
         "sensor_type: depth\n"
         "comment: flyvo-synth z-depth in the cam0 frame, one map per cam0 image\n"
         "encoding: 16-bit PNG, depth_m = value * depth_scale, 0 = no surface\n"
         "depth_scale: 0.001\n"
      << "rate_hz: " << fmt(rate_hz) << "\n";
  if (!out) return Status(Errc::kIo, (dir / "sensor.yaml").string() + ": write failed");
  return Status::ok();
}

Status openDepthFolder(const fs::path& depth_dir, double rate_hz, std::ofstream* csv) {
  std::error_code ec;
  fs::create_directories(depth_dir / "data", ec);
  if (ec) return Status(Errc::kIo, (depth_dir / "data").string() + ": cannot create folder: " + ec.message());
  if (Status s = writeDepthYaml(depth_dir, rate_hz); !s) return s;
  csv->open(depth_dir / "data.csv", std::ios::binary | std::ios::trunc);
  if (!*csv) return Status(Errc::kIo, (depth_dir / "data.csv").string() + ": cannot open for writing");
  *csv << "#timestamp [ns],filename\n";
  return Status::ok();
}

// One depth map as a 16-bit PNG in millimetres (0: no depth or beyond 65.5 m), listed in *csv.
Status writeDepthFrame(const fs::path& depth_dir, std::int64_t t_ns, const ImageT<float>& depth, int png_compression,
                       std::vector<std::uint16_t>* depth_mm, std::ofstream* csv) {
  const float* d = depth.data();
  for (std::size_t i = 0; i < depth_mm->size(); ++i) {
    const float mm = d[i] * 1000.0f + 0.5f;
    (*depth_mm)[i] = mm >= 65535.0f ? 0 : static_cast<std::uint16_t>(std::max(0.0f, mm));
  }
  const std::string name = std::to_string(t_ns) + ".png";
  const cv::Mat mat(depth.height(), depth.width(), CV_16UC1, depth_mm->data());
  const std::vector<int> params = {cv::IMWRITE_PNG_COMPRESSION, png_compression};
  bool ok = false;
  try {
    ok = cv::imwrite((depth_dir / "data" / name).string(), mat, params);
  } catch (const cv::Exception&) {
    ok = false;
  }
  if (!ok) return Status(Errc::kIo, (depth_dir / "data" / name).string() + ": cannot write depth PNG");
  *csv << t_ns << ',' << name << '\n';
  return Status::ok();
}

io::EurocWriterOptions writerOptions(const SequenceConfig& config, const Scenario& scenario,
                                     const std::string& out_dir) {
  io::EurocWriterOptions wo;
  wo.root = out_dir;
  wo.camera = config.camera;
  wo.T_imu_cam = scenario.T_flu_cam();
  wo.rate_hz = config.rate_hz;
  wo.png_compression = config.png_compression;
  wo.comment =
      std::string("flyvo-synth scenario ") + scenarioName(config.scenario) + " seed " + std::to_string(config.seed);
  return wo;
}

// Renders one planned frame into the slot and encodes it.
Status renderFrame(Renderer& renderer, const SequenceConfig& config, const Scenario& scenario, const FramePlan& f,
                   Slot* slot) {
  SE3 poses[Renderer::kMaxBlurSamples];
  const FrameParams params = frameParams(config, f);
  const int n = subFramePoses(config, scenario, f.t_ns, poses, Renderer::kMaxBlurSamples);
  ImageViewT<float> depth = config.write_depth ? slot->depth.view() : ImageViewT<float>{};
  Status s = n == 1 ? renderer.render(poses[0], params, slot->image.view(), depth)
                    : renderer.renderBlurred(poses, n, params, slot->image.view(), depth);
  // PNG compression costs about as much as rendering: do it here, in parallel, rather than in
  // the single writer loop.
  if (s) s = io::encodePng(slot->image.view().asConst(), config.png_compression, &slot->png);
  return s;
}

std::vector<const FramePlan*> keptFrames(const std::vector<FramePlan>& plan) {
  std::vector<const FramePlan*> kept;
  kept.reserve(plan.size());
  for (const FramePlan& f : plan) {
    if (!f.dropped) kept.push_back(&f);
  }
  return kept;
}

std::vector<Slot> makeSlots(int count, const CameraModel& camera, bool with_depth) {
  std::vector<Slot> slots(static_cast<std::size_t>(count));
  for (Slot& s : slots) {
    s.image.resize(camera.width, camera.height);
    if (with_depth) s.depth.resize(camera.width, camera.height);
  }
  return slots;
}

}  // namespace

Scenario sequenceScenario(const SequenceConfig& config) {
  return Scenario(config.scenario, defaultT_flu_cam(config.scenario), config.robot);
}

namespace {

Result<SequenceStats> writeOneSequence(const SequenceConfig& config_in, const std::string& out_dir) {
  SequenceConfig config = config_in;
  config.terrain = config.effectiveTerrain();
  if (Status s = config.validate(); !s) return s;
  if (config.duration_s < 0.0 && config_in.duration_s < 0.0) config.duration_s = defaultDurationS(config.scenario);
  if (out_dir.empty()) return Status(Errc::kInvalid, "output folder: empty path");

  const std::int64_t t_start_ns = nowNs();
  const Scenario scenario = sequenceScenario(config);

  io::EurocWriter writer;
  if (Status s = writer.open(writerOptions(config, scenario, out_dir)); !s)
    return Status(s.code(), "output folder " + out_dir + ": " + s.message());

  fs::path depth_dir = fs::path(out_dir) / "mav0" / "depth0";
  std::ofstream depth_csv;
  if (config.write_depth) {
    if (Status s = openDepthFolder(depth_dir, config.rate_hz, &depth_csv); !s) return s;
  }

  auto terrain_r = Terrain::generate(config.terrain);
  if (!terrain_r) return terrain_r.status();
  const Terrain& terrain = **terrain_r;
  const std::int64_t t_terrain_ns = nowNs();

  const std::vector<FramePlan> plan = planFrames(config);
  const std::vector<const FramePlan*> kept = keptFrames(plan);
  const auto frames = static_cast<std::int64_t>(kept.size());

  int workers = config.threads > 0 ? config.threads : static_cast<int>(std::thread::hardware_concurrency());
  workers = static_cast<int>(std::clamp<std::int64_t>(workers, 1, std::max<std::int64_t>(frames, 1)));
  std::vector<std::unique_ptr<Renderer>> renderers;
  for (int w = 0; w < workers; ++w) {
    auto r = Renderer::create(terrain, config.camera);
    if (!r) return r.status();
    renderers.push_back(std::move(*r));
  }
  const int slot_count = 2 * workers + 1;
  std::vector<Slot> slots = makeSlots(slot_count, config.camera, config.write_depth);

  std::mutex mutex;
  std::condition_variable cv;
  bool abort = false;
  std::int64_t consumed = 0;  // frames written so far, in order
  std::vector<std::thread> pool;
  for (int w = 0; w < workers; ++w) {
    pool.emplace_back([&, w] {
      Renderer& renderer = *renderers[static_cast<std::size_t>(w)];
      for (std::int64_t j = w; j < frames; j += workers) {
        Slot& slot = slots[static_cast<std::size_t>(j % slot_count)];
        {
          std::unique_lock<std::mutex> lock(mutex);
          // The slot's previous frame (j - slot_count) must be written, not merely some
          // frame: another worker's later frame would otherwise take the slot first.
          cv.wait(lock, [&] { return abort || consumed > j - slot_count; });
          if (abort) return;
        }
        Status s = renderFrame(renderer, config, scenario, *kept[static_cast<std::size_t>(j)], &slot);
        {
          std::lock_guard<std::mutex> lock(mutex);
          slot.status = std::move(s);
          slot.frame = j;
        }
        cv.notify_all();
      }
    });
  }

  Status failure;
  std::vector<std::uint16_t> depth_mm;
  if (config.write_depth) depth_mm.resize(static_cast<std::size_t>(config.camera.width) * config.camera.height);
  for (std::int64_t j = 0; j < frames && failure; ++j) {
    Slot& slot = slots[static_cast<std::size_t>(j % slot_count)];
    {
      std::unique_lock<std::mutex> lock(mutex);
      cv.wait(lock, [&] { return slot.frame == j; });
    }
    const FramePlan& f = *kept[static_cast<std::size_t>(j)];
    if (!slot.status) {
      failure = slot.status;
    } else if (Status s = writer.addEncodedFrame(f.t_ns, slot.png); !s) {
      failure = s;
    } else if (config.write_depth) {
      failure = writeDepthFrame(depth_dir, f.t_ns, slot.depth, config.png_compression, &depth_mm, &depth_csv);
    }
    {
      std::lock_guard<std::mutex> lock(mutex);
      slot.frame = -1;
      consumed = j + 1;
      if (!failure) abort = true;
    }
    cv.notify_all();
  }
  for (auto& th : pool) th.join();
  if (!failure) return failure;

  for (const FramePlan& f : plan) {
    const double t_s = static_cast<double>(f.t_ns - config.t0_ns) * 1e-9;
    if (Status s = writer.addGroundTruth(f.t_ns, scenario.T_w_b(t_s), scenario.v_w(t_s)); !s) return s;
  }
  if (Status s = writer.close(); !s) return s;
  if (config.write_depth) {
    depth_csv.flush();
    if (!depth_csv) return Status(Errc::kIo, (depth_dir / "data.csv").string() + ": write failed");
  }

  SequenceStats stats;
  stats.frames_written = frames;
  stats.frames_dropped = static_cast<std::int64_t>(plan.size()) - frames;
  stats.terrain_s = static_cast<double>(t_terrain_ns - t_start_ns) * 1e-9;
  stats.render_s = static_cast<double>(nowNs() - t_terrain_ns) * 1e-9;
  return stats;
}

}  // namespace

Result<SequenceStats> writeSequence(const SequenceConfig& config, const std::string& out_dir) {
  if (config.scenario != ScenarioKind::kRoverTeam) return writeOneSequence(config, out_dir);
  if (out_dir.empty()) return Status(Errc::kInvalid, "output folder: empty path");
  SequenceStats total;
  for (int robot = 0; robot < 2; ++robot) {
    SequenceConfig c = config;
    c.robot = robot;
    auto stats = writeOneSequence(c, (fs::path(out_dir) / ("rover" + std::to_string(robot))).string());
    if (!stats) return stats.status();
    total.frames_written += stats->frames_written;
    total.frames_dropped += stats->frames_dropped;
    total.terrain_s += stats->terrain_s;
    total.render_s += stats->render_s;
  }
  return total;
}

}  // namespace flyvo::synth
