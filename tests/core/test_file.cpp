#include "flyvo/core/file.h"

#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>

#include "temp_dir.h"

namespace {

namespace fs = std::filesystem;

// A folder of its own per test (tests/support): ctest runs each case as its own process, in
// parallel.
class InputFileCheck : public flyvo::testsupport::TempDirTest {};

TEST_F(InputFileCheck, ARegularFileWithinTheBudgetPasses) {
  EXPECT_TRUE(flyvo::checkInputFile(write("a.txt", "12345"), "text file").isOk());
  EXPECT_TRUE(flyvo::checkInputFile(write("b.txt", "12345"), "text file", 5).isOk());
}

TEST_F(InputFileCheck, TheArticleFitsWhatIsExpected) {
  EXPECT_EQ(flyvo::checkInputFile(dir_.string(), "image file").message(),
            dir_.string() + ": is a folder, expected an image file");
}

TEST_F(InputFileCheck, AFolderIsRefusedNamingThePath) {
  const flyvo::Status s = flyvo::checkInputFile(dir_.string(), "vocabulary file");
  EXPECT_EQ(s.code(), flyvo::Errc::kInvalid);
  EXPECT_EQ(s.message(), dir_.string() + ": is a folder, expected a vocabulary file");
}

TEST_F(InputFileCheck, AMissingFileIsNotFound) {
  const flyvo::Status s = flyvo::checkInputFile((dir_ / "nope").string(), "calibration file");
  EXPECT_EQ(s.code(), flyvo::Errc::kNotFound);
  EXPECT_NE(s.message().find("nope: no such file, expected a calibration file"), std::string::npos) << s.message();
  EXPECT_EQ(flyvo::checkInputFile("", "x").code(), flyvo::Errc::kNotFound);
}

TEST_F(InputFileCheck, ADeviceIsNotARegularFile) {
  const flyvo::Status s = flyvo::checkInputFile("/dev/null", "configuration file");
  EXPECT_EQ(s.code(), flyvo::Errc::kInvalid);
  EXPECT_EQ(s.message(), "/dev/null: is not a regular file, expected a configuration file");
}

TEST_F(InputFileCheck, AFileOverTheBudgetIsRefusedBeforeItIsRead) {
  const flyvo::Status s = flyvo::checkInputFile(write("big.bin", "123456"), "vocabulary file", 5);
  EXPECT_EQ(s.code(), flyvo::Errc::kInvalid);
  EXPECT_NE(s.message().find("big.bin: 6 bytes, over the 5-byte budget of a vocabulary file"), std::string::npos)
      << s.message();
}

}  // namespace
