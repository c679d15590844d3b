// flyvo-capture: lists cameras and their formats, and records a sequence from a live camera
// (V4L2 or Aravis) into an EuRoC/ASL folder with timestamps and a calibration file.
//
// Recording runs on two threads. The camera thread dequeues a frame, copies it into one of a
// fixed pool of slots, hands the slot index to the writer through an SPSC ring and requeues
// the camera buffer at once, so PNG encoding never holds a camera buffer. When the writer
// falls behind and no slot is free, the frame is dropped and counted.

#include <signal.h>
#include <sys/stat.h>

#include <atomic>
#include <cstdio>
#include <cstring>
#include <memory>
#include <string>
#include <string_view>
#include <thread>
#include <vector>

#include "cli.h"
#include "flyvo/camera/calibration.h"
#include "flyvo/core/clock.h"
#include "flyvo/core/image.h"
#include "flyvo/core/spsc_ring.h"
#include "flyvo/hal/camera.h"
#include "flyvo/hal/v4l2/v4l2_camera.h"
#include "flyvo/io/euroc_writer.h"
#include "flyvo/io/text_parse.h"
#ifdef FLYVO_CAPTURE_WITH_ARAVIS
#include "flyvo/hal/aravis/aravis_camera.h"
#endif

namespace {

constexpr const char* kUsage =
    "usage: flyvo-capture list [--aravis]\n"
    "       flyvo-capture record --backend B --device D --out DIR (--calib FILE | --uncalibrated) [options]\n"
    "\n"
    "list      V4L2 nodes /dev/video0..63 with driver, card and formats; with --aravis also the\n"
    "          GigE/USB3 Vision cameras Aravis finds (GigE discovery broadcasts on every\n"
    "          interface, hence opt-in) with their pixel formats.\n"
    "record    records frames into DIR/mav0/cam0 (data.csv, data/<t_ns>.png, sensor.yaml).\n"
    "\n"
    "  --backend B        v4l2, aravis, or aravis-fake (Aravis's in-process fake camera)\n"
    "  --device D         V4L2 node (/dev/video0) or Aravis id / IP address (default: first)\n"
    "  --out DIR          output folder, created if missing\n"
    "  --calib FILE       flyvo camera YAML or EuRoC sensor.yaml; its size must match the stream\n"
    "  --uncalibrated     write nominal pinhole intrinsics (f = width, centred), flagged as such\n"
    "  --frames N         frames to record (default 300); Ctrl-C stops early\n"
    "  --width W --height H   stream size (default 752x480)\n"
    "  --fps F            frame rate (default 70)\n"
    "  --exposure-us E    exposure (default: the camera's)\n"
    "  --gain-db G        gain (default: the camera's)\n"
    "  --buffers N        camera buffers (default 8)\n"
    "  --slots N          frames the writer may lag behind (default 64)\n"
    "  --help             this text\n"
    "\n"
    "Exit status: 0 success, 1 camera or file error, 2 bad command line.\n";

volatile sig_atomic_t g_stop = 0;
void onSignal(int) { g_stop = 1; }

int usageError(const std::string& message) {
  std::fprintf(stderr, "flyvo-capture: %s\n(run flyvo-capture --help for the options)\n", message.c_str());
  return 2;
}

struct Args {
  std::string backend;
  std::string device;
  std::string out;
  std::string calib;
  bool uncalibrated = false;
  std::int64_t frames = 300;
  std::int64_t slots = 64;
  flyvo::hal::StreamConfig stream;
};

int parseRecordArgs(int argc, char** argv, Args* args) {
  args->stream.buffer_count = 8;
  for (int i = 2; i < argc; ++i) {
    const std::string_view flag = argv[i];
    if (flag == "--uncalibrated") {
      args->uncalibrated = true;
      continue;
    }
    if (i + 1 >= argc) return usageError(std::string(flag) + " needs a value");
    const std::string value = argv[++i];
    std::int64_t n = 0;
    double x = 0.0;
    auto badNumber = [&](const char* what) {
      return usageError(std::string(flag) + " wants " + what + ", got '" + value + "'");
    };
    if (flyvo::app::setTextFlag(flag, value,
                                {{"--backend", &args->backend},
                                 {"--device", &args->device},
                                 {"--out", &args->out},
                                 {"--calib", &args->calib}})) {
      continue;
    }
    if (flag == "--frames") {
      if (!flyvo::io::parseInt64(value, &n) || n < 1 || n > 100'000'000) return badNumber("a count >= 1");
      args->frames = n;
    } else if (flag == "--slots") {
      if (!flyvo::io::parseInt64(value, &n) || n < 2 || n > 4096) return badNumber("a count in 2..4096");
      args->slots = n;
    } else if (flag == "--width" || flag == "--height" || flag == "--buffers") {
      if (!flyvo::io::parseInt64(value, &n) || n < 1 || n > 65536) return badNumber("a positive integer");
      (flag == "--width"    ? args->stream.width
       : flag == "--height" ? args->stream.height
                            : args->stream.buffer_count) = static_cast<int>(n);
    } else if (flag == "--fps") {
      if (!flyvo::io::parseDouble(value, &x) || !(x > 0.0) || x > 10000.0) return badNumber("a rate in Hz > 0");
      args->stream.fps = x;
    } else if (flag == "--exposure-us") {
      if (!flyvo::io::parseDouble(value, &x) || !(x > 0.0)) return badNumber("microseconds > 0");
      args->stream.exposure_us = x;
    } else if (flag == "--gain-db") {
      if (!flyvo::io::parseDouble(value, &x) || !(x >= 0.0)) return badNumber("dB >= 0");
      args->stream.gain_db = x;
    } else {
      return usageError("unknown option " + std::string(flag));
    }
  }
  if (args->backend.empty()) return usageError("record needs --backend");
  if (args->out.empty()) return usageError("record needs --out");
  if (args->calib.empty() == !args->uncalibrated)
    return usageError("record needs exactly one of --calib and --uncalibrated");
  if (args->backend == "v4l2" && args->device.empty()) args->device = "/dev/video0";
  return 0;
}

std::unique_ptr<flyvo::hal::Camera> makeCamera(const Args& args, std::string* error) {
  if (args.backend == "v4l2") {
    flyvo::hal::V4l2Options o;
    o.device_path = args.device;
    return std::make_unique<flyvo::hal::V4l2Camera>(o);
  }
#ifdef FLYVO_CAPTURE_WITH_ARAVIS
  if (args.backend == "aravis" || args.backend == "aravis-fake") {
    flyvo::hal::AravisOptions o;
    o.device = args.device;
    o.in_process_fake = args.backend == "aravis-fake";
    return std::make_unique<flyvo::hal::AravisCamera>(o);
  }
#endif
  *error = "unknown or unavailable backend '" + args.backend + "' (built with: v4l2" +
#ifdef FLYVO_CAPTURE_WITH_ARAVIS
           ", aravis, aravis-fake" +
#endif
           std::string(")");
  return nullptr;
}

flyvo::Result<flyvo::CameraCalibration> loadCalibration(const std::string& path) {
  // flyvo's camera YAML first, then EuRoC's sensor.yaml; when neither parses, say why for both.
  auto own = flyvo::loadCameraYaml(path);
  if (own) return own;
  auto euroc = flyvo::loadEurocSensorYaml(path);
  if (euroc) return euroc;
  return flyvo::Status(own.status().code(), "not a flyvo camera YAML (" + own.status().message() +
                                                ") nor an EuRoC sensor.yaml (" + euroc.status().message() + ")");
}

// Configures the stream and prints what the camera agreed to; false after printing why not.
bool configureStream(flyvo::hal::Camera& camera, const Args& args, flyvo::hal::StreamConfig* config) {
  *config = args.stream;
  config->deliver_gray8 = true;
  const flyvo::hal::ConfigResult cr = camera.configure(*config);
  if (cr.status == flyvo::hal::ConfigStatus::kInvalid) {
    std::fprintf(stderr, "flyvo-capture: %s camera '%s': %s\n", camera.backendName(), args.device.c_str(),
                 cr.message.c_str());
    return false;
  }
  if (cr.status == flyvo::hal::ConfigStatus::kAdjusted) std::printf("adjusted: %s\n", cr.message.c_str());
  const std::string exposure = config->exposure_us > 0.0 ? std::to_string(config->exposure_us) + " us" : "camera's";
  const std::string gain = config->gain_db >= 0.0 ? std::to_string(config->gain_db) : "camera's";
  std::printf("stream: %s %dx%d %s at %.3f Hz, %d buffers, exposure %s, gain %s\n", camera.backendName(), config->width,
              config->height, flyvo::hal::pixelFormatName(config->format), config->fps, config->buffer_count,
              exposure.c_str(), gain.c_str());
  return true;
}

// The calibration written beside the frames (nominal intrinsics with --uncalibrated), and the
// folder's comment line; false after printing why not.
bool recordingCalibration(const flyvo::hal::Camera& camera, const Args& args, const flyvo::hal::StreamConfig& config,
                          flyvo::CameraCalibration* calib, std::string* comment) {
  *comment = "flyvo-capture " + std::string(camera.backendName()) + " " +
             (args.device.empty() ? std::string(args.backend) : args.device);
  if (args.uncalibrated) {
    calib->camera.width = config.width;
    calib->camera.height = config.height;
    calib->camera.fx = calib->camera.fy = config.width;
    calib->camera.cx = 0.5 * config.width;
    calib->camera.cy = 0.5 * config.height;
    *comment += " UNCALIBRATED nominal intrinsics";
    return true;
  }
  auto loaded = loadCalibration(args.calib);
  if (!loaded) {
    std::fprintf(stderr, "flyvo-capture: %s\n", loaded.status().toString().c_str());
    return false;
  }
  *calib = *loaded;
  const flyvo::Status size_ok = flyvo::checkImageSize(calib->camera, config.width, config.height,
                                                      "camera " + (args.device.empty() ? args.backend : args.device));
  if (!size_ok) {
    std::fprintf(stderr, "flyvo-capture: calibration %s: %s\n", args.calib.c_str(), size_ok.toString().c_str());
    return false;
  }
  return true;
}

struct Slot {
  flyvo::Image8 image;
  std::int64_t t_ns = 0;
};

// The writer thread and the slots it shares with the capture loop, all sized before the first
// frame: the loop takes a free slot, copies a frame in and hands it over; the thread writes it
// to the EuRoC folder and frees it. A full disk ends the recording, never the process.
class SlotWriter {
 public:
  SlotWriter(flyvo::io::EurocWriter& writer, std::size_t n_slots, int width, int height)
      : writer_(writer), slots_(n_slots), filled_(n_slots + 1), free_(n_slots) {
    for (auto& s : slots_) s.image.resize(width, height);
    for (std::uint32_t i = 0; i < n_slots; ++i) (void)free_.try_push(i);  // sized for every slot
    thread_ = std::thread([this] { run(); });
  }
  ~SlotWriter() { finish(); }

