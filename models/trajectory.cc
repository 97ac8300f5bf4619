// \brief Trajectory of the rocket: tabulated (cubic Hermite) and ballistic (boost + RK4 coast).
#include "models/trajectory.h"

#include <GeographicLib/Geocentric.hpp>
#include <algorithm>
#include <cmath>
#include <limits>
#include <sstream>
#include <string>
#include <utility>

#include "models/errors.h"

namespace spinaxis {
namespace {

constexpr double kGm_m3ps2 = 3.986004418e14;       // Earth's GM (WGS84) [m^3/s^2]
constexpr double kStep_s = 0.05;                   // RK4 step and table spacing [s]
constexpr double kMaxBoost_s = 200.0;              // longest boost the solver tries [s]
constexpr double kMaxCoast_s = 2.0e5;              // longest coast to apogee integrated [s]
constexpr double kEquatorialRadius_m = 6378137.0;  // WGS84 a [m]

std::string Num(double x) {
  std::ostringstream os;
  os << x;
  return os.str();
}

// Cubic Hermite on [t0, t0 + h] through (p0, v0) and (p1, v1) at s = (t - t0) / h in [0, 1]:
//   p(s) = h00 p0 + h10 h v0 + h01 p1 + h11 h v1,
//   h00 = 2s^3 - 3s^2 + 1, h10 = s^3 - 2s^2 + s, h01 = -2s^3 + 3s^2, h11 = s^3 - s^2;
// and its exact time derivative dp/dt = (1/h) dp/ds.
void HermiteEval(const Eigen::Vector3d& p0, const Eigen::Vector3d& v0, const Eigen::Vector3d& p1,
                 const Eigen::Vector3d& v1, double h, double s, Eigen::Vector3d* p,
                 Eigen::Vector3d* v) {
  const double s2 = s * s, s3 = s2 * s;
  const double h00 = 2.0 * s3 - 3.0 * s2 + 1.0;
  const double h10 = s3 - 2.0 * s2 + s;
  const double h01 = -2.0 * s3 + 3.0 * s2;
  const double h11 = s3 - s2;
  *p = h00 * p0 + (h10 * h) * v0 + h01 * p1 + (h11 * h) * v1;
  const double d00 = 6.0 * s2 - 6.0 * s;
  const double d10 = 3.0 * s2 - 4.0 * s + 1.0;
  const double d01 = -d00;
  const double d11 = 3.0 * s2 - 2.0 * s;
  *v = (d00 * p0 + d01 * p1) / h + d10 * v0 + d11 * v1;
}

// ---- Ballistic helpers: ECEF-fixed, non-rotating, spherical inverse-square gravity. ----

struct EcefState {
  Eigen::Vector3d r_m;    // ECEF position [m]
  Eigen::Vector3d v_mps;  // velocity, ECEF components [m/s]
};

Eigen::Vector3d GravityEcef(const Eigen::Vector3d& r_m) {
  const double n = r_m.norm();
  return (-kGm_m3ps2 / (n * n * n)) * r_m;
}

EcefState Rk4Step(const EcefState& s, double h_s) {
  const Eigen::Vector3d k1r = s.v_mps, k1v = GravityEcef(s.r_m);
  const Eigen::Vector3d k2r = s.v_mps + 0.5 * h_s * k1v;
  const Eigen::Vector3d k2v = GravityEcef(s.r_m + 0.5 * h_s * k1r);
  const Eigen::Vector3d k3r = s.v_mps + 0.5 * h_s * k2v;
  const Eigen::Vector3d k3v = GravityEcef(s.r_m + 0.5 * h_s * k2r);
  const Eigen::Vector3d k4r = s.v_mps + h_s * k3v;
  const Eigen::Vector3d k4v = GravityEcef(s.r_m + h_s * k3r);
  return {s.r_m + (h_s / 6.0) * (k1r + 2.0 * k2r + 2.0 * k3r + k4r),
          s.v_mps + (h_s / 6.0) * (k1v + 2.0 * k2v + 2.0 * k3v + k4v)};
}

// Geodetic point of an ECEF position [m].
Geodetic GeodeticFromEcef(const Eigen::Vector3d& r_m) {
  double lat_deg = 0, lon_deg = 0, h_m = 0;
  GeographicLib::Geocentric::WGS84().Reverse(r_m(0), r_m(1), r_m(2), lat_deg, lon_deg, h_m);
  return {DegToRad(lat_deg), DegToRad(lon_deg), h_m};
}

// Rate of change of the geodetic height [m/s]: the velocity along the ellipsoid normal (the
// local up) at the point's geodetic latitude and longitude.
double HeightRate(const Eigen::Vector3d& r_m, const Eigen::Vector3d& v_mps) {
  const Geodetic g = GeodeticFromEcef(r_m);
  return EcefFromEnuRotation(g.lat_rad, g.lon_rad).col(2).dot(v_mps);
}

// Keplerian apogee radius [m] of a coast state; +inf when the orbit is not bound.
double KeplerApogeeRadius(const EcefState& s) {
  const double r = s.r_m.norm();
  const double energy = 0.5 * s.v_mps.squaredNorm() - kGm_m3ps2 / r;  // [J/kg]
  if (!(energy < 0.0)) return std::numeric_limits<double>::infinity();
  const double a = -kGm_m3ps2 / (2.0 * energy);
  const double h2 = s.r_m.cross(s.v_mps).squaredNorm();
  const double e = std::sqrt(std::max(0.0, 1.0 + 2.0 * energy * h2 / (kGm_m3ps2 * kGm_m3ps2)));
  return a * (1.0 + e);
}

// The boost: a straight line from the launcher along the launch direction, acceleration
// burnout_velocity / t_b from rest (gravity and drag are not modelled during the boost).
struct Boost {
  Eigen::Vector3d origin_m;   // launcher, ECEF [m]
  Eigen::Vector3d unit_ecef;  // launch direction, ECEF components
  double burnout_velocity_mps = 0.0;

