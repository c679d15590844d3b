#include "flyvo/camera/camera_model.h"

#include <cmath>
#include <cstdio>
#include <string>

namespace flyvo {
namespace {

double det2(const Eigen::Matrix2d& m) { return m(0, 0) * m(1, 1) - m(0, 1) * m(1, 0); }

constexpr double kHalfPi = 1.57079632679489661923;

// Normalised-plane residual at which the undistortion counts as converged: 1e-12 times a
// focal length of a few hundred pixels is far below the 1e-6 px the tracker needs.
constexpr double kUndistortTol = 1e-12;
constexpr int kMaxUndistortIterations = 50;

// Distorted normalised coordinates and d(xd, yd)/d(x, y) for radial-tangential. Returns false
// where the map folds over (radial factor or Jacobian determinant not positive): beyond that
// radius several 3-D directions share a pixel, so neither projection nor inversion is unique.
bool distortRadTan(const std::array<double, 4>& d, double x, double y, double* xd, double* yd, Eigen::Matrix2d* J) {
  const double k1 = d[0], k2 = d[1], p1 = d[2], p2 = d[3];
  const double x2 = x * x, y2 = y * y, xy = x * y;
  const double r2 = x2 + y2;
  const double radial = 1.0 + r2 * (k1 + k2 * r2);
  *xd = x * radial + 2.0 * p1 * xy + p2 * (r2 + 2.0 * x2);
  *yd = y * radial + p1 * (r2 + 2.0 * y2) + 2.0 * p2 * xy;
  const double dradial_dr2 = k1 + 2.0 * k2 * r2;
  const double off = 2.0 * xy * dradial_dr2 + 2.0 * p1 * x + 2.0 * p2 * y;
  Eigen::Matrix2d Jd;
  Jd(0, 0) = radial + 2.0 * x2 * dradial_dr2 + 2.0 * p1 * y + 6.0 * p2 * x;
  Jd(0, 1) = off;
  Jd(1, 0) = off;
  Jd(1, 1) = radial + 2.0 * y2 * dradial_dr2 + 6.0 * p1 * y + 2.0 * p2 * x;
  if (J != nullptr) *J = Jd;
  return radial > 0.0 && det2(Jd) > 0.0;
}

// theta_d(theta) of the equidistant model and its derivative.
void equidistantPoly(const std::array<double, 4>& d, double theta, double* theta_d, double* dtheta_d) {
  const double t2 = theta * theta;
  const double poly = 1.0 + t2 * (d[0] + t2 * (d[1] + t2 * (d[2] + t2 * d[3])));
  const double dpoly = 1.0 + t2 * (3.0 * d[0] + t2 * (5.0 * d[1] + t2 * (7.0 * d[2] + t2 * 9.0 * d[3])));
  *theta_d = theta * poly;
  *dtheta_d = dpoly;
}

// A radial model (xd, yd) = s(r) (x, y) and its Jacobian s I + (s'(r) / r) [x y]^T [x y].
void applyRadialScale(double s, double ds_over_r, double x, double y, double* xd, double* yd, Eigen::Matrix2d* J) {
  *xd = s * x;
  *yd = s * y;
  if (J != nullptr) {
    (*J)(0, 0) = s + ds_over_r * x * x;
    (*J)(0, 1) = ds_over_r * x * y;
    (*J)(1, 0) = (*J)(0, 1);
    (*J)(1, 1) = s + ds_over_r * y * y;
  }
}

// Equidistant distortion of a normalised point, with d(xd, yd)/d(x, y). False where theta_d
// stops increasing with theta (the model is not invertible there).
bool distortEquidistant(const std::array<double, 4>& d, double x, double y, double* xd, double* yd,
                        Eigen::Matrix2d* J) {
  const double r2 = x * x + y * y;
  const double r = std::sqrt(r2);
  const double theta = std::atan(r);
  double theta_d = 0.0, dtheta_d = 0.0;
  equidistantPoly(d, theta, &theta_d, &dtheta_d);
  // xd = s(r) * x with s = theta_d / r; J = s I + (s'(r) / r) [x y]^T [x y].
  double s = 0.0, ds_over_r = 0.0;
  if (r < 1e-8) {
    // Series at r = 0: theta_d = r + (k1 - 1/3) r^3 + O(r^5).
    s = 1.0 + (d[0] - 1.0 / 3.0) * r2;
    ds_over_r = 2.0 * (d[0] - 1.0 / 3.0);
  } else {
    s = theta_d / r;
    const double dtheta_d_dr = dtheta_d / (1.0 + r2);
    ds_over_r = (dtheta_d_dr * r - theta_d) / (r2 * r);
  }
  applyRadialScale(s, ds_over_r, x, y, xd, yd, J);
  return dtheta_d > 0.0;
}

// Field-of-view model: r_d = atan(a r) / omega with a = 2 tan(omega / 2). It increases with r
// for every omega in (0, pi), so projection is always invertible.
void distortFov(double omega, double x, double y, double* xd, double* yd, Eigen::Matrix2d* J) {
  const double a = 2.0 * std::tan(0.5 * omega);
  const double r2 = x * x + y * y;
  const double r = std::sqrt(r2);
  double s = 0.0, ds_over_r = 0.0;
  if (r < 1e-8) {
    // Series at r = 0: atan(a r) = a r - (a r)^3 / 3 + O(r^5).
    s = a / omega * (1.0 - a * a * r2 / 3.0);
    ds_over_r = -2.0 * a * a * a / (3.0 * omega);
  } else {
    const double r_d = std::atan(a * r) / omega;
    const double dr_d_dr = a / (omega * (1.0 + a * a * r2));
    s = r_d / r;
    ds_over_r = (dr_d_dr * r - r_d) / (r2 * r);
  }
  applyRadialScale(s, ds_over_r, x, y, xd, yd, J);
}

bool finite(double v) { return std::isfinite(v); }

// Shortest form that still shows what was typed ("-457.296", not "-457.296000").
std::string num(double v) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.10g", v);
  return buf;
}

}  // namespace

