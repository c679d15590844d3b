// libFuzzer harness for the YAML configuration (src/config/yaml through the application's
// schema, src/app/flyvo/config): parseConfig() on the input as a document. A document that is
// accepted must print (formatConfig, formatReplayConfig) as YAML that parseConfig() accepts
// again, as `flyvo --print-config` promises.

#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <string>

#include "config.h"
#include "fuzz_input.h"

// Files a document may name (the seeds do): a camera calibration and a dataset folder.
extern "C" int LLVMFuzzerInitialize(int*, char***) {
  flyvo::fuzz::writeFile(flyvo::fuzz::scratchDir() / "camera.yaml",
                         "width: 752\nheight: 480\ncamera_model: pinhole\ndistortion_model: none\n"
                         "intrinsics: [458.6, 457.3, 367.2, 248.4]\n");
  flyvo::fuzz::fs::create_directories(flyvo::fuzz::scratchDir() / "dataset");
  return 0;
}

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string text(reinterpret_cast<const char*>(data), size);
  // The document's folder anchors relative paths: the scratch folder, with the files above.
  const std::string path = (flyvo::fuzz::scratchDir() / "config.yaml").string();
  flyvo::app::LoadOptions options;
  options.env = {{"FLYVO_DATA_DIR", flyvo::fuzz::scratchDir().string()}};
  flyvo::Result<flyvo::app::AppConfig> config = flyvo::app::parseConfig(text, path, options);
  if (std::getenv("FLYVO_FUZZ_VERBOSE") != nullptr) {  // for writing seeds: what the reader said
    std::fprintf(stderr, "%s\n", config ? "accepted" : config.status().message().c_str());
  }
  if (!config) {
    if (config.status().message().empty()) std::abort();  // every error names what was wrong
    return 0;
  }
  const std::string printed = flyvo::app::formatConfig(*config);
  if (!flyvo::app::parseConfig(printed, path, options)) std::abort();
  (void)flyvo::app::formatReplayConfig(*config);
  return 0;
}
