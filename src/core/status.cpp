#include "flyvo/core/status.h"

namespace flyvo {

const char* errcName(Errc code) {
  switch (code) {
    case Errc::kOk: return "ok";
    case Errc::kNotFound: return "not found";
    case Errc::kCorrupt: return "corrupt";
    case Errc::kInvalid: return "invalid";
    case Errc::kUnsupported: return "unsupported";
    case Errc::kIo: return "i/o error";
    case Errc::kTimeout: return "timeout";
    case Errc::kDisconnected: return "disconnected";
    case Errc::kEndOfStream: return "end of stream";
    case Errc::kFull: return "full";
  }
  return "unknown";
}

std::string Status::toString() const {
  if (isOk()) return "ok";
  return std::string(errcName(code_)) + ": " + message_;
}

}  // namespace flyvo
