#pragma once
// Dataset replay behind the flyvo::hal::Camera interface. configure() checks the stream size
// against the dataset (Adjusted when it had to change something, Invalid when it cannot
// replay) and allocates a fixed set of buffers; dequeue() decodes the next frame into a free
// buffer as soon as it is asked (hal::PacedCamera, flyvo/hal/paced_camera.h, delivers them at
// the recorded rate instead). An image that is missing, does not
// decode or has the wrong size is counted, its message kept, and skipped: replay goes on, and
// the next frame shows the gap in `dropped_before` (sequence numbers are frame indices).
//
// Decoding uses cv::imread, which allocates inside OpenCV; that is accepted for replay since
// file decoding is not on the flight path. The frame buffers themselves are fixed after
// configure(). dequeue() and stop() belong to one thread; requeue() may come from another.

#include <atomic>
#include <cstddef>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "flyvo/core/image.h"
#include "flyvo/core/status.h"
#include "flyvo/hal/camera.h"
#include "flyvo/hal/replay/dataset.h"

namespace flyvo::hal {

struct ReplayOptions {
  std::size_t first_frame = 0;
  std::size_t max_frames = 0;  // 0: to the end of the dataset
};

struct ReplayStats {
  std::uint64_t delivered = 0;
  std::uint64_t skipped = 0;  // missing, corrupt or wrong-size images
};

class ReplayCamera final : public Camera {
 public:
  static constexpr int kMinBuffers = 2;
  static constexpr int kMaxBuffers = 64;

  // Takes the dataset by value: the camera owns it for its lifetime.
  explicit ReplayCamera(Dataset dataset, ReplayOptions options = {});
  ~ReplayCamera() override;

  const char* backendName() const override { return "replay"; }

  // Sets width/height to the dataset's, format to kGray8, fps to the recorded rate and clamps
  // buffer_count to [kMinBuffers, kMaxBuffers]; each change is listed in the message. Invalid
  // when the dataset has no frames, a bad calibration, or the options are out of range.
  ConfigResult configure(StreamConfig& config) override;
  // Rewinds to options.first_frame.
  Status start() override;
  void stop() override;
  DequeueResult dequeue(std::int64_t timeout_ns, FrameView* frame) override;
  void requeue(const FrameView& frame) override;
  Status lastError() const override { return last_error_; }
  std::uint64_t skippedFrames() const override { return stats_.skipped; }

  const Dataset& dataset() const { return dataset_; }
  ReplayStats stats() const { return stats_; }
  // One message per skipped frame, naming the file (grows only when a frame is skipped).
  const std::vector<std::string>& skipMessages() const { return skip_messages_; }

 private:
  // Decodes the next readable frame into buffers_[buffer]; false at the end of the range.
  bool decodeNext(int buffer, std::size_t* index);
  int findFreeBuffer() const;

  Dataset dataset_;
  ReplayOptions options_;
  StreamConfig config_;
  bool configured_ = false;
  bool started_ = false;

  std::vector<Image8> buffers_;
  std::unique_ptr<std::atomic<bool>[]> in_use_;  // one flag per buffer; requeue clears it

  std::size_t next_index_ = 0;
  std::size_t end_index_ = 0;
  std::int64_t last_sequence_ = -1;

  ReplayStats stats_;
  std::vector<std::string> skip_messages_;
  Status last_error_;
};

}  // namespace flyvo::hal
