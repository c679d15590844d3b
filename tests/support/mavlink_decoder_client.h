#pragma once
// Test support: the client side of the independent MAVLink decoder (node-mavlink, in
// tests/output/mavlink_decoder/decoder.js). Starts the Node.js process, reads its JSON lines
// (one per datagram, see decoder.js) and parses them. Header-only; link the interface target
// flyvo::mavlink_decoder_client, which also defines FLYVO_MAVLINK_DECODER_DIR.

#include <fcntl.h>
#include <poll.h>
#include <signal.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <map>
#include <optional>
#include <string>
#include <vector>

extern char** environ;

namespace flyvo::testsupport {

// ---- a small JSON reader for the decoder's flat lines -----------------------------------

struct JsonValue {
  enum class Kind { kNull, kBool, kNumber, kString, kArray } kind = Kind::kNull;
  double number = 0.0;
  bool boolean = false;
  std::string text;  // strings, and numbers as written
  std::vector<JsonValue> items;
};
using JsonObject = std::map<std::string, JsonValue>;

class JsonReader {
 public:
  explicit JsonReader(const std::string& s) : s_(s) {}

  std::optional<JsonObject> object() {
    JsonObject out;
    if (!eat('{')) return std::nullopt;
    if (eat('}')) return out;
    do {
      std::string key;
      if (!string(key) || !eat(':')) return std::nullopt;
      auto v = value();
      if (!v) return std::nullopt;
      out[key] = std::move(*v);
    } while (eat(','));
    if (!eat('}')) return std::nullopt;
    return out;
  }

 private:
  void skip() {
    while (i_ < s_.size() && (s_[i_] == ' ' || s_[i_] == '\r')) ++i_;
  }
  bool eat(char c) {
    skip();
    if (i_ < s_.size() && s_[i_] == c) {
      ++i_;
      return true;
    }
    return false;
  }
  bool string(std::string& out) {
    if (!eat('"')) return false;
    while (i_ < s_.size() && s_[i_] != '"') {
      if (s_[i_] == '\\') ++i_;  // the decoder writes no escapes that matter here
      if (i_ < s_.size()) out += s_[i_++];
    }
    return eat('"');
  }
  std::optional<JsonValue> value() {
    skip();
    JsonValue v;
    if (i_ >= s_.size()) return std::nullopt;
    const char c = s_[i_];
    if (c == '"') {
      v.kind = JsonValue::Kind::kString;
      if (!string(v.text)) return std::nullopt;
    } else if (c == '[') {
      ++i_;
      v.kind = JsonValue::Kind::kArray;
      if (!eat(']')) {
        do {
          auto item = value();
          if (!item) return std::nullopt;
          v.items.push_back(std::move(*item));
        } while (eat(','));
        if (!eat(']')) return std::nullopt;
      }
    } else if (s_.compare(i_, 4, "null") == 0) {
      i_ += 4;
    } else if (s_.compare(i_, 4, "true") == 0 || s_.compare(i_, 5, "false") == 0) {
      v.kind = JsonValue::Kind::kBool;
      v.boolean = s_[i_] == 't';
      i_ += v.boolean ? 4 : 5;
    } else {
      const char* begin = s_.c_str() + i_;
      char* end = nullptr;
      v.number = std::strtod(begin, &end);
      if (end == begin) return std::nullopt;
      v.kind = JsonValue::Kind::kNumber;
      v.text.assign(begin, static_cast<std::size_t>(end - begin));
      i_ += static_cast<std::size_t>(end - begin);
    }
    return v;
  }

  const std::string& s_;
  std::size_t i_ = 0;
};

// ---- the decoder process --------------------------------------------------------------------

inline std::optional<std::string> findInPath(const char* exe) {
  const char* path = std::getenv("PATH");
  if (path == nullptr) return std::nullopt;
  std::string p(path);
  std::size_t start = 0;
  while (start <= p.size()) {
    const std::size_t end = p.find(':', start);
    const std::string dir = p.substr(start, end == std::string::npos ? std::string::npos : end - start);
    if (!dir.empty()) {
      const std::string candidate = dir + "/" + exe;
      if (::access(candidate.c_str(), X_OK) == 0) return candidate;
    }
    if (end == std::string::npos) break;
    start = end + 1;
  }
  return std::nullopt;
}

// Runs node on the decoder script with stdout on a pipe; kills it (by its pid) if the test
// ends early.
class DecoderProcess {
 public:
  ~DecoderProcess() {
    if (pid_ > 0) {
      ::kill(pid_, SIGKILL);
      int status = 0;
      ::waitpid(pid_, &status, 0);
    }
    if (fd_ >= 0) ::close(fd_);
  }

