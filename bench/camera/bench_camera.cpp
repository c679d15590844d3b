// Per-call cost of the camera models on the tracker's hot path: project (with and without the
// Jacobian) and unproject, for each distortion model, over points spread across the image.
#include <benchmark/benchmark.h>

#include <vector>

#include "euroc_camera.h"
#include "flyvo/camera/camera_model.h"
#include "thread_pin.h"

namespace flyvo {
namespace {

CameraModel makeCamera(DistortionModel model) {
  CameraModel cam = testsupport::eurocCam0();
  cam.distortion = model;
  if (model == DistortionModel::kNone) {
    cam.d = {};
  } else if (model == DistortionModel::kEquidistant) {
    cam.fx = cam.fy = 300.0;
    cam.d = {0.0034823894, 0.0007150348, -0.0020532361, 0.0002029367};
  }
  return cam;
}

// A grid of pixels over the whole image and the bearings they unproject to.
struct Samples {
  std::vector<Eigen::Vector2d> uv;
  std::vector<Eigen::Vector3d> p_c;
};

Samples makeSamples(const CameraModel& cam) {
  Samples s;
  for (int v = 0; v < cam.height; v += 8) {
    for (int u = 0; u < cam.width; u += 8) {
      Eigen::Vector3d f;
      if (!cam.unproject(Eigen::Vector2d(u, v), &f)) continue;
      s.uv.emplace_back(u, v);
      s.p_c.push_back(2.5 * f);
    }
  }
  return s;
}

void BM_Project(benchmark::State& state) {
  const CameraModel cam = makeCamera(static_cast<DistortionModel>(state.range(0)));
  const Samples s = makeSamples(cam);
  const bool with_jacobian = state.range(1) != 0;
  std::size_t i = 0;
  Eigen::Vector2d uv;
  Eigen::Matrix<double, 2, 3> J;
  for (auto _ : state) {
    const bool ok = cam.project(s.p_c[i], &uv, with_jacobian ? &J : nullptr);
    benchmark::DoNotOptimize(ok);
    benchmark::DoNotOptimize(uv);
    benchmark::DoNotOptimize(J);
    if (++i == s.p_c.size()) i = 0;
  }
  state.SetItemsProcessed(state.iterations());
  state.SetLabel(distortionModelName(cam.distortion));
}

void BM_Unproject(benchmark::State& state) {
  const CameraModel cam = makeCamera(static_cast<DistortionModel>(state.range(0)));
  const Samples s = makeSamples(cam);
  std::size_t i = 0;
  Eigen::Vector3d f;
  for (auto _ : state) {
    const bool ok = cam.unproject(s.uv[i], &f);
    benchmark::DoNotOptimize(ok);
    benchmark::DoNotOptimize(f);
    if (++i == s.uv.size()) i = 0;
  }
  state.SetItemsProcessed(state.iterations());
  state.SetLabel(distortionModelName(cam.distortion));
}

constexpr int kNone = static_cast<int>(DistortionModel::kNone);
constexpr int kRadTan = static_cast<int>(DistortionModel::kRadTan);
constexpr int kEqui = static_cast<int>(DistortionModel::kEquidistant);

BENCHMARK(BM_Project)->ArgsProduct({{kNone, kRadTan, kEqui}, {0, 1}})->ArgNames({"model", "jac"});
BENCHMARK(BM_Unproject)->Arg(kNone)->Arg(kRadTan)->Arg(kEqui)->ArgName("model");

}  // namespace
}  // namespace flyvo

int main(int argc, char** argv) {
  flyvo::testsupport::pinToOneCpu();
  benchmark::Initialize(&argc, argv);
  if (benchmark::ReportUnrecognizedArguments(argc, argv)) return 1;
  benchmark::RunSpecifiedBenchmarks();
  benchmark::Shutdown();
  return 0;
}
