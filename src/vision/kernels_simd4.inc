// The four-lane float kernels, written once for SSE2 and NEON: kernels_sse2.cpp and
// kernels_neon.cpp each include this file once, inside namespace flyvo::vision, after they
// define F4, I4 and the helpers it calls (splat, add, sub, mul, loadF, storeF, truncToInt,
// toFloat, storeI, subI, load4AsFloat, load8AsFloat, byteSum8, horizontalSum, gatherTaps4).
// Not a header: it defines the public kernels.

namespace {
// Four samples in the scalar order of operations (multiply, then left-to-right adds): where
// the compiler does not fuse multiply-adds this is bit-identical to scalar::sampleBilinear.
inline F4 bilinear4(const std::uint8_t* p, const std::uint8_t* q, F4 w00, F4 w01, F4 w10, F4 w11) {
  const F4 a = add(mul(w00, load4AsFloat(p)), mul(w01, load4AsFloat(p + 1)));
  return add(add(a, mul(w10, load4AsFloat(q))), mul(w11, load4AsFloat(q + 1)));
}
}  // namespace

void sampleBilinear(const std::uint8_t* top_left, std::ptrdiff_t stride, const BilinearWeights& w, int width,
                    int height, float* out) {
  const F4 w00 = splat(w.w00), w01 = splat(w.w01), w10 = splat(w.w10), w11 = splat(w.w11);
  const int w4 = width & ~3;
  for (int r = 0; r < height; ++r) {
    const std::uint8_t* p = top_left + r * stride;
    const std::uint8_t* q = p + stride;
    int c = 0;
    for (; c < w4; c += 4) storeF(out + c, bilinear4(p + c, q + c, w00, w01, w10, w11));
    if (c < width) scalar::sampleBilinear(p + c, stride, w, width - c, 1, out + c);
    out += width;
  }
}

AlignMoments alignMoments(const std::uint8_t* top_left, std::ptrdiff_t stride, const BilinearWeights& w, int n,
                          const float* tmpl, const float* gx, const float* gy, float gain, float bias) {
  if ((n & 3) != 0) return scalar::alignMoments(top_left, stride, w, n, tmpl, gx, gy, gain, bias);
  const F4 w00 = splat(w.w00), w01 = splat(w.w01), w10 = splat(w.w10), w11 = splat(w.w11);
  const F4 vgain = splat(gain), vbias = splat(bias);
  F4 e2 = splat(0.0f), sgx = e2, sgy = e2, st = e2, s1 = e2;
  for (int r = 0; r < n; ++r) {
    const std::uint8_t* p = top_left + r * stride;
    const std::uint8_t* q = p + stride;
    for (int c = 0; c < n; c += 4) {
      const int k = r * n + c;
      const F4 t = loadF(tmpl + k);
      const F4 res = sub(sub(bilinear4(p + c, q + c, w00, w01, w10, w11), mul(vgain, t)), vbias);
      e2 = add(e2, mul(res, res));
      sgx = add(sgx, mul(res, loadF(gx + k)));
      sgy = add(sgy, mul(res, loadF(gy + k)));
      st = add(st, mul(res, t));
      s1 = add(s1, res);
    }
  }
  return {horizontalSum(e2), horizontalSum(sgx), horizontalSum(sgy), horizontalSum(st), horizontalSum(s1)};
}

void warpBilinear(const std::uint8_t* data, std::ptrdiff_t stride, const AffineGrid& g, int size, float* out) {
  const F4 du_x = splat(g.du_x), du_y = splat(g.du_y);
  alignas(16) static constexpr float kLane[4] = {0.0f, 1.0f, 2.0f, 3.0f};
  const F4 lane = loadF(kLane);
  if (size < 4) {
    scalar::warpBilinear(data, stride, g, size, out);
    return;
  }
  for (int r = 0; r < size; ++r) {
    const float ur = g.u0 + static_cast<float>(r) * g.dv_x;
    const float vr = g.v0 + static_cast<float>(r) * g.dv_y;
    float* row_out = out + r * size;
    // Samples c..c+3 of this row. A row that is not a multiple of 4 ends with a block moved
    // back to end at `size`: the samples it repeats come out the same, as the arithmetic per
    // sample does not depend on the block.
    auto block = [&](int c) {
      const F4 cf = add(splat(static_cast<float>(c)), lane);  // exact: small integers
      const F4 u = add(splat(ur), mul(cf, du_x));
      const F4 v = add(splat(vr), mul(cf, du_y));
      const I4 xi = truncToInt(u);
      const I4 yi = truncToInt(v);
      const F4 fx = sub(u, toFloat(xi));
      const F4 fy = sub(v, toFloat(yi));
      std::int32_t xs[4], ys[4];
      storeI(xs, xi);
      storeI(ys, yi);
      I4 vt0, vt1, vb0, vb1;
      gatherTaps4(data, stride, xs, ys, &vt0, &vt1, &vb0, &vb1);
      const F4 top = add(toFloat(vt0), mul(fx, toFloat(subI(vt1, vt0))));
      const F4 bot = add(toFloat(vb0), mul(fx, toFloat(subI(vb1, vb0))));
      storeF(row_out + c, add(top, mul(fy, sub(bot, top))));
    };
    for (int c = 0; c + 4 <= size; c += 4) block(c);
    if ((size & 3) != 0) block(size - 4);
  }
}

