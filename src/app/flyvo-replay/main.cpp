// flyvo-replay: runs the tracker over a recorded dataset, single-threaded and free-running,
// writes the trajectory and, with ground truth, scores it.
//
// Distorted cameras are handled inside the tracker (it tracks on the raw image, or with
// tracker.resample_to_pinhole resamples to a pinhole image); the app hands it the dataset's
// frames and calibration as they are.

#include <cstdio>
#include <string>

#include "args.h"
#include "cli.h"
#include "config.h"
#include "session.h"

namespace {

int fail(const std::string& message) {
  std::fprintf(stderr, "flyvo-replay: %s\n", message.c_str());
  return 2;
}

// The sections of flyvo's configuration a replay uses, from --config (or the defaults) and
// the flags that override them.
flyvo::Result<flyvo::app::AppConfig> loadSettings(const flyvo::app::ReplayArgs& args) {
  flyvo::app::AppConfig config;
  config.path = "(defaults)";
  if (!args.config_path.empty()) {
    auto loaded = flyvo::app::loadConfig(args.config_path);
    if (!loaded && loaded.status().message().find("(top level): expected a map") != std::string::npos) {
      return flyvo::Status(loaded.status().code(),
                           loaded.status().message() +
                               " (--config takes flyvo's YAML configuration, 'key value' lines no longer: "
                               "pyramid_levels 4 is now 'tracker: {pyramid_levels: 4}')");
    }
    if (!loaded) return loaded.status();
    config = std::move(*loaded);
  }
  std::string& vocabulary = config.pipeline.vocabulary_path;
  if (!args.vocabulary.empty()) {
    vocabulary = args.vocabulary;
  } else if (vocabulary.empty()) {
    vocabulary = FLYVO_DEFAULT_VOCAB;
  }
  return config;
}

}  // namespace

namespace {

int runTool(int argc, char** argv) {
  flyvo::app::ReplayArgs args;
  if (flyvo::Status s = flyvo::app::parseReplayArgs(argc, argv, &args); !s) return fail(s.message());
  if (args.help) {
    std::fputs(flyvo::app::kReplayUsage, stdout);
    return 0;
  }
  auto config = loadSettings(args);
  if (!config) return fail(config.status().message());
  if (args.print_config) {
    std::fputs(flyvo::app::formatReplayConfig(*config).c_str(), stdout);
    return 0;
  }
  flyvo::app::ReplaySettings settings;
  settings.odometry = config->pipeline.odometry;
  settings.relocaliser = config->pipeline.relocaliser;
  settings.vocabulary = config->pipeline.vocabulary_path;
  settings.loop_closure = config->pipeline.loop_closure;

  flyvo::app::ReplaySession session;
  if (flyvo::Status s = flyvo::app::setUpReplay(args, settings, &session); !s) return fail(s.message());
  const flyvo::app::ReplayStats stats = flyvo::app::runReplay(session, args);
  if (flyvo::Status s = flyvo::app::writeReplayReport(session, args, stats); !s) return fail(s.message());
  return stats.exit_code;
}

}  // namespace

int main(int argc, char** argv) { return flyvo::app::runMain("flyvo-replay", argc, argv, runTool); }
