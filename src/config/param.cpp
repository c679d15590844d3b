#include "flyvo/config/param.h"

#include <charconv>
#include <cmath>

namespace flyvo::config {

bool inRange(const Param& p, double v) {
  if (std::isnan(v)) return false;
  if (p.lo_open ? !(v > p.lo) : !(v >= p.lo)) return false;
  if (p.hi_open ? !(v < p.hi) : !(v <= p.hi)) return false;
  return true;
}

std::string numberText(double v) {
  char buf[32];
  // Whole numbers as integers ("100000", not the shorter "1e+05"): counts read as counts.
  const bool whole = std::isfinite(v) && std::fabs(v) < 1e15 && v == std::trunc(v);
  const auto r = whole ? std::to_chars(buf, buf + sizeof buf, v, std::chars_format::fixed, 0)
                       : std::to_chars(buf, buf + sizeof buf, v);
  return std::string(buf, r.ptr);
}

std::string rangeText(const Param& p) {
  const bool lo = std::isfinite(p.lo);
  const bool hi = std::isfinite(p.hi);
  std::string out;
  if (lo && hi) {
    out += p.lo_open ? '(' : '[';
    out += numberText(p.lo);
    out += ", ";
    out += numberText(p.hi);
    out += p.hi_open ? ')' : ']';
  } else if (lo) {
    out += p.lo_open ? "> " : ">= ";
    out += numberText(p.lo);
  } else if (hi) {
    out += p.hi_open ? "< " : "<= ";
    out += numberText(p.hi);
  }
  return out;
}

std::string RangeCheck::keyPath(const char* key) const {
  std::string path = prefix_;
  for (int i = 0; i < depth_ && i < kMaxDepth; ++i) path += std::string(sections_[i]) + ".";
  return path + key;
}

void RangeCheck::fail(const Param& p, double value) {
  failed_ = true;
  const std::string range = rangeText(p);
  const bool interval = !range.empty() && (range.front() == '[' || range.front() == '(');
  message_ = keyPath(p.key) + " = " + numberText(value) + ", must be " +
             (range.empty() ? "a number" : (interval ? "in " : "") + range) +
             (*p.unit != '\0' ? std::string(" ") + p.unit : "");
}

void RangeCheck::fail(const char* key, double value, const char* what, const double* other) {
  failed_ = true;
  message_ = keyPath(key) + " = " + numberText(value) + " " + what;
  if (other != nullptr) message_ += " = " + numberText(*other);
}

}  // namespace flyvo::config
