#pragma once
// A loaded camera compared with the expected one, field by field.

#include <gtest/gtest.h>

#include <cstddef>

#include "flyvo/camera/camera_model.h"

namespace flyvo::testsupport {

// Every field of `got` equals `want` (the doubles to within a few ulps).
inline void expectSameCamera(const CameraModel& got, const CameraModel& want) {
  EXPECT_EQ(got.width, want.width);
  EXPECT_EQ(got.height, want.height);
  EXPECT_DOUBLE_EQ(got.fx, want.fx);
  EXPECT_DOUBLE_EQ(got.fy, want.fy);
  EXPECT_DOUBLE_EQ(got.cx, want.cx);
  EXPECT_DOUBLE_EQ(got.cy, want.cy);
  EXPECT_EQ(got.distortion, want.distortion);
  for (std::size_t i = 0; i < got.d.size(); ++i) EXPECT_DOUBLE_EQ(got.d[i], want.d[i]) << "d[" << i << "]";
}

}  // namespace flyvo::testsupport
