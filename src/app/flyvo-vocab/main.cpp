// flyvo-vocab: trains a bag-of-words vocabulary tree from images, and prints a vocabulary's
// header and statistics.
//
//   flyvo-vocab train --images DIR|LIST [--max-images N] [--k 10] [--levels 5]
//                     [--features 1000] [--seed 1] [--iterations 10] --out voc.bin
//   flyvo-vocab info voc.bin

#include <algorithm>
#include <cctype>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <limits>
#include <memory>
#include <string>
#include <string_view>
#include <vector>

#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>

#include "cli.h"
#include "flyvo/core/file.h"
#include "flyvo/io/text_parse.h"
#include "flyvo/reloc/orb.h"
#include "flyvo/reloc/vocabulary.h"

namespace {

namespace fs = std::filesystem;
using flyvo::Result;
using flyvo::Status;

constexpr const char* kUsage =
    "usage:\n"
    "  flyvo-vocab train --images DIR|LIST --out FILE [options]\n"
    "    --images DIR|LIST  a folder of PNG/JPEG images (not recursive, sorted by name), or a text\n"
    "                       file with one image path per line (relative paths are relative to it)\n"
    "    --out FILE         vocabulary file to write\n"
    "    --max-images N     use at most N images, evenly spaced over the list (default: all)\n"
    "    --k K              branching factor (default 10)\n"
    "    --levels L         depth (default 5)\n"
    "    --features N       ORB features per image (default 1000)\n"
    "    --seed S           k-means++ seed (default 1)\n"
    "    --iterations N     k-majority iterations per node (default 10)\n"
    "  flyvo-vocab info FILE\n";

int fail(const std::string& message) { return flyvo::app::fail("flyvo-vocab", message); }

bool parseLong(const std::string& s, long long lo, long long hi, long long* out) {
  if (s.empty()) return false;
  char* end = nullptr;
  const long long v = std::strtoll(s.c_str(), &end, 10);
  if (*end != '\0' || v < lo || v > hi) return false;
  *out = v;
  return true;
}

bool isImageName(const fs::path& p) {
  std::string ext = p.extension().string();
  std::transform(ext.begin(), ext.end(), ext.begin(),
                 [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  return ext == ".png" || ext == ".jpg" || ext == ".jpeg";
}

Result<std::vector<std::string>> listImages(const std::string& source) {
  std::error_code ec;
  std::vector<std::string> out;
  if (fs::is_directory(source, ec)) {
    for (const fs::directory_entry& e : fs::directory_iterator(source, ec)) {
      if (e.is_regular_file() && isImageName(e.path())) out.push_back(e.path().string());
    }
    if (ec) return Status(flyvo::Errc::kIo, source + ": cannot list folder: " + ec.message());
    std::sort(out.begin(), out.end());
    if (out.empty()) return Status(flyvo::Errc::kNotFound, source + ": no .png/.jpg/.jpeg images in this folder");
    return out;
  }
  if (Status s = flyvo::checkInputFile(source, "folder of images or an image list file", flyvo::io::kMaxTextFileBytes);
      !s) {
    return s;
  }
  std::ifstream f(source);
  if (!f) return Status(flyvo::Errc::kIo, source + ": cannot open the image list");
  const fs::path base = fs::path(source).parent_path();
  std::string line;
  int line_no = 0;
  while (std::getline(f, line)) {
    ++line_no;
    while (!line.empty() && (line.back() == '\r' || line.back() == ' ' || line.back() == '\t')) line.pop_back();
    if (line.empty() || line[0] == '#') continue;
    fs::path p(line);
    if (p.is_relative()) p = base / p;
    if (!isImageName(p))
      return Status(flyvo::Errc::kInvalid,
                    source + ":" + std::to_string(line_no) + ": '" + line + "' is not a .png/.jpg/.jpeg path");
    out.push_back(p.string());
  }
  if (out.empty()) return Status(flyvo::Errc::kInvalid, source + ": list holds no image paths");
  return out;
}

void printStats(const flyvo::reloc::VocabularyStats& s) {
  std::printf("k %d, L %d, nodes %d, words %d, leaf levels %d..%d\n", s.k, s.levels, s.nodes, s.words,
              s.shallowest_leaf_level, s.deepest_leaf_level);
  std::printf("trained on %d images, %lld descriptors; mean idf %.3f, %d words with idf 0\n", s.training_images,
              static_cast<long long>(s.training_descriptors), s.mean_weight, s.zero_weight_words);
}

int runInfo(int argc, char** argv) {
  if (argc != 3) return fail(std::string("info takes one file\n") + kUsage);
  auto voc = flyvo::reloc::Vocabulary::load(argv[2]);
  if (!voc) return fail(voc.status().toString());
  std::error_code ec;
  const auto bytes = fs::file_size(argv[2], ec);
  std::printf("%s: flyvo vocabulary v1, %llu bytes, checksum ok\n", argv[2], static_cast<unsigned long long>(bytes));
  printStats(voc->stats());
  return 0;
}

int runTrain(int argc, char** argv) {
  std::string images, out;
  long long max_images = 0, features = 1000, seed = 1, iterations = 10;
  flyvo::reloc::VocabularyTrainConfig tc;
  for (int i = 2; i < argc; ++i) {
    const std::string_view arg = argv[i];
    if (i + 1 >= argc) return fail(std::string(arg) + ": missing value\n" + kUsage);
    const std::string value = argv[++i];
    long long n = 0;
    if (arg == "--images") {
      images = value;
    } else if (arg == "--out") {
      out = value;
    } else if (arg == "--max-images") {
      if (!parseLong(value, 1, 10'000'000, &max_images))
        return fail("--max-images: '" + value + "' is not an integer >= 1");
    } else if (arg == "--k") {
      if (!parseLong(value, 2, 64, &n)) return fail("--k: '" + value + "' is not an integer in 2..64");
      tc.k = static_cast<int>(n);
    } else if (arg == "--levels") {
      if (!parseLong(value, 1, 8, &n)) return fail("--levels: '" + value + "' is not an integer in 1..8");
      tc.levels = static_cast<int>(n);
    } else if (arg == "--features") {
      if (!parseLong(value, 10, 100'000, &features))
        return fail("--features: '" + value + "' is not an integer in 10..100000");
    } else if (arg == "--seed") {
      if (!parseLong(value, 0, std::numeric_limits<long long>::max(), &seed))
        return fail("--seed: '" + value + "' is not an integer >= 0");
    } else if (arg == "--iterations") {
      if (!parseLong(value, 1, 1000, &iterations))
        return fail("--iterations: '" + value + "' is not an integer in 1..1000");
    } else {
      return fail("unknown option '" + std::string(arg) + "'\n" + kUsage);
    }
  }
  if (images.empty() || out.empty()) return fail(std::string("train needs --images and --out\n") + kUsage);
  tc.seed = static_cast<std::uint64_t>(seed);
  tc.max_iterations = static_cast<int>(iterations);

  auto list = listImages(images);
  if (!list) return fail(list.status().toString());
  std::vector<std::string> files = std::move(*list);
  if (max_images > 0 && static_cast<long long>(files.size()) > max_images) {
    // Evenly spaced, so a subsample still covers the whole flight.
    std::vector<std::string> picked;
    const std::size_t n = files.size();
    for (long long j = 0; j < max_images; ++j)
      picked.push_back(files[static_cast<std::size_t>(j) * n / static_cast<std::size_t>(max_images)]);
    files = std::move(picked);
  }

  using Clock = std::chrono::steady_clock;
  const auto t0 = Clock::now();
  std::vector<flyvo::reloc::OrbDescriptor> descs;
  std::vector<std::uint32_t> offsets{0};
  std::unique_ptr<flyvo::reloc::OrbExtractor> extractor;
  flyvo::reloc::OrbFeatures feats(static_cast<int>(features));
  for (const std::string& path : files) {
    if (Status s = flyvo::checkInputFile(path, "image file"); !s) return fail(s.toString());
    cv::Mat img;
    try {
      img = cv::imread(path, cv::IMREAD_GRAYSCALE);
    } catch (const cv::Exception& e) {
      return fail(path + ": cannot decode image: " + e.msg);
    }
    if (img.empty()) return fail(path + ": cannot read as an image");
    if (!extractor || extractor->config().width != img.cols || extractor->config().height != img.rows) {
      flyvo::reloc::OrbExtractorConfig oc;
      oc.max_features = static_cast<int>(features);
      oc.width = img.cols;
      oc.height = img.rows;
      auto e = flyvo::reloc::OrbExtractor::create(oc);
      if (!e) return fail(path + ": " + e.status().toString());
      extractor = std::move(*e);
    }
    const flyvo::ImageView8 view{img.ptr<std::uint8_t>(), img.cols, img.rows, static_cast<std::ptrdiff_t>(img.step[0])};
    if (Status s = extractor->extract(view, {}, &feats); !s) return fail(path + ": " + s.toString());
    descs.insert(descs.end(), feats.descriptors.begin(), feats.descriptors.end());
    offsets.push_back(static_cast<std::uint32_t>(descs.size()));
  }
  const auto t1 = Clock::now();
  auto voc = flyvo::reloc::Vocabulary::train(descs, offsets, tc);
  if (!voc) return fail(voc.status().toString());
  const auto t2 = Clock::now();
  if (Status s = voc->save(out); !s) return fail(s.toString());
  const double extract_s = std::chrono::duration<double>(t1 - t0).count();
  const double train_s = std::chrono::duration<double>(t2 - t1).count();
  std::error_code ec;
  std::printf("%zu images, %zu ORB descriptors: extraction %.2f s, training %.2f s\n", files.size(), descs.size(),
              extract_s, train_s);
  std::printf("wrote %s (%llu bytes)\n", out.c_str(), static_cast<unsigned long long>(fs::file_size(out, ec)));
  printStats(voc->stats());
  return 0;
}

}  // namespace

namespace {

int runTool(int argc, char** argv) {
  if (argc < 2) return fail(std::string("missing command\n") + kUsage);
  const std::string_view cmd = argv[1];
  if (flyvo::app::isHelp(cmd)) return flyvo::app::printUsage(kUsage);
  if (cmd == "train") return runTrain(argc, argv);
  if (cmd == "info") return runInfo(argc, argv);
  return fail("unknown command '" + std::string(cmd) + "'\n" + kUsage);
}

}  // namespace

int main(int argc, char** argv) { return flyvo::app::runMain("flyvo-vocab", argc, argv, runTool); }
