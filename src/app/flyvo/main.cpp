// flyvo: the onboard binary. One YAML file configures the camera backend, the pipeline and the
// outputs; the effective configuration is printed once, the pipeline runs until the camera's
// end of stream or SIGINT/SIGTERM, then the rings are drained, the logs flushed and the perf
// summary printed.
//
// Exit status: 0 after a clean run (end of stream or a signal), 1 when the camera or an output
// failed at run time, 2 for a bad command line or configuration (one message naming the key).

#include <signal.h>

#include <atomic>
#include <csignal>
#include <cstdio>
#include <cstring>
#include <memory>
#include <optional>
#include <string>
#include <utility>

#include "cli.h"
#include "config.h"
#include "flyvo/camera/calibration.h"
#include "flyvo/hal/paced_camera.h"
#include "flyvo/hal/replay/dataset.h"
#include "flyvo/hal/replay/replay_camera.h"
#include "flyvo/hal/v4l2/v4l2_camera.h"
#include "flyvo/output/mavlink.h"
#include "flyvo/output/pose_sinks.h"
#include "flyvo/pipeline/memory_budget.h"
#include "flyvo/pipeline/pipeline.h"
#include "flyvo/reloc/vocabulary.h"
#include "flyvo/synth/synth_camera.h"
#ifdef FLYVO_HAVE_ARAVIS
#include "flyvo/hal/aravis/aravis_camera.h"
#endif

