// The one-instruction four-lane operations that kernels_simd4.inc calls, as one table with the
// SSE2 and the NEON intrinsic side by side. kernels_sse2.cpp and kernels_neon.cpp include this
// file inside their unnamed namespace, after the intrinsics header; the helpers that take more
// than one instruction stay beside their ISA's kernels. Not a header: it defines functions.

#if defined(__ARM_NEON)
#define FLYVO_SIMD4_OP(sse2, neon) neon
using F4 = float32x4_t;
using I4 = int32x4_t;
#elif defined(__SSE2__)
#define FLYVO_SIMD4_OP(sse2, neon) sse2
using F4 = __m128;
using I4 = __m128i;
#else
#error "kernels_simd4_ops.inc needs SSE2 or NEON"
#endif

inline F4 splat(float v) { return FLYVO_SIMD4_OP(_mm_set1_ps, vdupq_n_f32)(v); }
inline F4 add(F4 a, F4 b) { return FLYVO_SIMD4_OP(_mm_add_ps, vaddq_f32)(a, b); }
inline F4 sub(F4 a, F4 b) { return FLYVO_SIMD4_OP(_mm_sub_ps, vsubq_f32)(a, b); }
inline F4 mul(F4 a, F4 b) { return FLYVO_SIMD4_OP(_mm_mul_ps, vmulq_f32)(a, b); }
inline F4 loadF(const float* p) { return FLYVO_SIMD4_OP(_mm_loadu_ps, vld1q_f32)(p); }
inline void storeF(float* p, F4 v) { FLYVO_SIMD4_OP(_mm_storeu_ps, vst1q_f32)(p, v); }
// Toward zero, as static_cast<int>.
inline I4 truncToInt(F4 v) { return FLYVO_SIMD4_OP(_mm_cvttps_epi32, vcvtq_s32_f32)(v); }
inline F4 toFloat(I4 v) { return FLYVO_SIMD4_OP(_mm_cvtepi32_ps, vcvtq_f32_s32)(v); }
inline I4 subI(I4 a, I4 b) { return FLYVO_SIMD4_OP(_mm_sub_epi32, vsubq_s32)(a, b); }

#undef FLYVO_SIMD4_OP