  // A free slot for the next frame, or nullptr when the writer is behind (the frame is dropped).
  Slot* acquire(std::uint32_t* index) { return free_.try_pop(*index) ? &slots_[*index] : nullptr; }
  void hand(std::uint32_t index) { push(filled_, index); }
  // Ends the thread after the frames handed so far are written.
  void finish() {
    if (!thread_.joinable()) return;
    push(filled_, kEnd);
    thread_.join();
  }
  bool failed() const { return failed_.load(); }
  const flyvo::Status& status() const { return status_; }

 private:
  static constexpr std::uint32_t kEnd = UINT32_MAX;
  static constexpr std::int64_t kRingRetryNs = 1'000'000;  // wait before retrying a full or empty ring

  static void push(flyvo::DynamicSpscRing<std::uint32_t>& ring, std::uint32_t index) {
    while (!ring.try_push(index)) flyvo::sleepForNs(kRingRetryNs);
  }

  void run() {
    for (;;) {
      std::uint32_t index = 0;
      if (!filled_.try_pop(index)) {
        flyvo::sleepForNs(kRingRetryNs);
        continue;
      }
      if (index == kEnd) return;
      Slot& s = slots_[index];
      if (!failed_.load()) {
        flyvo::Status st = writer_.addFrame(s.t_ns, s.image.view().asConst());
        if (!st) {
          status_ = st;
          failed_.store(true);
        }
      }
      push(free_, index);
    }
  }