namespace {

constexpr const char* kUsage =
    "usage: flyvo --config FILE.yaml [--print-config]\n"
    "  --config FILE     the configuration (see src/app/flyvo/configs/ for examples)\n"
    "  --print-config    print the effective configuration (every key, defaults included) and exit\n";

// Set once the pipeline exists, cleared before it dies. An
// atomic pointer load is lock-free, so the handler stays async-signal-safe.
std::atomic<flyvo::pipeline::Pipeline*> g_pipeline{nullptr};
volatile std::sig_atomic_t g_signal = 0;

extern "C" void onSignal(int sig) {
  g_signal = sig;
  if (flyvo::pipeline::Pipeline* p = g_pipeline.load(std::memory_order_acquire)) p->requestStop();
}

void installSignalHandlers() {
  struct sigaction sa {};
  sa.sa_handler = onSignal;
  sigemptyset(&sa.sa_mask);
  sa.sa_flags = SA_RESTART;
  ::sigaction(SIGINT, &sa, nullptr);
  ::sigaction(SIGTERM, &sa, nullptr);
}

int fail(const std::string& message, int code = flyvo::app::kBadCommandLine) {
  return flyvo::app::fail("flyvo", message, code);
}

// The camera, whatever its backend, with the calibration of the frames it delivers.
struct CameraSetup {
  std::unique_ptr<flyvo::hal::Camera> device;
  std::unique_ptr<flyvo::hal::PacedCamera> paced;  // wraps `device` (synth, replay: paced)
  flyvo::CameraModel model;
  flyvo::SE3 T_body_cam;  // the camera on the body (the planar model's mount)
  flyvo::hal::Camera& camera() { return paced ? *paced : *device; }
};

flyvo::Result<flyvo::CameraCalibration> loadCalibration(const std::string& path) {
  auto calib = flyvo::loadCameraYaml(path);
  if (calib) return calib;
  // A Kalibr / EuRoC sensor.yaml is what most cameras come with; the error is the flyvo
  // format's, since that is the documented one.
  auto euroc = flyvo::loadEurocSensorYaml(path);
  if (euroc) return euroc;
  return calib.status();
}

flyvo::hal::PixelFormat pixelFormat(const std::string& name) {
  if (name == "gray16") return flyvo::hal::PixelFormat::kGray16;
  if (name == "yuyv") return flyvo::hal::PixelFormat::kYuyv;
  if (name == "uyvy") return flyvo::hal::PixelFormat::kUyvy;
  return flyvo::hal::PixelFormat::kGray8;
}

flyvo::Result<CameraSetup> makeCamera(const flyvo::app::CameraSettings& c) {
  using flyvo::app::Backend;
  CameraSetup setup;
  std::optional<flyvo::CameraCalibration> calib;
  if (!c.calibration.empty()) {
    auto r = loadCalibration(c.calibration);
    if (!r) return flyvo::Status(r.status().code(), "camera.calibration: " + r.status().message());
    calib = std::move(*r);
  }
  switch (c.backend) {
    case Backend::kSynth: {
      flyvo::synth::SequenceConfig sc;
      auto kind = flyvo::synth::parseScenario(c.scenario);
      if (!kind) return flyvo::Status(kind.status().code(), "camera.scenario: " + kind.status().message());
      sc.scenario = *kind;
      sc.seed = static_cast<std::uint64_t>(c.seed);
      sc.duration_s = c.duration_s;
      sc.rate_hz = c.fps;
      sc.read_noise_dn = c.noise_dn;
      sc.motion_blur = c.motion_blur;
      sc.drop_every = c.drop_every;
      if (calib) sc.camera = calib->camera;
      if (flyvo::Status s = sc.validate(); !s) return flyvo::Status(s.code(), "camera (synth): " + s.message());
      setup.model = sc.camera;
      setup.T_body_cam = calib ? calib->T_imu_cam : flyvo::synth::defaultT_flu_cam(sc.scenario);
      setup.device = std::make_unique<flyvo::synth::SynthCamera>(sc);
      if (c.paced) setup.paced = std::make_unique<flyvo::hal::PacedCamera>(*setup.device, c.speed);
      break;
    }
    case Backend::kReplay: {
      flyvo::hal::DatasetOptions dopt;
      dopt.camera_yaml_path = c.calibration;
      auto ds = flyvo::hal::openDataset(c.dataset, dopt);
      if (!ds) return flyvo::Status(ds.status().code(), "camera.dataset: " + ds.status().message());
      for (const std::string& w : ds->warnings) std::fprintf(stderr, "flyvo: dataset warning: %s\n", w.c_str());
      setup.model = ds->camera;
      setup.T_body_cam = ds->T_imu_cam;
      flyvo::hal::ReplayOptions ropt;
      ropt.first_frame = static_cast<std::size_t>(c.first_frame);
      ropt.max_frames = static_cast<std::size_t>(c.max_frames);
      setup.device = std::make_unique<flyvo::hal::ReplayCamera>(std::move(*ds), ropt);
      if (c.paced) setup.paced = std::make_unique<flyvo::hal::PacedCamera>(*setup.device, c.speed);
      break;
    }
    case Backend::kV4l2: {
      flyvo::hal::V4l2Options vopt;
      vopt.device_path = c.device;
      setup.model = calib->camera;
      setup.T_body_cam = calib->T_imu_cam;
      setup.device = std::make_unique<flyvo::hal::V4l2Camera>(vopt);
      break;
    }
    case Backend::kAravis: {
#ifdef FLYVO_HAVE_ARAVIS
      flyvo::hal::AravisOptions aopt;
      aopt.device = c.device;
      setup.model = calib->camera;
      setup.T_body_cam = calib->T_imu_cam;
      setup.device = std::make_unique<flyvo::hal::AravisCamera>(aopt);
      break;
#else
      return flyvo::Status(flyvo::Errc::kUnsupported,
                           "camera.backend: aravis: this build has no Aravis support (aravis-0.8 was not found)");
#endif
    }
  }
  flyvo::hal::StreamConfig stream;
  stream.width = setup.model.width;
  stream.height = setup.model.height;
  stream.format = pixelFormat(c.pixel_format);
  stream.fps = c.fps;
  stream.buffer_count = c.buffer_count;
  stream.exposure_us = c.exposure_us;
  stream.gain_db = c.gain_db;
  const flyvo::hal::ConfigResult cr = setup.camera().configure(stream);
  std::string name = std::string("camera (") + setup.camera().backendName();
  if (c.backend == Backend::kV4l2 || c.backend == Backend::kAravis) {
    name += ", camera.device '" + c.device + "'";
  }
  name += ")";
  if (cr.status == flyvo::hal::ConfigStatus::kInvalid) {
    return flyvo::Status(flyvo::Errc::kInvalid, name + ": " + cr.message);
  }
  if (cr.status == flyvo::hal::ConfigStatus::kAdjusted) {
    std::fprintf(stderr, "flyvo: %s adjusted the stream: %s\n", name.c_str(), cr.message.c_str());
  }
  if (stream.width != setup.model.width || stream.height != setup.model.height) {
    return flyvo::Status(flyvo::Errc::kInvalid, name + ": delivers " + std::to_string(stream.width) + "x" +
                                                    std::to_string(stream.height) + ", the calibration is " +
                                                    std::to_string(setup.model.width) + "x" +
                                                    std::to_string(setup.model.height));
  }
  return setup;
}

flyvo::output::MavlinkSinkConfig mavlinkConfig(const flyvo::app::MavlinkSettings& m) {
  flyvo::output::MavlinkSinkConfig c;
  c.udp.dest_ip = m.address;
  c.udp.dest_port = static_cast<std::uint16_t>(m.port);
  c.udp.bind_ip = m.bind_address;
  c.udp.bind_port = static_cast<std::uint16_t>(m.bind_port);
  c.system_id = static_cast<std::uint8_t>(m.system_id);
  c.component_id = static_cast<std::uint8_t>(m.component_id);
  c.odometry = m.odometry;
  c.vision_position_estimate = m.vision_position_estimate;
  c.convention.T_frd_cam = m.T_frd_cam;
  switch (m.world_frame) {
    case flyvo::app::WorldFrame::kFirstCamera:
      // World = the first camera; at that moment the body is taken as level and heading north.
      c.convention.R_ned_w = m.T_frd_cam.rotationMatrix();
      break;
    case flyvo::app::WorldFrame::kEnu: c.convention.R_ned_w = flyvo::output::mavlink::rotationNedFromEnu(); break;
    case flyvo::app::WorldFrame::kNed: c.convention.R_ned_w = Eigen::Matrix3d::Identity(); break;
  }
  return c;
}

// The calibration of the frames the configured camera will deliver, without opening it.
flyvo::Result<flyvo::CameraModel> frameModel(const flyvo::app::CameraSettings& c) {
  if (!c.calibration.empty()) {
    auto r = loadCalibration(c.calibration);
    if (!r) return flyvo::Status(r.status().code(), "camera.calibration: " + r.status().message());
    return r->camera;
  }
  if (c.backend == flyvo::app::Backend::kReplay) {
    flyvo::hal::DatasetOptions dopt;
    auto ds = flyvo::hal::openDataset(c.dataset, dopt);
    if (!ds) return flyvo::Status(ds.status().code(), "camera.dataset: " + ds.status().message());
    return ds->camera;
  }
  return flyvo::synth::SequenceConfig{}.camera;  // the live backends require a calibration
}

// The memory the configured pools take, as YAML comments after the configuration.
int printMemoryBudget(const flyvo::app::AppConfig& config) {
  auto model = frameModel(config.camera);
  if (!model) {
    std::printf("# (no memory budget: %s)\n", model.status().message().c_str());
    return 0;
  }
  // The configuration is printed whatever the vocabulary holds; a run would refuse a bad one.
  std::optional<flyvo::reloc::Vocabulary> vocabulary;
  std::string without;
  if (!config.pipeline.vocabulary_path.empty()) {
    auto v = flyvo::reloc::Vocabulary::load(config.pipeline.vocabulary_path);
    if (v) {
      vocabulary = std::move(*v);
    } else {
      without = "# (without the relocaliser's pools: relocalisation.vocabulary: " + v.status().message() + ")\n";
    }
  }
  const auto pools = flyvo::pipeline::memoryBudget(config.pipeline, *model, vocabulary ? &*vocabulary : nullptr);
  constexpr double kMiB = 1024.0 * 1024.0;
  std::printf("# memory budget at %dx%d (MiB; the pools' capacities, allocated at start-up):\n", model->width,
              model->height);
  for (const flyvo::pipeline::MemoryPool& p : pools) {
    std::printf("#   %-18s %8.2f  %s\n", p.name.c_str(), static_cast<double>(p.bytes) / kMiB, p.what.c_str());
  }
  std::printf("#   %-18s %8.2f\n%s", "total", static_cast<double>(flyvo::pipeline::totalBytes(pools)) / kMiB,
              without.c_str());
  std::fflush(stdout);
  return 0;
}

}  // namespace