const char* distortionModelName(DistortionModel model) {
  switch (model) {
    case DistortionModel::kNone: return "none";
    case DistortionModel::kRadTan: return "radial-tangential";
    case DistortionModel::kEquidistant: return "equidistant";
    case DistortionModel::kFov: return "fov";
  }
  return "unknown";
}

Status CameraModel::validate() const {
  if (width <= 0 || height <= 0) {
    return {Errc::kInvalid, "image size " + std::to_string(width) + "x" + std::to_string(height) + " must be positive"};
  }
  if (!finite(fx) || fx <= 0.0) {
    return {Errc::kInvalid, "fx = " + num(fx) + " must be a positive focal length"};
  }
  if (!finite(fy) || fy <= 0.0) {
    return {Errc::kInvalid, "fy = " + num(fy) + " must be a positive focal length"};
  }
  // A principal point outside the image is almost always a unit or ordering mistake
  // (e.g. cx and cy swapped, or intrinsics of another resolution).
  if (!finite(cx) || cx < 0.0 || cx > width) {
    return {Errc::kInvalid, "cx = " + num(cx) + " is outside the image width " + std::to_string(width)};
  }
  if (!finite(cy) || cy < 0.0 || cy > height) {
    return {Errc::kInvalid, "cy = " + num(cy) + " is outside the image height " + std::to_string(height)};
  }
  switch (distortion) {
    case DistortionModel::kNone:
    case DistortionModel::kRadTan:
    case DistortionModel::kEquidistant: break;
    case DistortionModel::kFov:
      if (!finite(d[0]) || !(d[0] > 0.0) || !(d[0] < 2.0 * kHalfPi)) {
        return {Errc::kInvalid, "fov distortion omega = " + num(d[0]) + " must be in (0, pi) radians"};
      }
      if (d[1] != 0.0 || d[2] != 0.0 || d[3] != 0.0) {
        return {Errc::kInvalid, "fov distortion takes one coefficient (omega); coefficients 1..3 must be 0"};
      }
      break;
    default:
      return {Errc::kUnsupported, "distortion model " + std::to_string(static_cast<int>(distortion)) + " is unknown"};
  }
  for (std::size_t i = 0; i < d.size(); ++i) {
    if (!finite(d[i])) {
      return {Errc::kInvalid, "distortion coefficient " + std::to_string(i) + " is not finite"};
    }
  }
  return Status::ok();
}

