#pragma once
// flyvo-replay's command line.

#include <string>
#include <vector>

#include "flyvo/core/status.h"

namespace flyvo::app {

extern const char* const kReplayUsage;

// Kidnap trial: frames from t0_s to t0_s + duration_s after the first frame are black.
struct Blackout {
  double t0_s = 0.0;
  double duration_s = 0.0;
};

struct ReplayArgs {
  std::string dataset;
  std::string out_dir;
  std::string groundtruth;
  std::string config_path;
  std::string depth_source = "none";
  std::string vocabulary;  // empty: the config's, else the shipped one
  std::vector<Blackout> blackouts;
  long long max_frames = 0;
  long long first_frame = 0;   // dataset index of the first frame replayed
  long long frame_stride = 1;  // replay every n-th frame from first_frame
  bool verbose = false;
  bool print_config = false;
  bool help = false;

  bool groundTruthDepth() const { return depth_source == "groundtruth"; }
};

// The message of a bad command line is what flyvo-replay prints after its name.
Status parseReplayArgs(int argc, char** argv, ReplayArgs* args);

}  // namespace flyvo::app
