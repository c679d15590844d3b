#pragma once
// One description per config struct: each key's name, type (the field's own), default (the
// struct's in-class initialiser), range, unit and help, written once beside the struct as
//
//   template <class V, class C>
//     requires config::Describes<C, TrackerConfig>
//   void visitParams(V& v, C& c) {
//     v(c.min_inliers, {.key = "min_inliers", .lo = 6, .hi = 10000, .help = "..."});
//     ...
//   }
//
// and visited by whoever needs the keys: the struct's validate() (RangeCheck, below), the YAML
// reader and the printer (flyvo/config/table.h, flyvo/config/yaml/reader.h). `C` is the struct or
// the const struct, so validate() visits without a copy. A key may be dotted ("align.max_level")
// for a field of a nested struct that has no description of its own; a nested struct that has
// one is visited with v.section("name", c.sub), found by argument-dependent lookup.
//
// A rule between keys goes last, as v.rule(holds, key, value, "must be below pyramid_levels",
// other): it names the key it is about, so config::locate() can point at that key's line.
// validate() is config::check(*this, "TrackerConfig."): the ranges, then the rules; it
// allocates nothing unless it fails.

#include <concepts>
#include <cstdint>
#include <limits>
#include <span>
#include <string>
#include <type_traits>

#include "flyvo/core/status.h"

namespace flyvo::config {

inline constexpr double kNoLimit = std::numeric_limits<double>::infinity();

// How a string (or an enum) is read; numbers and booleans are kValue.
enum class Kind : std::uint8_t {
  kValue,
  kChoice,      // one of `choices` (a string, or an enum whose values index `choices`)
  kInputFile,   // a path that must name an existing file
  kInputPath,   // a path that must exist (a file or a folder)
  kOutputFile,  // a path whose folder must exist
  kAddress,     // an IPv4 address a.b.c.d
};

struct Param {
  const char* key = "";
  double lo = -kNoLimit;  // numbers: the range, an end excluded when its *_open is set
  double hi = kNoLimit;
  bool lo_open = false;
  bool hi_open = false;
  const char* unit = "";
  const char* help = "";
  Kind kind = Kind::kValue;
  std::span<const char* const> choices = {};
  unsigned scope = 0;  // a mask whose bits the document names (the camera backends); 0: always
};

template <class C, class T>
concept Describes = std::same_as<std::remove_const_t<C>, T>;

template <class T>
concept Number = std::is_arithmetic_v<T> && !std::same_as<T, bool>;

bool inRange(const Param& p, double v);
// "[2, 6]", "(0, 1]", "> 0", "<= 64"; empty for an unbounded number.
std::string rangeText(const Param& p);
// The shortest text that reads back to v; a whole number as an integer.
std::string numberText(double v);

// Checks every number of a description against its range and every rule, and keeps the first
// failure: "<prefix><section.>key = value, must be in <range> <unit>", or
// "<prefix><section.>key = value <what>[ = other]" for a rule.
class RangeCheck {
 public:
  explicit RangeCheck(const char* prefix) : prefix_(prefix) {}

  void rule(bool holds, const char* key, double value, const char* what) {
    if (!holds && !failed_) fail(key, value, what, nullptr);
  }
  void rule(bool holds, const char* key, double value, const char* what, double other) {
    if (!holds && !failed_) fail(key, value, what, &other);
  }

  template <class T>
  void operator()(const T& value, const Param& p) {
    if constexpr (Number<T>) {
      if (!failed_ && !inRange(p, static_cast<double>(value))) fail(p, static_cast<double>(value));
    }
  }
  template <class C>
  void section(const char* name, const C& sub) {
    if (depth_ < kMaxDepth) sections_[depth_] = name;
    ++depth_;
    visitParams(*this, sub);
    --depth_;
  }

  Status status() const { return failed_ ? Status(Errc::kInvalid, message_) : Status::ok(); }

 private:
  static constexpr int kMaxDepth = 4;
  void fail(const Param& p, double value);
  void fail(const char* key, double value, const char* what, const double* other);
  std::string keyPath(const char* key) const;

  const char* prefix_;
  const char* sections_[kMaxDepth] = {};
  int depth_ = 0;
  bool failed_ = false;
  std::string message_;
};

template <class C>
Status check(const C& c, const char* prefix) {
  RangeCheck check(prefix);
  visitParams(check, c);
  return check.status();
}

}  // namespace flyvo::config
