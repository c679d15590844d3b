#pragma once
// The data side of an Aravis camera: the ArvStream and its fixed pool of frame buffers, each
// slot either queued in the stream, borrowed by the user, or free. Buffers are recycled by
// index; after create() nothing here allocates.

#include <arv.h>

#include <array>
#include <atomic>
#include <cstddef>
#include <cstdint>
#include <vector>

#include "aravis_device.h"
#include "flyvo/core/image.h"
#include "flyvo/core/status.h"
#include "flyvo/hal/aravis/aravis_camera.h"
#include "flyvo/hal/camera.h"

namespace flyvo::hal {

class AravisStream {
 public:
  // What pop() found.
  enum class Pop { kFrame, kNothing, kIncomplete, kForeign };

  // Borrows `options` for its lifetime.
  explicit AravisStream(const AravisOptions& options) : options_(options) {}
  ~AravisStream() { destroy(); }
  AravisStream(const AravisStream&) = delete;
  AravisStream& operator=(const AravisStream&) = delete;

  // Creates the stream on an open, configured device and config.buffer_count buffers of the
  // camera's payload.
  Status create(const AravisDevice& device, const StreamConfig& config);
  // Drops the stream (and every buffer queued in it) and the buffers.
  void destroy();
  bool exists() const { return stream_ != nullptr; }

  // Queues every buffer that is neither in the stream nor borrowed.
  void queueFree();
  // Frames that completed before an acquisition stop are stale: back among the free buffers.
  void recycleCompleted();

  // A completed buffer, borrowed from pop() until giveBack().
  struct Popped {
    int index = -1;
    const void* data = nullptr;
    std::uint64_t frame_id = 0;
    std::int64_t t_system_ns = 0;  // Aravis's wall-clock stamp, 0 when it has none
  };
  // Waits up to wait_ns for a buffer. A buffer that is incomplete or of another shape goes
  // back into the stream (kIncomplete); one flyvo did not queue is kForeign.
  Pop pop(std::int64_t wait_ns, Popped* out);
  // Fills the frame view of borrowed slot `index` (converting to 8 bit when asked).
  void fillFrame(int index, const void* data, FrameView* frame);

  bool isBorrowed(int index) const;
  // Gives a borrowed slot back; it is queued again when `queue` (and the stream exists).
  void giveBack(int index, bool queue);
  int borrowedCount() const { return with_user_count_; }

  void statistics(std::uint64_t* failures, std::uint64_t* underruns) const;
  // Whether the stream thread runs SCHED_FIFO as AravisOptions::stream_thread_priority asked.
  bool threadRealtime() const { return thread_rt_.load(); }

 private:
  struct Slot {
    std::vector<std::uint8_t> memory;  // the pixels; Aravis writes into it (preallocated buffer)
    ArvBuffer* buffer = nullptr;       // reference held by the stream while queued, by us otherwise
    bool in_stream = false;
    bool with_user = false;
    Image8 gray8;
  };

  static void onStream(void* self, ArvStreamCallbackType type, ArvBuffer* buffer);

  const AravisOptions& options_;
  ArvStream* stream_ = nullptr;  // owned reference
  std::array<Slot, AravisCamera::kMaxBuffers> slots_;
  int buffer_count_ = 0;
  int with_user_count_ = 0;
  // The granted stream, kept from create() for checking and filling frames.
  int width_ = 0;
  int height_ = 0;
  bool deliver_gray8_ = true;
  ArvPixelFormat pixel_format_ = 0;
  int bits_ = 8;
  int bytes_per_pixel_ = 1;
  std::atomic<bool> thread_rt_{false};
};

}  // namespace flyvo::hal
