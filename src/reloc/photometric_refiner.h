#pragma once
// Photometric refinement of a candidate's matches (SVO's feature alignment): ORB corners sit
// at integer pixels of several octaves; re-finding each matched map point by aligning its
// keyframe patch, warped affinely into the query, from the point's projection gives
// sub-pixel positions that agree with the map's own observations. Allocates nothing.

#include "flyvo/camera/camera_model.h"
#include "flyvo/core/image.h"
#include "flyvo/geometry/se3.h"
#include "flyvo/reloc/relocaliser.h"
#include "keyframe_store.h"
#include "query_frame.h"

namespace flyvo::reloc {

// Aligns the stored patches of the first m pairs of `in` that reproject within ransac_px
// under T_c_w in `img`, from their projections; writes the aligned ones (object and uv) into
// *out and returns how many.
int alignMatches(const RelocaliserConfig& config, const CameraModel& camera, const KeyframeStore& store,
                 const ImageView8& img, const Correspondences& in, int m, const SE3& T_c_w, Correspondences* out);

}  // namespace flyvo::reloc
