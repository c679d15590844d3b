#pragma once
// A UDP socket opened and bound once at start-up that sends datagrams (MAVLink frames) to one
// fixed peer. send() never blocks and never allocates: if the kernel's socket buffer is full the
// datagram is dropped and counted, since a stale pose is worth less than the next one.

#include <cstddef>
#include <cstdint>
#include <span>
#include <string>

#include "flyvo/core/status.h"

namespace flyvo::output {

struct UdpSenderConfig {
  std::string dest_ip = "127.0.0.1";  // IPv4 dotted quad
  std::uint16_t dest_port = 14540;    // PX4's default offboard/companion port
  std::string bind_ip = "0.0.0.0";
  std::uint16_t bind_port = 0;  // 0: any free port
};

class UdpSender {
 public:
  // Errors name the offending address or the call the OS refused.
  static Result<UdpSender> open(const UdpSenderConfig& config);

  UdpSender(UdpSender&& other) noexcept;
  UdpSender& operator=(UdpSender&& other) noexcept;
  UdpSender(const UdpSender&) = delete;
  UdpSender& operator=(const UdpSender&) = delete;
  ~UdpSender();

  // True when the whole datagram was handed to the kernel. False when it was dropped (socket
  // buffer full, counted in dropped()) or the OS refused (counted in errors(); see lastErrno()).
  [[nodiscard]] bool send(std::span<const std::uint8_t> datagram) noexcept;

  std::uint64_t sent() const noexcept { return sent_; }
  std::uint64_t dropped() const noexcept { return dropped_; }
  std::uint64_t errors() const noexcept { return errors_; }
  int lastErrno() const noexcept { return last_errno_; }
  // The last failure as a Status, for logs (allocates; not for the send loop).
  Status lastError() const;
  std::uint16_t localPort() const noexcept { return local_port_; }

 private:
  UdpSender() = default;

  int fd_ = -1;
  std::uint32_t dest_addr_be_ = 0;  // network byte order
  std::uint16_t dest_port_be_ = 0;
  std::uint16_t local_port_ = 0;
  std::uint64_t sent_ = 0;
  std::uint64_t dropped_ = 0;
  std::uint64_t errors_ = 0;
  int last_errno_ = 0;
  std::string peer_;  // "ip:port", for messages
};

}  // namespace flyvo::output