  EcefState At(double t_s, double t_b_s) const {
    if (t_b_s <= 0.0) return {origin_m, burnout_velocity_mps * unit_ecef};
    const double accel = burnout_velocity_mps / t_b_s;
    return {origin_m + (0.5 * accel * t_s * t_s) * unit_ecef, (accel * t_s) * unit_ecef};
  }
};

// Hermite interpolation of an ECEF state between two RK4 nodes h_s apart, at fraction s.
EcefState HermiteState(const EcefState& a, const EcefState& b, double h_s, double s) {
  EcefState out;
  HermiteEval(a.r_m, a.v_mps, b.r_m, b.v_mps, h_s, s, &out.r_m, &out.v_mps);
  return out;
}

struct Apogee {
  double t_s = 0.0;       // time after launch [s]
  double height_m = 0.0;  // geodetic height [m]
};

// Coast from the burnout state at t_b_s to the first maximum of the geodetic height.
// When `skip_above_m` is finite and the Keplerian apogee is certainly higher than it, returns
// height +inf without integrating (the bisection only needs "too high"). Throws InputError when
// the coast escapes or takes longer than kMaxCoast_s to reach apogee.
Apogee CoastApogee(const EcefState& burnout, double t_b_s, double skip_above_m) {
  const double r_apogee_m = KeplerApogeeRadius(burnout);
  if (std::isfinite(skip_above_m) && r_apogee_m - kEquatorialRadius_m > skip_above_m + 1.0e3) {
    return {std::numeric_limits<double>::infinity(), std::numeric_limits<double>::infinity()};
  }
  if (!std::isfinite(r_apogee_m)) {
    throw InputError("trajectory: the burnout velocity " + Num(burnout.v_mps.norm()) +
                     " m/s exceeds the escape velocity; the rocket has no apogee");
  }
  EcefState s = burnout;
  double rate = HeightRate(s.r_m, s.v_mps);
  if (rate <= 0.0) return {t_b_s, GeodeticFromEcef(s.r_m).alt_m};
  const long max_steps = static_cast<long>(kMaxCoast_s / kStep_s);
  for (long k = 0; k < max_steps; ++k) {
    const EcefState next = Rk4Step(s, kStep_s);
    const double next_rate = HeightRate(next.r_m, next.v_mps);
    if (next_rate <= 0.0) {
      // The height rate changes sign inside this step: bisect on the Hermite interpolant.
      double lo = 0.0, hi = 1.0;
      for (int i = 0; i < 60; ++i) {
        const double mid = 0.5 * (lo + hi);
        const EcefState m = HermiteState(s, next, kStep_s, mid);
        (HeightRate(m.r_m, m.v_mps) > 0.0 ? lo : hi) = mid;
      }
      const double frac = 0.5 * (lo + hi);
      const EcefState m = HermiteState(s, next, kStep_s, frac);
      return {t_b_s + (static_cast<double>(k) + frac) * kStep_s, GeodeticFromEcef(m.r_m).alt_m};
    }
    s = next;
    rate = next_rate;
  }
  throw InputError("trajectory: the coast needs more than " + Num(kMaxCoast_s) +
                   " s to reach apogee; lower burnout_velocity_mps or apogee_m");
}

}  // namespace

// ---------------------------------------------------------------------------------------------

void BallisticParams::Check() const {
  // Written as !(inside) so that NaN fails every check.
  if (!(launch_elevation_rad > 0.0 && launch_elevation_rad <= kPi / 2.0 * (1.0 + 1e-12))) {
    throw InputError("trajectory.launch_elevation_deg = " + Num(RadToDeg(launch_elevation_rad)) +
                     " deg: must be in (0, 90] deg");
  }
  if (!std::isfinite(launch_azimuth_rad)) {
    throw InputError("trajectory.launch_azimuth_deg = " + Num(RadToDeg(launch_azimuth_rad)) +
                     " deg: must be a finite angle");
  }
  if (!(burnout_velocity_mps > 0.0 && std::isfinite(burnout_velocity_mps))) {
    throw InputError("trajectory.burnout_velocity_mps = " + Num(burnout_velocity_mps) +
                     " m/s: must be > 0");
  }
  if (!(apogee_m > 0.0 && std::isfinite(apogee_m))) {
    throw InputError("trajectory.apogee_m = " + Num(apogee_m) + " m: must be > 0");
  }
  if (!(end_time_s > 0.0 && std::isfinite(end_time_s))) {
    throw InputError("trajectory.end_time_s = " + Num(end_time_s) + " s: must be > 0");
  }
}

// ---------------------------------------------------------------------------------------------

TabulatedTrajectory::TabulatedTrajectory(const Geodetic& launcher,
                                         std::vector<TrajectorySample> samples)
    : launcher_(launcher), samples_(std::move(samples)) {
  if (samples_.size() < 2) {
    throw InputError("trajectory: " + std::to_string(samples_.size()) +
                     " sample(s); at least 2 are needed");
  }
  for (std::size_t i = 0; i < samples_.size(); ++i) {
    const TrajectorySample& s = samples_[i];
    if (!(std::isfinite(s.t_s) && std::isfinite(s.lat_deg) && std::isfinite(s.lon_deg) &&
          std::isfinite(s.alt_m) && std::isfinite(s.v_north_mps) && std::isfinite(s.v_east_mps) &&
          std::isfinite(s.v_up_mps))) {
      throw InputError("trajectory sample " + std::to_string(i + 1) + " (t = " + Num(s.t_s) +
                       " s): a value is not a finite number");
    }
    if (!(std::abs(s.lat_deg) <= 90.0)) {
      throw InputError("trajectory sample " + std::to_string(i + 1) + " (t = " + Num(s.t_s) +
                       " s): latitude " + Num(s.lat_deg) + " deg is outside [-90, 90] deg");
    }
    if (i > 0 && !(s.t_s > samples_[i - 1].t_s)) {
      throw InputError("trajectory sample " + std::to_string(i + 1) + ": time " + Num(s.t_s) +
                       " s is not after " + Num(samples_[i - 1].t_s) +
                       " s (times must increase strictly)");
    }
  }
  launcher_ecef_m_ = EcefFromGeodetic(launcher_);
  const Eigen::Matrix3d ecef_from_enu = EcefFromEnuRotation(launcher_.lat_rad, launcher_.lon_rad);
  ecef_from_neu_.col(0) = ecef_from_enu.col(1);  // north
  ecef_from_neu_.col(1) = ecef_from_enu.col(0);  // east
  ecef_from_neu_.col(2) = ecef_from_enu.col(2);  // up
  position_N_m_.reserve(samples_.size());
  velocity_N_mps_.reserve(samples_.size());
  for (const TrajectorySample& s : samples_) {
    const Geodetic here{DegToRad(s.lat_deg), DegToRad(s.lon_deg), s.alt_m};
    position_N_m_.push_back(LocalNeuFromGeodetic(launcher_, here));
    velocity_N_mps_.push_back(NeuAtLauncherFromNeuAt(
        launcher_, here, Eigen::Vector3d(s.v_north_mps, s.v_east_mps, s.v_up_mps)));
  }
}

TrajectoryState TabulatedTrajectory::At(double t_s) const {
  const double t0 = samples_.front().t_s, tn = samples_.back().t_s;
  if (!(t_s >= t0 && t_s <= tn)) {
    throw InputError("time " + Num(t_s) + " s outside the trajectory span [" + Num(t0) + ", " +
                     Num(tn) + "] s");
  }
  // Segment [i - 1, i] with t_{i-1} <= t < t_i (the last segment for t == tn).
  auto it = std::upper_bound(samples_.begin(), samples_.end(), t_s,
                             [](double t, const TrajectorySample& s) { return t < s.t_s; });
  std::size_t i = static_cast<std::size_t>(it - samples_.begin());
  if (i >= samples_.size()) i = samples_.size() - 1;
  const std::size_t j = i - 1;
  const double h_s = samples_[i].t_s - samples_[j].t_s;
  const double s = (t_s - samples_[j].t_s) / h_s;

  TrajectoryState out;
  out.t_s = t_s;
  HermiteEval(position_N_m_[j], velocity_N_mps_[j], position_N_m_[i], velocity_N_mps_[i], h_s, s,
              &out.position_N_m, &out.velocity_N_mps);
  // Same as GeodeticFromLocalNeu(launcher_, position) without rebuilding a LocalCartesian.
  const Eigen::Vector3d r_ecef_m = launcher_ecef_m_ + ecef_from_neu_ * out.position_N_m;
  out.position = GeodeticFromEcef(r_ecef_m);
  return out;
}

double TabulatedTrajectory::StartTime() const { return samples_.front().t_s; }
double TabulatedTrajectory::EndTime() const { return samples_.back().t_s; }

// ---------------------------------------------------------------------------------------------

BallisticTrajectory::BallisticTrajectory(const Geodetic& launcher, const BallisticParams& params) {
  params.Check();
  Boost boost;
  boost.origin_m = EcefFromGeodetic(launcher);
  boost.unit_ecef =
      EcefFromEnuRotation(launcher.lat_rad, launcher.lon_rad) *
      EnuFromNeu<double>(UnitNFromElAz(params.launch_elevation_rad, params.launch_azimuth_rad));
  boost.burnout_velocity_mps = params.burnout_velocity_mps;
  const double target_m = launcher.alt_m + params.apogee_m;  // geodetic apogee height [m]

  // Apogee height as a function of the boost duration (increasing: a longer boost at the same
  // burnout speed starts the same coast higher up).
  auto apogee_for = [&](double t_b_s, double skip_above_m) {
    return CoastApogee(boost.At(t_b_s, t_b_s), t_b_s, skip_above_m);
  };
  const double inf = std::numeric_limits<double>::infinity();
  const Apogee at_zero = apogee_for(0.0, inf);
  const std::string what = " with burnout_velocity_mps = " + Num(params.burnout_velocity_mps) +
                           " m/s at elevation " + Num(RadToDeg(params.launch_elevation_rad)) +
                           " deg";
  if (at_zero.height_m > target_m) {
    throw InputError("trajectory: apogee_m = " + Num(params.apogee_m) + " m cannot be reached" +
                     what + ": even an instantaneous boost coasts (drag-free) to " +
                     Num(at_zero.height_m - launcher.alt_m) +
                     " m above the launcher; lower burnout_velocity_mps or raise apogee_m");
  }
  const Apogee at_max = apogee_for(kMaxBoost_s, target_m);
  if (at_max.height_m < target_m) {
    throw InputError("trajectory: apogee_m = " + Num(params.apogee_m) + " m cannot be reached" +
                     what + ": even a " + Num(kMaxBoost_s) + " s boost coasts only to " +
                     Num(at_max.height_m - launcher.alt_m) +
                     " m above the launcher; raise burnout_velocity_mps or lower apogee_m");
  }
  // Bisection on t_b in [0, kMaxBoost_s]: about 45 halvings reach 1e-11 s.
  double lo = 0.0, hi = kMaxBoost_s;
  for (int iter = 0; iter < 100 && hi - lo > 1e-11; ++iter) {
    const double mid = 0.5 * (lo + hi);
    const Apogee a = apogee_for(mid, target_m);
    if (a.height_m < target_m) {
      lo = mid;
    } else {
      hi = mid;
    }
    if (std::abs(a.height_m - target_m) < 1e-4) {  // [m]
      lo = hi = mid;
      break;
    }
  }
  burnout_time_s_ = 0.5 * (lo + hi);
  apogee_time_s_ = apogee_for(burnout_time_s_, inf).t_s;

  // The table: boost nodes every kStep_s plus burnout, then RK4 coast nodes every kStep_s from
  // burnout, up to end_time_s or impact (geodetic height back at the launcher's height).
  std::vector<EcefState> nodes;
  std::vector<double> times_s;
  const double t_end_s = params.end_time_s;
  const double t_b_s = burnout_time_s_;
  const std::size_t expected = static_cast<std::size_t>(t_end_s / kStep_s) + 4;
  nodes.reserve(expected);
  times_s.reserve(expected);
  // Node at launch (at rest on the launcher; for a boost shorter than 1 us, the burnout state).
  nodes.push_back(boost.At(0.0, t_b_s > 1e-6 ? t_b_s : 0.0));
  times_s.push_back(0.0);
  for (long k = 1;; ++k) {
    const double t = static_cast<double>(k) * kStep_s;
    if (t >= t_b_s - 1e-6 || t >= t_end_s - 1e-9) break;
    nodes.push_back(boost.At(t, t_b_s));
    times_s.push_back(t);
  }
  if (t_b_s >= t_end_s) {
    nodes.push_back(boost.At(t_end_s, t_b_s));
    times_s.push_back(t_end_s);
  } else {
    EcefState s = boost.At(t_b_s, t_b_s);
    if (t_b_s > 1e-6) {
      nodes.push_back(s);
      times_s.push_back(t_b_s);
    }
    for (long k = 1;; ++k) {
      const double t_prev = times_s.back();
      const double t_next = std::min(t_b_s + static_cast<double>(k) * kStep_s, t_end_s);
      const double h_s = t_next - t_prev;
      if (h_s <= 1e-9) break;
      const EcefState next = Rk4Step(s, h_s);
      const double h_next_m = GeodeticFromEcef(next.r_m).alt_m;
      if (h_next_m < launcher.alt_m && t_next > apogee_time_s_) {
        // Impact inside this step: bisect the height on the Hermite interpolant, then take one
        // RK4 step of that length so that the last node is on the integrated trajectory.
        double a = 0.0, b = 1.0;
        for (int i = 0; i < 60; ++i) {
          const double mid = 0.5 * (a + b);
          const EcefState m = HermiteState(s, next, h_s, mid);
          (GeodeticFromEcef(m.r_m).alt_m > launcher.alt_m ? a : b) = mid;
        }
        const double frac = 0.5 * (a + b);
        if (frac * h_s > 1e-9) {
          nodes.push_back(Rk4Step(s, frac * h_s));
          times_s.push_back(t_prev + frac * h_s);
        }
        break;
      }
      nodes.push_back(next);
      times_s.push_back(t_next);
      s = next;
      if (t_next >= t_end_s) break;
    }
  }

  std::vector<TrajectorySample> samples;
  samples.reserve(nodes.size());
  for (std::size_t i = 0; i < nodes.size(); ++i) {
    const Geodetic g = GeodeticFromEcef(nodes[i].r_m);
    const Eigen::Vector3d v_N_here =
        NeuFromEnu<double>(EcefFromEnuRotation(g.lat_rad, g.lon_rad).transpose() * nodes[i].v_mps);
    TrajectorySample row;
    row.t_s = times_s[i];
    row.lat_deg = RadToDeg(g.lat_rad);
    row.lon_deg = RadToDeg(g.lon_rad);
    row.alt_m = g.alt_m;
    row.v_north_mps = v_N_here(0);
    row.v_east_mps = v_N_here(1);
    row.v_up_mps = v_N_here(2);
    samples.push_back(row);
  }
  if (samples.size() < 2) {
    throw InputError("trajectory: end_time_s = " + Num(t_end_s) + " s leaves no trajectory");
  }
  table_ = std::make_unique<TabulatedTrajectory>(launcher, std::move(samples));
}

TrajectoryState BallisticTrajectory::At(double t_s) const { return table_->At(t_s); }
double BallisticTrajectory::StartTime() const { return table_->StartTime(); }
double BallisticTrajectory::EndTime() const { return table_->EndTime(); }
double BallisticTrajectory::BurnoutTime() const { return burnout_time_s_; }
double BallisticTrajectory::ApogeeTime() const { return apogee_time_s_; }

}  // namespace spinaxis