  flyvo::io::EurocWriter& writer_;
  std::vector<Slot> slots_;
  flyvo::DynamicSpscRing<std::uint32_t> filled_;  // + the end token
  flyvo::DynamicSpscRing<std::uint32_t> free_;
  std::atomic<bool> failed_{false};
  flyvo::Status status_;
  std::thread thread_;
};

struct CaptureCounts {
  std::int64_t recorded = 0, writer_drops = 0;
  std::uint64_t camera_drops = 0;
  std::int64_t first_t_ns = 0, last_t_ns = 0;
};

// Dequeues frames into the writer's slots until enough are recorded, a signal arrives or the
// writer fails; 0, or 1 when the camera failed for good.
int captureLoop(flyvo::hal::Camera& camera, const Args& args, const flyvo::hal::StreamConfig& config, SlotWriter& out,
                CaptureCounts* n) {
  std::int64_t timeouts = 0;
  while (n->recorded < args.frames && !g_stop && !out.failed()) {
    flyvo::hal::FrameView frame;
    const flyvo::hal::DequeueResult d = camera.dequeue(1'000'000'000, &frame);
    if (d == flyvo::hal::DequeueResult::kTimeout) {
      if (++timeouts % 5 == 0)
        std::fprintf(stderr, "flyvo-capture: no frame for %lld s\n", static_cast<long long>(timeouts));
      continue;
    }
    if (d == flyvo::hal::DequeueResult::kDisconnected) {
      std::fprintf(stderr, "flyvo-capture: %s\n", camera.lastError().toString().c_str());
      continue;  // the backend reopens the camera on its own
    }
    if (d != flyvo::hal::DequeueResult::kFrame) {
      std::fprintf(stderr, "flyvo-capture: %s\n", camera.lastError().toString().c_str());
      return 1;
    }
    timeouts = 0;
    n->camera_drops += frame.meta.dropped_before;
    std::uint32_t index = 0;
    Slot* s = frame.gray8.empty() ? nullptr : out.acquire(&index);
    if (s == nullptr) {
      ++n->writer_drops;
    } else {
      for (int y = 0; y < config.height; ++y) {
        std::memcpy(s->image.data() + static_cast<std::ptrdiff_t>(y) * config.width, frame.gray8.row(y),
                    static_cast<std::size_t>(config.width));
      }
      s->t_ns = frame.meta.t_ns;
      if (n->recorded == 0) n->first_t_ns = s->t_ns;
      n->last_t_ns = s->t_ns;
      ++n->recorded;
      out.hand(index);
    }
    camera.requeue(frame);
  }
  return 0;
}

int record(int argc, char** argv) {
  Args args;
  if (const int rc = parseRecordArgs(argc, argv, &args); rc != 0) return rc;
  std::string error;
  std::unique_ptr<flyvo::hal::Camera> camera = makeCamera(args, &error);
  if (!camera) return usageError(error);
  flyvo::hal::StreamConfig config;
  if (!configureStream(*camera, args, &config)) return 1;
  flyvo::CameraCalibration calib;
  std::string comment;
  if (!recordingCalibration(*camera, args, config, &calib, &comment)) return 1;

  flyvo::io::EurocWriter writer;
  flyvo::io::EurocWriterOptions wo;
  wo.root = args.out;
  wo.camera = calib.camera;
  wo.T_imu_cam = calib.T_imu_cam;
  wo.rate_hz = config.fps > 0.0 ? config.fps : 20.0;
  wo.comment = comment;
  if (flyvo::Status s = writer.open(wo); !s) {
    std::fprintf(stderr, "flyvo-capture: %s\n", s.toString().c_str());
    return 1;
  }

  SlotWriter out(writer, static_cast<std::size_t>(args.slots), config.width, config.height);
  signal(SIGINT, onSignal);
  signal(SIGTERM, onSignal);
  if (flyvo::Status s = camera->start(); !s) {
    std::fprintf(stderr, "flyvo-capture: %s\n", s.toString().c_str());
    return 1;
  }
  CaptureCounts n;
  int rc = captureLoop(*camera, args, config, out, &n);
  camera->stop();
  out.finish();
  if (out.failed()) {
    std::fprintf(stderr, "flyvo-capture: writing %s failed: %s\n", args.out.c_str(), out.status().toString().c_str());
    rc = 1;
  }
  if (flyvo::Status s = writer.close(); !s) {
    std::fprintf(stderr, "flyvo-capture: %s\n", s.toString().c_str());
    rc = 1;
  }
  const double seconds = static_cast<double>(n.last_t_ns - n.first_t_ns) * 1e-9;
  std::printf("recorded %lld frames into %s (%.2f Hz), camera drops %llu, writer drops %lld\n",
              static_cast<long long>(n.recorded), writer.cameraFolder().c_str(),
              n.recorded > 1 && seconds > 0.0 ? static_cast<double>(n.recorded - 1) / seconds : 0.0,
              static_cast<unsigned long long>(n.camera_drops), static_cast<long long>(n.writer_drops));
  return rc;
}

int list(int argc, char** argv) {
  bool with_aravis = false;
  for (int i = 2; i < argc; ++i) {
    if (std::string_view(argv[i]) == "--aravis") {
      with_aravis = true;
    } else {
      return usageError(std::string("unknown option for list: ") + argv[i]);
    }
  }
  int found = 0;
  for (int n = 0; n < 64; ++n) {
    const std::string path = "/dev/video" + std::to_string(n);
    struct stat st {};
    if (stat(path.c_str(), &st) != 0) continue;
    flyvo::hal::V4l2Options o;
    o.device_path = path;
    flyvo::hal::V4l2Camera cam(o);
    if (flyvo::Status s = cam.open(); !s) {
      std::printf("v4l2 %s: %s\n", path.c_str(), s.toString().c_str());
      continue;
    }
    ++found;
    std::printf("v4l2 %s: %s (%s)\n", path.c_str(), cam.cardName().c_str(), cam.driverName().c_str());
    auto formats = cam.listFormats();
    if (!formats) continue;
    for (const auto& f : *formats) {
      std::printf("    %-4s %s%s\n", f.fourcc_text.c_str(), f.description.c_str(),
                  f.supported ? "" : "  (not handled)");
    }
  }
  if (found == 0) std::printf("v4l2: no capture node under /dev/video*\n");
#ifdef FLYVO_CAPTURE_WITH_ARAVIS
  if (with_aravis) {
    auto devices = flyvo::hal::AravisCamera::listDevices();
    if (!devices || devices->empty()) std::printf("aravis: no camera found\n");
    for (const auto& d : devices ? *devices : std::vector<flyvo::hal::AravisDeviceInfo>{}) {
      std::printf("aravis %s: %s %s, serial %s, %s %s\n", d.id.c_str(), d.vendor.c_str(), d.model.c_str(),
                  d.serial.c_str(), d.protocol.c_str(), d.address.c_str());
      flyvo::hal::AravisOptions o;
      o.device = d.id;
      flyvo::hal::AravisCamera cam(o);
      if (flyvo::Status s = cam.open(); !s) {
        std::printf("    %s\n", s.toString().c_str());
        continue;
      }
      std::string formats;
      for (const auto& f : cam.pixelFormats()) formats += " " + f;
      std::printf("    pixel formats:%s\n", formats.c_str());
    }
  }
#else
  if (with_aravis) std::printf("aravis: not built (aravis-0.8 missing at configure time)\n");
#endif
  return 0;
}

}  // namespace

namespace {

int runTool(int argc, char** argv) {
  if (argc < 2 || std::string_view(argv[1]) == "--help" || std::string_view(argv[1]) == "-h") {
    std::fputs(kUsage, argc < 2 ? stderr : stdout);
    return argc < 2 ? 2 : 0;
  }
  const std::string_view command = argv[1];
  for (int i = 2; i < argc; ++i) {
    if (std::string_view(argv[i]) == "--help") {
      std::fputs(kUsage, stdout);
      return 0;
    }
  }
  if (command == "list") return list(argc, argv);
  if (command == "record") return record(argc, argv);
  return usageError("unknown command '" + std::string(command) + "'");
}

}  // namespace

int main(int argc, char** argv) { return flyvo::app::runMain("flyvo-capture", argc, argv, runTool); }
