// The evaluation plot, drawn with OpenCV primitives so no plotting stack is needed on the
// robot or the CI machine.

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <string>
#include <vector>

#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "flyvo/eval/eval.h"

namespace flyvo::eval {
namespace {

const cv::Scalar kWhite(255, 255, 255);
const cv::Scalar kBlack(0, 0, 0);
const cv::Scalar kGrid(225, 225, 225);
const cv::Scalar kGtColour(40, 40, 40);       // BGR: near black
const cv::Scalar kEstColour(30, 110, 230);    // orange
const cv::Scalar kPosErrColour(200, 90, 20);  // blue
const cv::Scalar kRotErrColour(40, 150, 40);  // green
constexpr int kFont = cv::FONT_HERSHEY_SIMPLEX;
constexpr double kTickFont = 0.45;
constexpr double kLabelFont = 0.55;

std::string fmt(const char* format, double v) {
  char buf[64];
  std::snprintf(buf, sizeof(buf), format, v);
  return buf;
}

// A tick spacing of 1, 2 or 5 times a power of ten giving about `target` intervals.
double niceStep(double span, int target) {
  const double raw = span / target;
  const double p = std::pow(10.0, std::floor(std::log10(raw)));
  for (double m : {1.0, 2.0, 5.0}) {
    if (m * p >= raw) return m * p;
  }
  return 10.0 * p;
}

void text(cv::Mat& img, const std::string& s, cv::Point at, double size, const cv::Scalar& colour, int thickness = 1) {
  cv::putText(img, s, at, kFont, size, colour, thickness, cv::LINE_AA);
}

cv::Size textSize(const std::string& s, double size, int thickness = 1) {
  int baseline = 0;
  return cv::getTextSize(s, kFont, size, thickness, &baseline);
}

// A data window mapped into a pixel rectangle (y up).
struct Axes {
  cv::Rect area;
  double x0 = 0.0, x1 = 1.0, y0 = 0.0, y1 = 1.0;

