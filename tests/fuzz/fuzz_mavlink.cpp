// libFuzzer harness for the MAVLink output (src/output/mavlink): the input is both a stream of
// received bytes for parseFrame() and unpack() (the decoder the tests and ground tools use), and
// the field values of one HEARTBEAT, ODOMETRY and VISION_POSITION_ESTIMATE, which are encoded,
// parsed and unpacked again and must come back bit for bit (NaNs and the trailing zeros the
// encoder drops included).

#include <algorithm>
#include <array>
#include <cstdint>
#include <cstdlib>
#include <cstring>
#include <span>

#include "flyvo/output/mavlink.h"

namespace {

namespace mav = flyvo::output::mavlink;

// Fills every field of a message from the input, as raw bytes (any float bit pattern).
class FieldSource {
 public:
  FieldSource(const std::uint8_t* data, std::size_t size) : data_(data), size_(size) {}
  template <typename T>
  void fill(T* field) {
    std::array<std::uint8_t, sizeof(T)> bytes{};
    for (std::uint8_t& b : bytes) b = size_ == 0 ? 0 : data_[at_++ % size_];
    std::memcpy(field, bytes.data(), sizeof(T));
  }
  template <typename T, std::size_t N>
  void fill(std::array<T, N>* field) {
    for (T& v : *field) fill(&v);
  }

 private:
  const std::uint8_t* data_;
  std::size_t size_;
  std::size_t at_ = 0;
};

template <typename Message>
void roundTrip(mav::Encoder& encoder, const Message& sent) {
  std::array<std::uint8_t, mav::kMaxFrameLen> frame{};
  const flyvo::Result<std::size_t> n = encoder.encode(sent, frame);
  if (!n) std::abort();
  const flyvo::Result<mav::FrameView> view = mav::parseFrame(std::span<const std::uint8_t>(frame.data(), *n));
  if (!view || view->frame_len != *n) std::abort();
  Message received;
  if (!mav::unpack(*view, received)) std::abort();
  std::array<std::uint8_t, 255> a{};
  std::array<std::uint8_t, 255> b{};
  const std::size_t len = mav::packPayload(sent, a.data());
  if (mav::packPayload(received, b.data()) != len || a != b) std::abort();
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  // Received bytes: frames back to back, as a ground tool reads a datagram.
  std::span<const std::uint8_t> rest(data, size);
  while (!rest.empty()) {
    const flyvo::Result<mav::FrameView> view = mav::parseFrame(rest);
    if (!view) {
      rest = rest.subspan(1);
      continue;
    }
    if (view->frame_len == 0 || view->frame_len > rest.size()) std::abort();
    mav::Heartbeat h;
    mav::Odometry o;
    mav::VisionPositionEstimate v;
    const int known = int{mav::unpack(*view, h)} + int{mav::unpack(*view, o)} + int{mav::unpack(*view, v)};
    if (known != 1) std::abort();  // parseFrame accepts only the messages it knows
    rest = rest.subspan(view->frame_len);
  }

  // Field values: encode, parse, unpack.
  FieldSource source(data, size);
  std::uint8_t system_id = 0;
  std::uint8_t component_id = 0;
  source.fill(&system_id);
  source.fill(&component_id);
  mav::Encoder encoder(system_id, component_id);
  mav::Heartbeat h;
  source.fill(&h.custom_mode);
  source.fill(&h.type);
  source.fill(&h.autopilot);
  source.fill(&h.base_mode);
  source.fill(&h.system_status);
  source.fill(&h.mavlink_version);
  roundTrip(encoder, h);
  mav::Odometry o;
  source.fill(&o.time_usec);
  source.fill(&o.frame_id);
  source.fill(&o.child_frame_id);
  for (float* f : {&o.x, &o.y, &o.z, &o.vx, &o.vy, &o.vz, &o.rollspeed, &o.pitchspeed, &o.yawspeed}) source.fill(f);
  source.fill(&o.q);
  source.fill(&o.pose_covariance);
  source.fill(&o.velocity_covariance);
  source.fill(&o.reset_counter);
  source.fill(&o.estimator_type);
  source.fill(&o.quality);
  roundTrip(encoder, o);
  mav::VisionPositionEstimate v;
  source.fill(&v.usec);
  for (float* f : {&v.x, &v.y, &v.z, &v.roll, &v.pitch, &v.yaw}) source.fill(f);
  source.fill(&v.covariance);
  source.fill(&v.reset_counter);
  roundTrip(encoder, v);
  return 0;
}
