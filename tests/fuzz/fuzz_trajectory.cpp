// libFuzzer harness for the trajectory files (src/io/trajectory_io: TUM, which flyvo-eval and
// every ground truth read, and the EuRoC, KITTI and UZH VAMR pose files the same detection
// picks). The first byte picks how the file is read (its value modulo 6: detected, TUM, EuRoC,
// KITTI, UZH VAMR, TUM as body poses); the rest is the file, then, after a "%%" line, KITTI's
// times.txt. A trajectory that is read must be strictly increasing in time and write as TUM
// that reads back to the same times.

#include <cstdint>
#include <cstdlib>
#include <string>
#include <vector>

#include "flyvo/io/trajectory_io.h"
#include "fuzz_input.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using flyvo::io::TrajectoryFormat;
  if (size == 0) return 0;
  const std::vector<std::string_view> parts = flyvo::fuzz::splitInput(data + 1, size - 1, 2);
  const flyvo::fuzz::fs::path dir = flyvo::fuzz::scratchDir();
  const std::string file = (dir / "poses.txt").string();
  flyvo::fuzz::writePart(parts, 0, file);
  flyvo::fuzz::writePart(parts, 1, dir / "times.txt");

  constexpr TrajectoryFormat kFormats[] = {TrajectoryFormat::kAuto,    TrajectoryFormat::kTum,
                                           TrajectoryFormat::kEuroc,   TrajectoryFormat::kKitti,
                                           TrajectoryFormat::kUzhVamr, TrajectoryFormat::kTum};
  const std::size_t pick = data[0] % std::size(kFormats);
  flyvo::io::TrajectoryReadOptions options;
  options.format = kFormats[pick];
  if (pick == 5) options.T_imu_cam = flyvo::SE3();
  flyvo::Result<flyvo::Trajectory> read = flyvo::io::readTrajectoryAuto(file, options);
  if (!read) {
    if (read.status().message().empty()) std::abort();  // every error names what was wrong
    return 0;
  }
  const flyvo::Trajectory& trajectory = *read;
  if (trajectory.empty()) std::abort();  // an empty file is an error
  for (std::size_t i = 1; i < trajectory.size(); ++i) {
    if (trajectory[i].t_ns <= trajectory[i - 1].t_ns) std::abort();
  }
  (void)flyvo::io::nearestPoseIndex(trajectory, trajectory.front().t_ns + 1, 1'000'000);

  const std::string tum = (dir / "written.tum").string();
  if (!flyvo::io::writeTum(tum, trajectory)) std::abort();
  flyvo::Result<flyvo::Trajectory> again = flyvo::io::readTum(tum);
  if (!again || again->size() != trajectory.size()) std::abort();
  for (std::size_t i = 0; i < trajectory.size(); ++i) {
    if ((*again)[i].t_ns != trajectory[i].t_ns) std::abort();
  }
  return 0;
}