namespace {

int runTool(int argc, char** argv) {
  std::string config_path;
  bool print_only = false;
  for (int i = 1; i < argc; ++i) {
    const std::string arg = argv[i];
    if (flyvo::app::isHelp(arg)) return flyvo::app::printUsage(kUsage);
    if (arg == "--print-config") {
      print_only = true;
    } else if (arg == "--config" && i + 1 < argc) {
      config_path = argv[++i];
    } else {
      return fail("unknown or incomplete option '" + arg + "'\n" + kUsage);
    }
  }
  if (config_path.empty()) return fail(std::string("--config is required\n") + kUsage);

  auto loaded = flyvo::app::loadConfig(config_path);
  if (!loaded) return fail(loaded.status().message());
  const flyvo::app::AppConfig& config = *loaded;
  std::fputs(flyvo::app::formatConfig(config).c_str(), stdout);
  std::fflush(stdout);
  if (print_only) return printMemoryBudget(config);

  auto camera = makeCamera(config.camera);
  if (!camera) return fail(camera.status().message());

  std::unique_ptr<flyvo::output::TumLogSink> tum;
  if (!config.outputs.trajectory.empty()) {
    auto r = flyvo::output::TumLogSink::open(config.outputs.trajectory);
    if (!r) return fail("outputs.trajectory: " + r.status().message());
    tum = std::move(*r);
  }
  std::unique_ptr<flyvo::output::MavlinkSink> mavlink;
  if (config.outputs.mavlink.enabled) {
    auto r = flyvo::output::MavlinkSink::create(mavlinkConfig(config.outputs.mavlink));
    if (!r) return fail("outputs.mavlink: " + r.status().message());
    mavlink = std::move(*r);
  }

  flyvo::pipeline::PipelineConfig pipeline_config = config.pipeline;
  pipeline_config.odometry.tracker.planar.T_body_cam = camera->T_body_cam;
  auto created = flyvo::pipeline::Pipeline::create(pipeline_config, camera->camera(), camera->model);
  if (!created) return fail("pipeline: " + created.status().message());
  flyvo::pipeline::Pipeline& pipe = **created;
  if (tum) pipe.addSink(tum.get());
  if (mavlink) pipe.addSink(mavlink.get());

  g_pipeline.store(&pipe, std::memory_order_release);
  // A signal during start-up (opening the camera takes seconds, minutes under ThreadSanitizer)
  // came before there was a pipeline to stop: the run then ends at once, drained and reported.
  if (g_signal != 0) pipe.requestStop();
  flyvo::Status run = pipe.start();
  // Refused real-time settings (SCHED_FIFO needs CAP_SYS_NICE), one line each; the run goes on.
  if (const std::string report = pipe.threadReport(); !report.empty()) {
    std::fprintf(stderr, "flyvo: %s", report.c_str());
  }
  if (run && config.pipeline.threaded) run = pipe.wait();
  g_pipeline.store(nullptr, std::memory_order_release);

  int code = 0;
  if (g_signal != 0) std::printf("flyvo: stopped by %s\n", g_signal == SIGINT ? "SIGINT" : "SIGTERM");
  if (!run) code = fail("run: " + run.toString(), 1);
  // The pipeline flushed the sinks when it drained; the TUM log reports write errors here.
  if (tum) {
    tum->flush();
    if (flyvo::Status s = tum->status(); !s) code = fail("outputs.trajectory: " + s.message(), 1);
    std::printf("trajectory log: %llu poses in %s\n", static_cast<unsigned long long>(tum->stats().lines),
                tum->path().c_str());
  }
  if (mavlink) {
    const flyvo::output::MavlinkSinkStats& s = mavlink->stats();
    std::printf("mavlink sent: %llu ODOMETRY, %llu VISION_POSITION_ESTIMATE, %llu HEARTBEAT, %llu send failures\n",
                static_cast<unsigned long long>(s.odometry), static_cast<unsigned long long>(s.vision_position),
                static_cast<unsigned long long>(s.heartbeats), static_cast<unsigned long long>(s.send_failures));
  }
  // The replay backend names each image it could not read (OpenCV's own "libpng error" line
  // names none), with the dataset's 0-based frame index.
  if (const auto* replay = dynamic_cast<const flyvo::hal::ReplayCamera*>(camera->device.get())) {
    for (const std::string& m : replay->skipMessages()) std::fprintf(stderr, "flyvo: skipped: %s\n", m.c_str());
  }
  if (camera->paced && camera->paced->lateFrames() > 0) {
    std::printf("camera: %llu frames ready later than their schedule\n",
                static_cast<unsigned long long>(camera->paced->lateFrames()));
  }
  pipe.printSummary(stdout);
  if (!config.outputs.perf_csv.empty()) {
    if (flyvo::Status s = pipe.perf().writeCsv(config.outputs.perf_csv); !s) {
      code = fail("outputs.perf_csv: " + s.message(), 1);
    }
  }
  std::fflush(stdout);
  return code;
}

}  // namespace

int main(int argc, char** argv) {
  // First of all, so SIGINT/SIGTERM at any point of start-up (the configuration, the camera
  // opening) end the run cleanly instead of killing it.
  installSignalHandlers();
  return flyvo::app::runMain("flyvo", argc, argv, runTool);
}
