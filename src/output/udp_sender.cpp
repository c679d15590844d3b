#include "flyvo/output/udp_sender.h"

#include <arpa/inet.h>
#include <netinet/in.h>
#include <sys/socket.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <utility>

namespace flyvo::output {
namespace {

bool parseIpv4(const std::string& text, std::uint32_t& be) {
  in_addr a{};
  if (::inet_pton(AF_INET, text.c_str(), &a) != 1) return false;
  be = a.s_addr;
  return true;
}

Status osError(const std::string& what) { return Status(Errc::kIo, what + ": " + std::strerror(errno)); }

}  // namespace

Result<UdpSender> UdpSender::open(const UdpSenderConfig& config) {
  UdpSender s;
  if (!parseIpv4(config.dest_ip, s.dest_addr_be_)) {
    return Status(Errc::kInvalid, "udp dest_ip '" + config.dest_ip + "' is not an IPv4 address");
  }
  if (config.dest_port == 0) return Status(Errc::kInvalid, "udp dest_port must be 1..65535");
  std::uint32_t bind_be = 0;
  if (!parseIpv4(config.bind_ip, bind_be)) {
    return Status(Errc::kInvalid, "udp bind_ip '" + config.bind_ip + "' is not an IPv4 address");
  }
  s.dest_port_be_ = htons(config.dest_port);
  s.peer_ = config.dest_ip + ":" + std::to_string(config.dest_port);

  s.fd_ = ::socket(AF_INET, SOCK_DGRAM | SOCK_CLOEXEC, 0);
  if (s.fd_ < 0) return osError("udp socket()");
  sockaddr_in local{};
  local.sin_family = AF_INET;
  local.sin_addr.s_addr = bind_be;
  local.sin_port = htons(config.bind_port);
  if (::bind(s.fd_, reinterpret_cast<const sockaddr*>(&local), sizeof local) != 0) {
    return osError("udp bind(" + config.bind_ip + ":" + std::to_string(config.bind_port) + ")");
  }
  socklen_t len = sizeof local;
  if (::getsockname(s.fd_, reinterpret_cast<sockaddr*>(&local), &len) != 0) {
    return osError("udp getsockname()");
  }
  s.local_port_ = ntohs(local.sin_port);
  return s;
}

UdpSender::UdpSender(UdpSender&& other) noexcept { *this = std::move(other); }

UdpSender& UdpSender::operator=(UdpSender&& other) noexcept {
  if (this != &other) {
    if (fd_ >= 0) ::close(fd_);
    fd_ = std::exchange(other.fd_, -1);
    dest_addr_be_ = other.dest_addr_be_;
    dest_port_be_ = other.dest_port_be_;
    local_port_ = other.local_port_;
    sent_ = other.sent_;
    dropped_ = other.dropped_;
    errors_ = other.errors_;
    last_errno_ = other.last_errno_;
    peer_ = std::move(other.peer_);
  }
  return *this;
}

UdpSender::~UdpSender() {
  if (fd_ >= 0) ::close(fd_);
}

bool UdpSender::send(std::span<const std::uint8_t> datagram) noexcept {
  if (fd_ < 0) {
    ++errors_;
    last_errno_ = EBADF;
    return false;
  }
  sockaddr_in dest{};
  dest.sin_family = AF_INET;
  dest.sin_addr.s_addr = dest_addr_be_;
  dest.sin_port = dest_port_be_;
  const ssize_t n = ::sendto(fd_, datagram.data(), datagram.size(), MSG_DONTWAIT | MSG_NOSIGNAL,
                             reinterpret_cast<const sockaddr*>(&dest), sizeof dest);
  if (n == static_cast<ssize_t>(datagram.size())) {
    ++sent_;
    return true;
  }
  last_errno_ = n < 0 ? errno : EMSGSIZE;
  if (last_errno_ == EAGAIN || last_errno_ == EWOULDBLOCK || last_errno_ == ENOBUFS) {
    ++dropped_;
  } else {
    // ECONNREFUSED after an ICMP port-unreachable lands here too: nobody listens yet.
    ++errors_;
  }
  return false;
}

Status UdpSender::lastError() const {
  if (last_errno_ == 0) return Status::ok();
  return Status(Errc::kIo, "udp send to " + peer_ + ": " + std::strerror(last_errno_));
}

}  // namespace flyvo::output