  // The decoder gives up after `timeout` (pass it through hangGuard()).
  bool start(const std::string& node, const std::string& script, int expect, std::chrono::milliseconds timeout) {
    int pipefd[2];
    if (::pipe2(pipefd, O_CLOEXEC) != 0) return false;
    posix_spawn_file_actions_t actions;
    posix_spawn_file_actions_init(&actions);
    posix_spawn_file_actions_adddup2(&actions, pipefd[1], STDOUT_FILENO);
    const std::string expect_s = std::to_string(expect);
    const std::string timeout_s = std::to_string(timeout.count());
    std::vector<char*> argv = {const_cast<char*>(node.c_str()),
                               const_cast<char*>(script.c_str()),
                               const_cast<char*>("--expect"),
                               const_cast<char*>(expect_s.c_str()),
                               const_cast<char*>("--timeout-ms"),
                               const_cast<char*>(timeout_s.c_str()),
                               nullptr};
    const int rc = ::posix_spawn(&pid_, node.c_str(), &actions, nullptr, argv.data(), environ);
    posix_spawn_file_actions_destroy(&actions);
    ::close(pipefd[1]);
    fd_ = pipefd[0];
    if (rc != 0) pid_ = -1;
    return rc == 0;
  }

  // Next full line, or nullopt at EOF or when the deadline passes.
  std::optional<std::string> readLine(std::chrono::steady_clock::time_point deadline) {
    for (;;) {
      const std::size_t nl = buffer_.find('\n');
      if (nl != std::string::npos) {
        std::string line = buffer_.substr(0, nl);
        buffer_.erase(0, nl + 1);
        return line;
      }
      const auto left =
          std::chrono::duration_cast<std::chrono::milliseconds>(deadline - std::chrono::steady_clock::now());
      if (left.count() <= 0) return std::nullopt;
      pollfd pfd{fd_, POLLIN, 0};
      const int pr = ::poll(&pfd, 1, static_cast<int>(left.count()));
      if (pr <= 0) return std::nullopt;
      char chunk[4096];
      const ssize_t n = ::read(fd_, chunk, sizeof chunk);
      if (n <= 0) return std::nullopt;
      buffer_.append(chunk, static_cast<std::size_t>(n));
    }
  }

  // Exit status once the process is done, or -1 if it is still running at the deadline.
  int wait(std::chrono::steady_clock::time_point deadline) {
    while (pid_ > 0) {
      int status = 0;
      const pid_t r = ::waitpid(pid_, &status, WNOHANG);
      if (r == pid_) {
        pid_ = -1;
        return WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status);
      }
      if (std::chrono::steady_clock::now() > deadline) return -1;
      ::usleep(10'000);
    }
    return -1;
  }

 private:
  pid_t pid_ = -1;
  int fd_ = -1;
  std::string buffer_;
};

// A field as a number (NaN when absent) or as text (empty when absent).
inline double num(const JsonObject& o, const std::string& key) {
  auto it = o.find(key);
  return it == o.end() ? std::nan("") : it->second.number;
}
inline std::string str(const JsonObject& o, const std::string& key) {
  auto it = o.find(key);
  return it == o.end() ? std::string() : it->second.text;
}

// The node binary when the decoder can run, else nullopt with the reason for a GTEST_SKIP.
inline std::optional<std::string> findDecoder(std::string* why_not) {
  const std::filesystem::path dir = FLYVO_MAVLINK_DECODER_DIR;
  auto node = findInPath("node");
  if (!node) {
    *why_not = "node (Node.js) not found in PATH: independent MAVLink decoder check skipped";
    return std::nullopt;
  }
  if (!std::filesystem::exists(dir / "node_modules" / "node-mavlink" / "package.json")) {
    *why_not =
        "npm package node-mavlink not installed in " + dir.string() + ": run tests/output/mavlink_decoder/install.sh";
    return std::nullopt;
  }
  return node;
}

inline std::string decoderScript() {
  return (std::filesystem::path(FLYVO_MAVLINK_DECODER_DIR) / "decoder.js").string();
}

// Reads lines until the decoder says which port it listens on; 0 if it never does.
inline int waitForDecoderPort(DecoderProcess& decoder, std::chrono::steady_clock::time_point deadline) {
  for (;;) {
    auto line = decoder.readLine(deadline);
    if (!line) return 0;
    JsonReader r(*line);
    auto o = r.object();
    if (o && o->count("listening")) return static_cast<int>(num(*o, "listening"));
  }
}

}  // namespace flyvo::testsupport
