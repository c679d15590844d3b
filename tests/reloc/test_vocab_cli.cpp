// The flyvo-vocab binary: train on a few real frames, read the file back, reject bad input.

#include <gtest/gtest.h>

#include <unistd.h>
#include <array>
#include <cstdio>
#include <filesystem>
#include <string>

#include "binary_command.h"
#include "data.h"
#include "reloc_data_util.h"

namespace {

namespace fs = std::filesystem;

struct CliRun {
  int code = -1;
  std::string output;  // stdout and stderr
};

CliRun run(const std::string& args) {
  CliRun r;
  const std::string cmd = flyvo::testsupport::binaryCommand(FLYVO_VOCAB_EXE) + " " + args + " 2>&1";
  FILE* p = ::popen(cmd.c_str(), "r");
  if (p == nullptr) return r;
  std::array<char, 4096> buf{};
  while (std::fgets(buf.data(), static_cast<int>(buf.size()), p) != nullptr) r.output += buf.data();
  const int status = ::pclose(p);
  r.code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  return r;
}

TEST(VocabCli, TrainThenInfo) {
  FLYVO_REQUIRE_DATA("kitti_odometry_07_first160");
  const fs::path images = fs::path(flyvo::reloc::testing::dataDir()) / "kitti_odometry_07_first160" / "image_0";
  ASSERT_TRUE(fs::is_directory(images)) << images << ": set FLYVO_DATA_DIR";
  const std::string out = ::testing::TempDir() + "flyvo_vocab_cli_" + std::to_string(::getpid()) + ".bin";
  CliRun t = run("train --images " + images.string() + " --max-images 8 --k 6 --levels 3 --features 300 --out " + out);
  ASSERT_EQ(t.code, 0) << t.output;
  EXPECT_NE(t.output.find("8 images"), std::string::npos) << t.output;
  EXPECT_NE(t.output.find("k 6, L 3"), std::string::npos) << t.output;
  CliRun i = run("info " + out);
  ASSERT_EQ(i.code, 0) << i.output;
  EXPECT_NE(i.output.find("checksum ok"), std::string::npos) << i.output;
  EXPECT_NE(i.output.find("trained on 8 images"), std::string::npos) << i.output;
  std::remove(out.c_str());
}

TEST(VocabCli, RejectsBadInput) {
  FLYVO_REQUIRE_DATA("kitti_odometry_07_first160");
  const fs::path png =
      fs::path(flyvo::reloc::testing::dataDir()) / "kitti_odometry_07_first160" / "image_0" / "000000.png";
  CliRun r = run("info " + png.string());
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.output.find("magic check failed"), std::string::npos) << r.output;
  r = run("train --images /nonexistent_flyvo_dir --out x.bin");
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.output.find("/nonexistent_flyvo_dir: no such file, expected a folder of images or an image list file"),
            std::string::npos)
      << r.output;
  // A folder where the vocabulary file should be: named, exit code 2, not an abort.
  r = run("info " + png.parent_path().string());
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.output.find(png.parent_path().string() + ": is a folder, expected a vocabulary file"), std::string::npos)
      << r.output;
  r = run("train --images . --k 1 --out x.bin");
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.output.find("--k"), std::string::npos) << r.output;
  r = run("frobnicate");
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.output.find("unknown command"), std::string::npos) << r.output;
}

}  // namespace