AlignMoments1D alignMoments1D8x8(const std::uint8_t* top_left, std::ptrdiff_t stride, float fx, float fy,
                                 const float* tmpl, const float* grad, float bias) {
  const F4 vfx = splat(fx), vfy = splat(fy), vbias = splat(bias);
  auto across = [&](const std::uint8_t* p, F4* lo, F4* hi) {
    const F4 a = load4AsFloat(p), b = load4AsFloat(p + 4);
    *lo = add(a, mul(vfx, sub(load4AsFloat(p + 1), a)));
    *hi = add(b, mul(vfx, sub(load4AsFloat(p + 5), b)));
  };
  F4 above_lo, above_hi, below_lo, below_hi;
  across(top_left, &above_lo, &above_hi);
  F4 sg = splat(0.0f), s1 = sg;
  for (int r = 0; r < 8; ++r) {
    across(top_left + (r + 1) * stride, &below_lo, &below_hi);
    const float* t = tmpl + r * 8;
    const float* gr = grad + r * 8;
    const F4 res_lo = sub(sub(add(above_lo, mul(vfy, sub(below_lo, above_lo))), loadF(t)), vbias);
    const F4 res_hi = sub(sub(add(above_hi, mul(vfy, sub(below_hi, above_hi))), loadF(t + 4)), vbias);
    sg = add(sg, add(mul(res_lo, loadF(gr)), mul(res_hi, loadF(gr + 4))));
    s1 = add(s1, add(res_lo, res_hi));
    above_lo = below_lo;
    above_hi = below_hi;
  }
  return {horizontalSum(sg), horizontalSum(s1)};
}

DirectionalGradient directionalGradient(const float* gx, const float* gy, int n, float dx, float dy, float* g) {
  if ((n & 3) != 0) return scalar::directionalGradient(gx, gy, n, dx, dy, g);
  const F4 vdx = splat(dx), vdy = splat(dy);
  F4 gg = splat(0.0f), gs = gg;
  for (int k = 0; k < n; k += 4) {
    const F4 v = add(mul(loadF(gx + k), vdx), mul(loadF(gy + k), vdy));
    storeF(g + k, v);
    gg = add(gg, mul(v, v));
    gs = add(gs, v);
  }
  return {horizontalSum(gg), horizontalSum(gs)};
}

BlockSums8 blockSums8x8(const std::uint8_t* top_left, std::ptrdiff_t stride, const float* w) {
  // Image row j serves the windows of row offset 0 as their row j (weights row j) and those
  // of offset 1 as their row j - 1: each row is converted once, and few vectors stay live.
  const F4 zero = splat(0.0f);
  F4 s00 = zero, s01 = zero, s10 = zero, s11 = zero;
  F4 w_prev0 = zero, w_prev1 = zero;
  int first = 0, middle = 0, last = 0;     // row sums of columns 0..7
  int first1 = 0, middle1 = 0, last1 = 0;  // of columns 1..8
  for (int j = 0; j <= 8; ++j) {
    const std::uint8_t* q = top_left + j * stride;
    F4 a0, a1, b0, b1;
    load8AsFloat(q, &a0, &a1);
    load8AsFloat(q + 1, &b0, &b1);
    const int sa = byteSum8(q), sb = byteSum8(q + 1);
    if (j == 0) {
      first = sa;
      first1 = sb;
    } else if (j == 8) {
      last = sa;
      last1 = sb;
    } else {
      middle += sa;
      middle1 += sb;
    }
    if (j > 0) {
      s10 = add(s10, add(mul(a0, w_prev0), mul(a1, w_prev1)));
      s11 = add(s11, add(mul(b0, w_prev0), mul(b1, w_prev1)));
    }
    if (j < 8) {
      const F4 w0 = loadF(w + j * 8), w1 = loadF(w + j * 8 + 4);
      s00 = add(s00, add(mul(a0, w0), mul(a1, w1)));
      s01 = add(s01, add(mul(b0, w0), mul(b1, w1)));
      w_prev0 = w0;
      w_prev1 = w1;
    }
  }
  BlockSums8 s;
  s.weighted[0] = horizontalSum(s00);
  s.weighted[1] = horizontalSum(s01);
  s.weighted[2] = horizontalSum(s10);
  s.weighted[3] = horizontalSum(s11);
  s.plain[0] = static_cast<float>(first + middle);
  s.plain[1] = static_cast<float>(first1 + middle1);
  s.plain[2] = static_cast<float>(middle + last);
  s.plain[3] = static_cast<float>(middle1 + last1);
  return s;
}
