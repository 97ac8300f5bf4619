// \brief Lunar sensor: parameter checks, angle reading and the readout-time finder (Brent).
#include "models/lunar_sensor.h"

#include <algorithm>
#include <limits>
#include <sstream>
#include <string>

#include "models/errors.h"

namespace spinaxis {
namespace {

/// g and side at t for the sensor's mounting.
struct PlaneSample {
  double g = 0.0;
  double side = 0.0;
  double angle_rad = 0.0;
};

/// Brent's method (zeroin) for f on [a, b] with f(a) f(b) < 0. Stops when |f| < tol_f or the bracket
/// is at the resolution of double. Returns the abscissa with the smallest |f| seen last.
template <typename F>
double BrentRoot(const F& f, double a, double b, double fa, double fb, double tol_f,
                 int max_iterations) {
  const double eps = std::numeric_limits<double>::epsilon();
  double c = a, fc = fa, d = b - a, e = d;
  for (int iter = 0; iter < max_iterations; ++iter) {
    if ((fb > 0.0 && fc > 0.0) || (fb < 0.0 && fc < 0.0)) {
      c = a;
      fc = fa;
      d = e = b - a;
    }
    if (std::abs(fc) < std::abs(fb)) {
      a = b;
      b = c;
      c = a;
      fa = fb;
      fb = fc;
      fc = fa;
    }
    const double tol1 = 2.0 * eps * std::abs(b) + 5e-16;  // [s]: 5e-16 s floor near t = 0
    const double xm = 0.5 * (c - b);
    if (std::abs(fb) < tol_f || fb == 0.0 || std::abs(xm) <= tol1) return b;
    if (std::abs(e) >= tol1 && std::abs(fa) > std::abs(fb)) {
      // Inverse quadratic interpolation (or secant when only two points are distinct).
      const double s = fb / fa;
      double p, q;
      if (a == c) {
        p = 2.0 * xm * s;
        q = 1.0 - s;
      } else {
        const double qq = fa / fc, r = fb / fc;
        p = s * (2.0 * xm * qq * (qq - r) - (b - a) * (r - 1.0));
        q = (qq - 1.0) * (r - 1.0) * (s - 1.0);
      }
      if (p > 0.0) q = -q;
      p = std::abs(p);
      if (2.0 * p < std::min(3.0 * xm * q - std::abs(tol1 * q), std::abs(e * q))) {
        e = d;
        d = p / q;
      } else {
        d = xm;
        e = d;
      }
    } else {
      d = xm;
      e = d;
    }
    a = b;
    fa = fb;
    b += std::abs(d) > tol1 ? d : std::copysign(tol1, xm);
    fb = f(b);
  }
  return b;
}

}  // namespace

void LunarSensorParams::Check() const {
  auto fail = [](const std::string& what, double value, const std::string& need) {
    std::ostringstream msg;
    msg << "lunar sensor: " << what << " = " << value << "; " << need;
    throw InputError(msg.str());
  };
  if (!(lambda_rad > 0.0 && lambda_rad < kPi)) {
    fail("lambda [rad]", lambda_rad, "need 0 < lambda < pi (the sensor cannot look along the axis)");
  }
  if (!std::isfinite(mu_rad)) fail("mu [rad]", mu_rad, "need a finite azimuth");
  if (!(std::isfinite(min_angle_rad) && std::isfinite(max_angle_rad) && min_angle_rad < max_angle_rad)) {
    fail("min angle [rad]", min_angle_rad, "need finite min < max angle (-26 .. +70 deg on A09.209-1)");
  }
  if (!(resolution_rad > 0.0 && std::isfinite(resolution_rad))) {
    fail("resolution [rad]", resolution_rad, "need a finite value > 0 (2 deg on A09.209-1)");
  }
}

void LunarEventOptions::Check() const {
  auto fail = [](const std::string& what, double value, const std::string& need) {
    std::ostringstream msg;
    msg << "lunar readout finder: " << what << " = " << value << "; " << need;
    throw InputError(msg.str());
  };
  if (!(spin_period_s > 0.0 && std::isfinite(spin_period_s))) {
    fail("spin period [s]", spin_period_s, "need a finite value > 0 (about 0.175 s on A09.209-1)");
  }
  if (grid_points_per_spin < 16) {
    fail("grid points per spin", grid_points_per_spin, "need >= 16 (grid step <= 1/16 spin period)");
  }
  if (!(plane_tolerance > 0.0)) fail("plane tolerance", plane_tolerance, "need a value > 0");
  if (max_iterations < 10) fail("max iterations", max_iterations, "need >= 10");
}

LunarSensor::LunarSensor(const LunarSensorParams& params) : params_(params) { params_.Check(); }

LunarReading LunarSensor::Read(double true_angle_rad) const {
  LunarReading out;
  if (!(true_angle_rad >= params_.min_angle_rad && true_angle_rad <= params_.max_angle_rad)) {
    out.saturated = true;
    return out;
  }
  const double res = params_.resolution_rad;
  const double top = std::floor((params_.max_angle_rad - params_.min_angle_rad) / res + 1e-9);
  const double k = std::min(std::round((true_angle_rad - params_.min_angle_rad) / res), top);
  out.saturated = false;
  out.angle_rad = params_.min_angle_rad + k * res;
  return out;
}

std::vector<LunarReadout> LunarSensor::FindReadouts(const AttitudeFunction& R_NED_B_at,
                                                    const DirectionNeuFunction& moon_N_at, double t0_s,
                                                    double t1_s, const LunarEventOptions& options) const {
  options.Check();
  if (!(std::isfinite(t0_s) && std::isfinite(t1_s) && t1_s >= t0_s)) {
    std::ostringstream msg;
    msg << "lunar readout finder: interval [" << t0_s << ", " << t1_s
        << "] s is not a finite interval with t1 >= t0";
    throw InputError(msg.str());
  }
  auto sample = [&](double t) {
    const Eigen::Vector3d moon_N = moon_N_at(t);
    const double norm = moon_N.norm();
    if (!(norm > 0.0 && std::isfinite(norm))) {
      std::ostringstream msg;
      msg << "lunar readout finder: the Moon direction at t = " << t << " s is zero or not finite";
      throw ComputationError(msg.str());
    }
    const Eigen::Vector3d moon_B = BodyFromNeu(R_NED_B_at(t), moon_N);
    const LunarGeometryT<double> geo = Geometry(moon_B);
    return PlaneSample{geo.plane_residual, geo.side, geo.angle_rad};
  };
  auto g_of = [&](double t) { return sample(t).g; };

  const double step_max = options.spin_period_s / options.grid_points_per_spin;
  const long n = std::max(1L, static_cast<long>(std::ceil((t1_s - t0_s) / step_max)));
  std::vector<double> t_grid(static_cast<std::size_t>(n) + 1), g_grid(t_grid.size());
  for (long i = 0; i <= n; ++i) {
    const double t = i == n ? t1_s : t0_s + (t1_s - t0_s) * static_cast<double>(i) / static_cast<double>(n);
    t_grid[static_cast<std::size_t>(i)] = t;
    g_grid[static_cast<std::size_t>(i)] = g_of(t);
  }

  std::vector<LunarReadout> out;
  auto accept = [&](double t) {
    const PlaneSample s = sample(t);
    if (!(s.side > 0.0)) return;  // the crossing on the far side of the axis
    LunarReadout r;
    r.t_s = t;
    r.angle_rad = s.angle_rad;
    r.plane_residual = s.g;
    r.reading = Read(s.angle_rad);
    out.push_back(r);
  };
  for (std::size_t i = 0; i < t_grid.size(); ++i) {
    if (g_grid[i] == 0.0) {
      accept(t_grid[i]);  // a root exactly on the grid belongs to that grid point only
      continue;
    }
    if (i + 1 < t_grid.size() && g_grid[i + 1] != 0.0 &&
        ((g_grid[i] < 0.0) != (g_grid[i + 1] < 0.0))) {
      accept(BrentRoot(g_of, t_grid[i], t_grid[i + 1], g_grid[i], g_grid[i + 1],
                       options.plane_tolerance, options.max_iterations));
    }
  }
  return out;
}

}  // namespace spinaxis