  cv::Point2d map(double x, double y) const {
    return {area.x + (x - x0) / (x1 - x0) * area.width, area.y + area.height - (y - y0) / (y1 - y0) * area.height};
  }
  // cv::polylines takes integer points; 4 fractional bits keep anti-aliased lines smooth.
  cv::Point mapFixed(double x, double y) const {
    const cv::Point2d p = map(x, y);
    return {static_cast<int>(std::lround(p.x * 16.0)), static_cast<int>(std::lround(p.y * 16.0))};
  }
};

// Grows [lo, hi] a little, and to a minimum width so a flat series still gets an axis.
void pad(double* lo, double* hi, double fraction, double min_span) {
  double span = *hi - *lo;
  if (span < min_span) {
    const double mid = 0.5 * (*lo + *hi);
    *lo = mid - 0.5 * min_span;
    *hi = mid + 0.5 * min_span;
    span = min_span;
  }
  *lo -= fraction * span;
  *hi += fraction * span;
}

void drawAxes(cv::Mat& img, const Axes& ax, const std::string& x_label, const std::string& y_label,
              const std::string& title) {
  const double sx = niceStep(ax.x1 - ax.x0, 8);
  const double sy = niceStep(ax.y1 - ax.y0, 8);
  const int dx = std::max(0, static_cast<int>(-std::floor(std::log10(sx) + 1e-9)));
  const int dy = std::max(0, static_cast<int>(-std::floor(std::log10(sy) + 1e-9)));
  const std::string fx = "%." + std::to_string(dx) + "f";
  const std::string fy = "%." + std::to_string(dy) + "f";
  const int bottom = ax.area.y + ax.area.height;
  const int right = ax.area.x + ax.area.width;

  for (double x = std::ceil(ax.x0 / sx) * sx; x <= ax.x1 + 1e-9 * sx; x += sx) {
    const int px = static_cast<int>(std::lround(ax.map(x, ax.y0).x));
    cv::line(img, {px, ax.area.y}, {px, bottom}, kGrid, 1);
    cv::line(img, {px, bottom}, {px, bottom + 5}, kBlack, 1);
    const std::string s = fmt(fx.c_str(), std::abs(x) < 0.5 * sx ? 0.0 : x);
    const cv::Size ts = textSize(s, kTickFont);
    text(img, s, {px - ts.width / 2, bottom + 8 + ts.height}, kTickFont, kBlack);
  }
  int widest = 0;
  for (double y = std::ceil(ax.y0 / sy) * sy; y <= ax.y1 + 1e-9 * sy; y += sy) {
    const int py = static_cast<int>(std::lround(ax.map(ax.x0, y).y));
    cv::line(img, {ax.area.x, py}, {right, py}, kGrid, 1);
    cv::line(img, {ax.area.x - 5, py}, {ax.area.x, py}, kBlack, 1);
    const std::string s = fmt(fy.c_str(), std::abs(y) < 0.5 * sy ? 0.0 : y);
    const cv::Size ts = textSize(s, kTickFont);
    widest = std::max(widest, ts.width);
    text(img, s, {ax.area.x - 8 - ts.width, py + ts.height / 2}, kTickFont, kBlack);
  }
  cv::rectangle(img, ax.area, kBlack, 1);

  const cv::Size xs = textSize(x_label, kLabelFont);
  text(img, x_label, {ax.area.x + (ax.area.width - xs.width) / 2, bottom + 22 + 2 * xs.height}, kLabelFont, kBlack);
  // The y label goes above the tick labels, left-aligned: OpenCV cannot draw rotated text.
  text(img, y_label, {ax.area.x - 8 - widest, ax.area.y - 8}, kLabelFont, kBlack);
  const cv::Size tts = textSize(title, 0.65, 2);
  text(img, title, {ax.area.x + (ax.area.width - tts.width) / 2, ax.area.y - 30}, 0.65, kBlack, 2);
}

struct LegendEntry {
  std::string label;
  cv::Scalar colour;
};

void drawLegend(cv::Mat& img, const Axes& ax, const std::vector<LegendEntry>& entries) {
  int w = 0;
  for (const LegendEntry& e : entries) w = std::max(w, textSize(e.label, kTickFont).width);
  const int row = 20;
  const cv::Rect box(ax.area.x + ax.area.width - w - 52, ax.area.y + 8, w + 44,
                     row * static_cast<int>(entries.size()) + 8);
  cv::rectangle(img, box, kWhite, cv::FILLED);
  cv::rectangle(img, box, kBlack, 1);
  for (std::size_t i = 0; i < entries.size(); ++i) {
    const int y = box.y + 4 + row * static_cast<int>(i) + row / 2;
    cv::line(img, {box.x + 6, y}, {box.x + 30, y}, entries[i].colour, 2, cv::LINE_AA);
    text(img, entries[i].label, {box.x + 36, y + 5}, kTickFont, kBlack);
  }
}

void drawSeries(cv::Mat& img, const Axes& ax, const std::vector<double>& x, const std::vector<double>& y,
                const cv::Scalar& colour, int thickness) {
  std::vector<cv::Point> pts(x.size());
  for (std::size_t i = 0; i < x.size(); ++i) pts[i] = ax.mapFixed(x[i], y[i]);
  cv::polylines(img, pts, false, colour, thickness, cv::LINE_AA, 4);
}

void drawTopView(cv::Mat& img, const cv::Rect& area, const Metrics& m) {
  // The two world axes along which the ground truth spreads most.
  Eigen::Vector3d lo = m.errors.front().p_gt;
  Eigen::Vector3d hi = lo;
  for (const PoseError& e : m.errors) {
    lo = lo.cwiseMin(e.p_gt);
    hi = hi.cwiseMax(e.p_gt);
  }
  std::array<int, 3> order{0, 1, 2};
  const Eigen::Vector3d span = hi - lo;
  std::sort(order.begin(), order.end(), [&](int a, int b) { return span[a] > span[b]; });
  const int ax_h = std::min(order[0], order[1]);
  const int ax_v = std::max(order[0], order[1]);

  std::vector<double> gx, gy, ex, ey;
  for (const PoseError& e : m.errors) {
    gx.push_back(e.p_gt[ax_h]);
    gy.push_back(e.p_gt[ax_v]);
    ex.push_back(e.p_est_aligned[ax_h]);
    ey.push_back(e.p_est_aligned[ax_v]);
  }
  auto range = [](const std::vector<double>& a, const std::vector<double>& b, double* l, double* h) {
    *l = std::min(*std::min_element(a.begin(), a.end()), *std::min_element(b.begin(), b.end()));
    *h = std::max(*std::max_element(a.begin(), a.end()), *std::max_element(b.begin(), b.end()));
  };
  Axes ax;
  ax.area = area;
  range(gx, ex, &ax.x0, &ax.x1);
  range(gy, ey, &ax.y0, &ax.y1);
  // Equal metres per pixel on both axes: widen the narrower one about its centre.
  const double per_px = std::max({(ax.x1 - ax.x0) / area.width, (ax.y1 - ax.y0) / area.height, 1e-6});
  const double cx = 0.5 * (ax.x0 + ax.x1), cy = 0.5 * (ax.y0 + ax.y1);
  const double half_w = 0.5 * per_px * area.width * 1.08, half_h = 0.5 * per_px * area.height * 1.08;
  ax.x0 = cx - half_w;
  ax.x1 = cx + half_w;
  ax.y0 = cy - half_h;
  ax.y1 = cy + half_h;

  const char* names[3] = {"x", "y", "z"};
  drawAxes(img, ax, std::string(names[ax_h]) + " [m]", std::string(names[ax_v]) + " [m]",
           "Top view (aligned, " + std::string(alignModeName(m.alignment.mode)) + ")");
  drawSeries(img, ax, gx, gy, kGtColour, 3);
  drawSeries(img, ax, ex, ey, kEstColour, 2);
  const cv::Point2d start = ax.map(gx.front(), gy.front());
  cv::circle(img, start, 6, kGtColour, 2, cv::LINE_AA);
  text(img, "start", {static_cast<int>(start.x) + 8, static_cast<int>(start.y) - 8}, kTickFont, kBlack);
  drawLegend(img, ax, {{"ground truth", kGtColour}, {"estimate", kEstColour}});
}

void drawErrorOverTime(cv::Mat& img, const cv::Rect& area, const Metrics& m, bool rotation) {
  std::vector<double> t, v;
  const std::int64_t t0 = m.errors.front().t_ns;
  for (const PoseError& e : m.errors) {
    t.push_back(static_cast<double>(e.t_ns - t0) * 1e-9);
    v.push_back(rotation ? e.rotation_error_deg : e.position_error_m);
  }
  Axes ax;
  ax.area = area;
  ax.x0 = t.front();
  ax.x1 = t.back();
  pad(&ax.x0, &ax.x1, 0.0, 1e-3);
  ax.y0 = 0.0;
  ax.y1 = *std::max_element(v.begin(), v.end());
  if (!(ax.y1 > 0.0)) ax.y1 = 1e-3;
  ax.y1 *= 1.3;  // headroom so the legend does not hide the top of the curve
  const ErrorStats& st = rotation ? m.ate_rotation_deg : m.ate_position_m;
  const cv::Scalar colour = rotation ? kRotErrColour : kPosErrColour;
  drawAxes(img, ax, "time since first match [s]", rotation ? "rotation error [deg]" : "position error [m]",
           rotation ? "Rotation error" : "Position error (ATE)");
  // RMSE as a dashed reference line.
  const double py = ax.map(0.0, st.rmse).y;
  for (int x = area.x; x < area.x + area.width; x += 12) {
    cv::line(img, cv::Point2d(x, py), cv::Point2d(std::min(x + 6, area.x + area.width), py), kBlack, 1, cv::LINE_AA);
  }
  drawSeries(img, ax, t, v, colour, 2);
  const std::string unit = rotation ? " deg" : " m";
  const char* f = rotation ? "%.3f" : "%.4f";
  drawLegend(img, ax,
             {{rotation ? "rotation error" : "position error", colour}, {"RMSE " + fmt(f, st.rmse) + unit, kBlack}});
}

}  // namespace

Status writePlotPng(const Metrics& m, const std::string& path) {
  if (m.errors.empty()) return {Errc::kInvalid, path + ": no matched poses to plot"};
  try {
    cv::Mat img(940, 1700, CV_8UC3, kWhite);
    drawTopView(img, cv::Rect(110, 90, 720, 720), m);
    drawErrorOverTime(img, cv::Rect(1010, 90, 640, 300), m, false);
    drawErrorOverTime(img, cv::Rect(1010, 520, 640, 290), m, true);
    const std::string caption = "ATE RMSE " + fmt("%.4f", m.ate_position_m.rmse) + " m over " +
                                fmt("%.2f", m.path_length_m) + " m path (" + fmt("%.3f", m.ate_percent_of_path) +
                                " %), " + std::to_string(m.matched) + " poses, scale " +
                                fmt("%.4f", m.alignment.T_gt_est.scale);
    text(img, caption, {110, 920}, kLabelFont, kBlack);
    if (!cv::imwrite(path, img)) {
      return {Errc::kIo, path + ": OpenCV could not write the PNG (folder missing or not writable?)"};
    }
  } catch (const cv::Exception& e) {
    return {Errc::kIo, path + ": OpenCV failed: " + e.what()};
  }
  return Status::ok();
}

}  // namespace flyvo::eval
