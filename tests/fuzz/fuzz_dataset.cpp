// libFuzzer harness for the dataset readers (hal/replay): openDataset() on a folder whose text
// files come from the input. The first byte picks the layout (its value modulo 6: EuRoC, TUM
// RGB-D, TUM monoVO, KITTI, image list, UZH VAMR); the rest is that layout's files, separated
// by "%%" lines, in the order of kLayouts below. Each layout's folder also holds one small
// image under the name its seeds list, so the readers get past the frame list to the
// calibration-against-image check; any other listed image is missing, which is a warning.

#include <array>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <string>
#include <vector>

#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>

#include "flyvo/hal/replay/dataset.h"
#include "fuzz_input.h"

namespace {

using flyvo::fuzz::fs::path;

struct Layout {
  const char* folder;
  std::vector<const char*> files;  // written from the input's parts, in this order
  const char* image;               // the one image that exists
};

const std::array<Layout, 6>& layouts() {
  static const std::array<Layout, 6> kLayouts{{
      {"euroc",
       {"mav0/cam0/data.csv", "mav0/cam0/sensor.yaml", "mav0/state_groundtruth_estimate0/data.csv"},
       "mav0/cam0/data/a.png"},
      {"tum", {"rgb.txt", "camera.yaml", "groundtruth.txt"}, "rgb/a.png"},
      {"tummono", {"times.txt", "camera.txt", "groundtruthSync.txt"}, "images/00000.png"},
      {"kitti", {"times.txt", "calib.txt", "poses/kitti.txt"}, "image_0/000000.png"},
      {"list", {"list.txt", "camera.yaml"}, "a.png"},
      {"vamr", {"K.txt", "D.txt", "poses.txt"}, "images/img_0001.jpg"},
  }};
  return kLayouts;
}

// Writes each layout's image once per process: 32x24 grey, the size the seeds' calibrations give.
void writeImages() {
  const cv::Mat image(24, 32, CV_8UC1, cv::Scalar(128));
  for (const Layout& layout : layouts()) {
    const path file = flyvo::fuzz::scratchDir() / layout.folder / layout.image;
    flyvo::fuzz::fs::create_directories(file.parent_path());
    if (!cv::imwrite(file.string(), image)) std::abort();
  }
}

}  // namespace

extern "C" int LLVMFuzzerInitialize(int*, char***) {
  writeImages();
  return 0;
}

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  if (size == 0) return 0;
  const Layout& layout = layouts()[data[0] % layouts().size()];
  const std::vector<std::string_view> parts = flyvo::fuzz::splitInput(data + 1, size - 1, layout.files.size());
  const path root = flyvo::fuzz::scratchDir() / layout.folder;
  for (std::size_t i = 0; i < layout.files.size(); ++i) flyvo::fuzz::writePart(parts, i, root / layout.files[i]);

  const std::string target = layout.files[0] == std::string("list.txt") ? (root / "list.txt").string() : root.string();
  flyvo::Result<flyvo::hal::Dataset> dataset = flyvo::hal::openDataset(target);
  if (std::getenv("FLYVO_FUZZ_VERBOSE") != nullptr) {  // for writing seeds: what the reader said
    std::fprintf(stderr, "%s\n", dataset ? "accepted" : dataset.status().message().c_str());
  }
  if (!dataset) {
    if (dataset.status().message().empty()) std::abort();  // every error names what was wrong
    return 0;
  }
  // What a replay does next: the frame list is ordered and each frame's ground truth is found.
  const flyvo::hal::Dataset& d = *dataset;
  for (std::size_t i = 1; i < d.frames.size(); ++i) {
    if (d.frames[i].t_ns <= d.frames[i - 1].t_ns) std::abort();
  }
  for (std::size_t i = 0; i < d.frames.size(); ++i) (void)flyvo::hal::groundTruthIndex(d, i);
  flyvo::Image8 frame;
  (void)flyvo::hal::loadFrame(d, 0, &frame);
  return 0;
}