bool CameraModel::project(const Eigen::Vector3d& p_c, Eigen::Vector2d* uv, Eigen::Matrix<double, 2, 3>* J_uv_p) const {
  const double z = p_c.z();
  if (!(z > 0.0)) return false;
  const double inv_z = 1.0 / z;
  const double x = p_c.x() * inv_z;
  const double y = p_c.y() * inv_z;

  double xd = x, yd = y;
  Eigen::Matrix2d J_d = Eigen::Matrix2d::Identity();
  Eigen::Matrix2d* J_d_ptr = J_uv_p != nullptr ? &J_d : nullptr;
  switch (distortion) {
    case DistortionModel::kNone: break;
    case DistortionModel::kRadTan:
      if (!distortRadTan(d, x, y, &xd, &yd, J_d_ptr)) return false;
      break;
    case DistortionModel::kEquidistant:
      if (!distortEquidistant(d, x, y, &xd, &yd, J_d_ptr)) return false;
      break;
    case DistortionModel::kFov: distortFov(d[0], x, y, &xd, &yd, J_d_ptr); break;
  }
  if (uv != nullptr) *uv = Eigen::Vector2d(fx * xd + cx, fy * yd + cy);
  if (J_uv_p != nullptr) {
    // d(x, y)/d(p_c) of the perspective division.
    Eigen::Matrix<double, 2, 3> J_xy_p;
    J_xy_p << inv_z, 0.0, -x * inv_z, 0.0, inv_z, -y * inv_z;
    Eigen::Matrix2d J_uv_d;
    J_uv_d.row(0) = fx * J_d.row(0);
    J_uv_d.row(1) = fy * J_d.row(1);
    *J_uv_p = J_uv_d * J_xy_p;
  }
  return true;
}

