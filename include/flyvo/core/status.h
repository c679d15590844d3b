#pragma once
// Status and Result: how flyvo reports what went wrong, and where, without exceptions.
//
// Errors carry a human-readable message that names the file, line or key at fault. Building
// an Ok status allocates nothing, so hot paths may return Status; a failing path may
// allocate for its message, since failures are not steady-state work.

#include <optional>
#include <string>
#include <utility>

namespace flyvo {

enum class Errc {
  kOk = 0,
  kNotFound,     // a file, folder, key or device that should exist does not
  kCorrupt,      // the bytes are there but do not parse (bad PNG, truncated line, checksum)
  kInvalid,      // parsed, but the value breaks a rule (out of range, non-monotonic, size mismatch)
  kUnsupported,  // a format, model or option flyvo does not handle
  kIo,           // the operating system refused (read, write, ioctl)
  kTimeout,
  kDisconnected,  // a device went away mid-stream
  kEndOfStream,
  kFull,  // a fixed-capacity pool or ring has no room
};

const char* errcName(Errc code);

class [[nodiscard]] Status {
 public:
  Status() = default;
  Status(Errc code, std::string message) : code_(code), message_(std::move(message)) {}

  static Status ok() { return {}; }

  bool isOk() const { return code_ == Errc::kOk; }
  explicit operator bool() const { return isOk(); }
  Errc code() const { return code_; }
  const std::string& message() const { return message_; }

  // "kind: message", for logs and CLI output.
  std::string toString() const;

 private:
  Errc code_ = Errc::kOk;
  std::string message_;
};

// A value or the Status that explains its absence.
template <typename T>
class [[nodiscard]] Result {
 public:
  Result(T value) : value_(std::move(value)) {}          // NOLINT(google-explicit-constructor)
  Result(Status status) : status_(std::move(status)) {}  // NOLINT(google-explicit-constructor)

  bool isOk() const { return value_.has_value(); }
  explicit operator bool() const { return isOk(); }
  const Status& status() const { return status_; }

  T& value() & { return *value_; }
  const T& value() const& { return *value_; }
  T&& value() && { return std::move(*value_); }
  T* operator->() { return &*value_; }
  const T* operator->() const { return &*value_; }
  T& operator*() { return *value_; }
  const T& operator*() const { return *value_; }

 private:
  std::optional<T> value_;
  Status status_;
};

}  // namespace flyvo
