#pragma once
// The synthetic renderer as a camera backend: renders a scenario on the fly, frame by frame,
// as fast as the consumer dequeues (the renderer's own timestamps are the sensor clock).
// configure() generates the terrain and allocates every buffer; dequeue() renders into a
// free buffer on the calling thread and allocates nothing.

#include <cstdint>
#include <memory>
#include <vector>

#include "flyvo/hal/camera.h"
#include "flyvo/synth/synth.h"

namespace flyvo::synth {

class SynthCamera final : public hal::Camera {
 public:
  // The sequence config gives scenario, seed, duration, noise, blur, drops and exposure steps;
  // its camera model fixes the image size. Nothing is generated until configure().
  explicit SynthCamera(const SequenceConfig& config);
  ~SynthCamera() override;

  const char* backendName() const override { return "synth"; }
  // Adjusts size and format to the camera model's (gray8 only) and takes fps as the frame
  // rate; buffer_count is clamped to [2, 16].
  hal::ConfigResult configure(hal::StreamConfig& config) override;
  Status start() override;
  void stop() override;
  hal::DequeueResult dequeue(std::int64_t timeout_ns, hal::FrameView* frame) override;
  void requeue(const hal::FrameView& frame) override;
  Status lastError() const override { return last_error_; }

  // Exact camera pose of a frame (by its t_ns), and the scenario behind it.
  SE3 groundTruthTwc(std::int64_t t_ns) const;
  const Scenario& scenario() const { return scenario_; }
  const SequenceConfig& sequence() const { return config_; }
  // Depth of the frame most recently dequeued (when config.write_depth is set), else empty.
  ImageViewT<const float> lastDepth() const;

 private:
  SequenceConfig config_;
  Scenario scenario_;
  std::unique_ptr<Terrain> terrain_;
  std::unique_ptr<Renderer> renderer_;
  std::vector<FramePlan> plan_;
  std::vector<Image8> buffers_;
  std::vector<unsigned char> in_use_;
  ImageT<float> depth_;
  std::size_t next_tick_ = 0;
  std::uint64_t last_sequence_ = 0;
  bool have_last_ = false;
  bool configured_ = false;
  bool started_ = false;
  Status last_error_;
};

}  // namespace flyvo::synth
