#include "flyvo/vision/kernels.h"

// The kernels on a target without a SIMD path: the scalar reference code itself.

namespace flyvo::vision {

const char* simdPathName() { return "scalar"; }

void warpBilinear(const std::uint8_t* data, std::ptrdiff_t stride, const AffineGrid& g, int size, float* out) {
  scalar::warpBilinear(data, stride, g, size, out);
}
void remapBilinear10(const std::uint8_t* src, std::ptrdiff_t stride, const std::int16_t* xy, const std::uint16_t* fx,
                     const std::uint16_t* fy, int n, std::uint8_t* dst) {
  scalar::remapBilinear10(src, stride, xy, fx, fy, n, dst);
}

void halfSample(const std::uint8_t* src, std::ptrdiff_t src_stride, std::uint8_t* dst, std::ptrdiff_t dst_stride, int w,
                int h) {
  scalar::halfSample(src, src_stride, dst, dst_stride, w, h);
}
PatchSums8 patchSums8x8(const std::uint8_t* img, std::ptrdiff_t stride, const std::uint8_t* tmpl) {
  return scalar::patchSums8x8(img, stride, tmpl);
}
void sampleBilinear(const std::uint8_t* top_left, std::ptrdiff_t stride, const BilinearWeights& w, int width,
                    int height, float* out) {
  scalar::sampleBilinear(top_left, stride, w, width, height, out);
}
AlignMoments alignMoments(const std::uint8_t* top_left, std::ptrdiff_t stride, const BilinearWeights& w, int n,
                          const float* tmpl, const float* gx, const float* gy, float gain, float bias) {
  return scalar::alignMoments(top_left, stride, w, n, tmpl, gx, gy, gain, bias);
}
GradientSums8 gradientSums8x8(const std::uint8_t* top_left, std::ptrdiff_t stride) {
  return scalar::gradientSums8x8(top_left, stride);
}
int fastPretest(const std::uint8_t* centre, std::ptrdiff_t stride, int n, int threshold, std::int32_t* out) {
  return scalar::fastPretest(centre, stride, n, threshold, out);
}
bool fast9SegmentTest(const std::uint8_t* centre, std::ptrdiff_t stride, int threshold) {
  return scalar::fast9SegmentTest(centre, stride, threshold);
}

AlignMoments1D alignMoments1D8x8(const std::uint8_t* top_left, std::ptrdiff_t stride, float fx, float fy,
                                 const float* tmpl, const float* grad, float bias) {
  return scalar::alignMoments1D8x8(top_left, stride, fx, fy, tmpl, grad, bias);
}
DirectionalGradient directionalGradient(const float* gx, const float* gy, int n, float dx, float dy, float* g) {
  return scalar::directionalGradient(gx, gy, n, dx, dy, g);
}
BlockSums8 blockSums8x8(const std::uint8_t* top_left, std::ptrdiff_t stride, const float* w) {
  return scalar::blockSums8x8(top_left, stride, w);
}

}  // namespace flyvo::vision
