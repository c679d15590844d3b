#include "args.h"

#include <cstdlib>
#include <sstream>
#include <utility>

namespace flyvo::app {

const char* const kReplayUsage =
    "usage: flyvo-replay --dataset DIR --out OUT [options]\n"
    "  --dataset DIR          EuRoC/ASL, TUM, KITTI, UZH-VAMR folder or an image list\n"
    "  --out OUT              output folder (created): trajectory.tum, metrics.json, errors.csv,\n"
    "                         trajectory.png, relocalisations.csv, loops.csv,\n"
    "                         keyframes_optimised.tum; an earlier run's files of these\n"
    "                         names are removed first, other files are left\n"
    "  --groundtruth FILE     ground truth overriding the dataset's\n"
    "  --config F.yaml        the YAML configuration flyvo reads: flyvo-replay uses its sections\n"
    "                         tracker (with tracker.depth_filter), initializer, odometry and\n"
    "                         relocalisation; camera, pipeline, threads and outputs are checked as\n"
    "                         flyvo checks them and then ignored (the flags below choose the\n"
    "                         dataset, the frames and the outputs)\n"
    "  --print-config         print the effective settings of those sections and exit\n"
    "  --max-frames N         stop after N frames (default: all)\n"
    "  --first-frame N        start at the dataset's frame N (0-based; default 0)\n"
    "  --frame-stride N       replay every N-th frame from there (default 1)\n"
    "  --vocabulary FILE      BoW vocabulary for relocalisation after a loss (default: the config's\n"
    "                         relocalisation.vocabulary, else the shipped\n"
    "                         data/vocab/flyvo_terrain_k10l5.bin); 'none' turns relocalisation off\n"
    "  --blackout T:D[,T:D]   kidnap trials: frames from T to T+D seconds after the first frame are\n"
    "                         replaced by black ones; each recovery is written to relocalisations.csv\n"
    "  --depth-source S       none (default: monocular; the two-view initialiser builds the\n"
    "                         first map) or groundtruth (map points from mav0/depth0, which\n"
    "                         is NOT monocular VO)\n"
    "  --verbose              one line per frame on stderr (state, matches, inliers, alignment)\n";

namespace {

Status parseBlackouts(const std::string& text, std::vector<Blackout>* out) {
  std::stringstream ss(text);
  std::string item;
  while (std::getline(ss, item, ',')) {
    Blackout b;
    char colon = 0;
    std::istringstream is(item);
    if (!(is >> b.t0_s >> colon >> b.duration_s) || colon != ':' || !(is >> std::ws).eof() || b.t0_s < 0.0 ||
        !(b.duration_s > 0.0)) {
      return {Errc::kInvalid, "'" + item + "': expected START:DURATION in seconds (START >= 0, DURATION > 0)"};
    }
    out->push_back(b);
  }
  if (out->empty()) return {Errc::kInvalid, "no intervals in '" + text + "'"};
  return Status::ok();
}

Status bad(const std::string& message) { return {Errc::kInvalid, message}; }

// An option with a value.
Status setOption(const std::string& arg, const std::string& value, ReplayArgs* a) {
  static constexpr std::pair<const char*, std::string ReplayArgs::*> kText[] = {
      {"--dataset", &ReplayArgs::dataset},           {"--out", &ReplayArgs::out_dir},
      {"--groundtruth", &ReplayArgs::groundtruth},   {"--config", &ReplayArgs::config_path},
      {"--depth-source", &ReplayArgs::depth_source}, {"--vocabulary", &ReplayArgs::vocabulary}};
  for (const auto& [name, field] : kText) {
    if (arg == name) {
      a->*field = value;
      return Status::ok();
    }
  }
  if (arg == "--blackout") {
    if (Status s = parseBlackouts(value, &a->blackouts); !s) return bad("--blackout: " + s.message());
    return Status::ok();
  }
  static constexpr std::pair<const char*, long long ReplayArgs::*> kCounts[] = {
      {"--max-frames", &ReplayArgs::max_frames},
      {"--first-frame", &ReplayArgs::first_frame},
      {"--frame-stride", &ReplayArgs::frame_stride}};
  for (const auto& [name, field] : kCounts) {
    if (arg != name) continue;
    const bool zero_ok = arg == "--first-frame";
    char* end = nullptr;
    a->*field = std::strtoll(value.c_str(), &end, 10);
    if (value.empty() || *end != '\0' || a->*field < (zero_ok ? 0 : 1)) {
      return bad(arg + " '" + value + "': expected a " + (zero_ok ? "non-negative" : "positive") + " integer");
    }
    return Status::ok();
  }
  return bad("unknown option " + arg + "\n" + kReplayUsage);
}

}  // namespace

Status parseReplayArgs(int argc, char** argv, ReplayArgs* a) {
  for (int i = 1; i < argc; ++i) {
    const std::string arg = argv[i];
    if (arg == "-h" || arg == "--help") {
      a->help = true;
      return Status::ok();
    }
    if (arg == "--verbose" || arg == "--print-config") {
      (arg == "--verbose" ? a->verbose : a->print_config) = true;
      continue;
    }
    if (i + 1 >= argc) return bad("option " + arg + " needs a value\n" + kReplayUsage);
    if (Status s = setOption(arg, argv[++i], a); !s) return s;
  }
  if (a->print_config) return Status::ok();
  if (a->dataset.empty()) return bad(std::string("--dataset is required\n") + kReplayUsage);
  if (a->out_dir.empty()) return bad(std::string("--out is required\n") + kReplayUsage);
  if (a->depth_source != "none" && a->depth_source != "groundtruth") {
    return bad("--depth-source '" + a->depth_source + "': expected 'none' or 'groundtruth'");
  }
  return Status::ok();
}

}  // namespace flyvo::app