bool CameraModel::unproject(const Eigen::Vector2d& uv, Eigen::Vector3d* bearing) const {
  const double xd = (uv.x() - cx) / fx;
  const double yd = (uv.y() - cy) / fy;
  if (!finite(xd) || !finite(yd)) return false;

  switch (distortion) {
    case DistortionModel::kNone: {
      if (bearing != nullptr) *bearing = Eigen::Vector3d(xd, yd, 1.0).normalized();
      return true;
    }
    case DistortionModel::kRadTan: {
      // Newton on the 2x2 system distort(x, y) = (xd, yd), starting from the distorted point,
      // with step halving so that a poor start near the fold cannot run away.
      double x = xd, y = yd;
      double fxd = 0.0, fyd = 0.0;
      Eigen::Matrix2d J;
      distortRadTan(d, x, y, &fxd, &fyd, &J);
      double ex = fxd - xd, ey = fyd - yd;
      double err2 = ex * ex + ey * ey;
      for (int it = 0; it < kMaxUndistortIterations && err2 > kUndistortTol * kUndistortTol; ++it) {
        const double det = det2(J);
        if (!(std::abs(det) > 1e-300)) return false;
        // Solve J * step = -e by Cramer's rule (2x2, no temporaries).
        double sx = -(J(1, 1) * ex - J(0, 1) * ey) / det;
        double sy = -(-J(1, 0) * ex + J(0, 0) * ey) / det;
        bool improved = false;
        for (int half = 0; half < 30; ++half) {
          const double nx = x + sx, ny = y + sy;
          Eigen::Matrix2d Jn;
          distortRadTan(d, nx, ny, &fxd, &fyd, &Jn);
          const double nex = fxd - xd, ney = fyd - yd;
          const double nerr2 = nex * nex + ney * ney;
          if (nerr2 < err2) {
            x = nx;
            y = ny;
            ex = nex;
            ey = ney;
            err2 = nerr2;
            J = Jn;
            improved = true;
            break;
          }
          sx *= 0.5;
          sy *= 0.5;
        }
        if (!improved) break;  // at the limit of double precision
      }
      if (!(err2 <= kUndistortTol * kUndistortTol)) return false;
      // A solution on the folded branch would project back to the same pixel but is not the
      // direction the lens imaged; reject it like project() does.
      if (!distortRadTan(d, x, y, &fxd, &fyd, nullptr)) return false;
      if (bearing != nullptr) *bearing = Eigen::Vector3d(x, y, 1.0).normalized();
      return true;
    }
    case DistortionModel::kEquidistant: {
      const double theta_d = std::sqrt(xd * xd + yd * yd);
      if (theta_d < 1e-15) {
        if (bearing != nullptr) *bearing = Eigen::Vector3d(xd, yd, 1.0).normalized();
        return true;
      }
      // Newton on theta_d(theta) = theta_d, theta kept in [0, pi/2) (points in front).
      double theta = theta_d < kHalfPi ? theta_d : 0.5 * kHalfPi;
      double f = 0.0, df = 0.0;
      equidistantPoly(d, theta, &f, &df);
      double err = f - theta_d;
      for (int it = 0; it < kMaxUndistortIterations && std::abs(err) > kUndistortTol; ++it) {
        if (!(df > 0.0)) return false;
        double step = -err / df;
        bool improved = false;
        for (int half = 0; half < 30; ++half) {
          double next = theta + step;
          if (next < 0.0) next = 0.0;
          if (next >= kHalfPi) next = 0.5 * (theta + kHalfPi);
          double fn = 0.0, dfn = 0.0;
          equidistantPoly(d, next, &fn, &dfn);
          const double errn = fn - theta_d;
          if (std::abs(errn) < std::abs(err)) {
            theta = next;
            f = fn;
            df = dfn;
            err = errn;
            improved = true;
            break;
          }
          step *= 0.5;
        }
        if (!improved) break;
      }
      if (!(std::abs(err) <= kUndistortTol) || !(df > 0.0) || !(theta < kHalfPi)) return false;
      if (bearing != nullptr) {
        const double s = std::sin(theta) / theta_d;
        *bearing = Eigen::Vector3d(xd * s, yd * s, std::cos(theta));
      }
      return true;
    }
    case DistortionModel::kFov: {
      // Closed form: r = tan(omega r_d) / (2 tan(omega / 2)). Pixels with omega r_d at or past
      // pi/2 are rays at or beyond 90 degrees: no preimage in front of the camera.
      const double omega = d[0];
      const double r_d = std::sqrt(xd * xd + yd * yd);
      if (r_d < 1e-15) {
        if (bearing != nullptr) *bearing = Eigen::Vector3d(xd, yd, 1.0).normalized();
        return true;
      }
      if (!(omega * r_d < kHalfPi)) return false;
      const double r = std::tan(omega * r_d) / (2.0 * std::tan(0.5 * omega));
      if (bearing != nullptr) *bearing = Eigen::Vector3d(xd * r / r_d, yd * r / r_d, 1.0).normalized();
      return true;
    }
  }
  return false;
}

CameraModel CameraModel::scaled(double factor) const {
  // Pixel centres sit at integer coordinates, so pixel edges are at -0.5: a 2x2 box
  // down-sampling maps u to (u + 0.5) * factor - 0.5, and the principal point moves likewise.
  // The normalised image plane does not change, so the distortion coefficients stay.
  CameraModel out = *this;
  out.width = static_cast<int>(width * factor);
  out.height = static_cast<int>(height * factor);
  out.fx = fx * factor;
  out.fy = fy * factor;
  out.cx = (cx + 0.5) * factor - 0.5;
  out.cy = (cy + 0.5) * factor - 0.5;
  return out;
}

}  // namespace flyvo
