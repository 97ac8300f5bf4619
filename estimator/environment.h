// \brief The flight's environment: trajectory, geomagnetic field and Moon along it, all in the
// launcher's NEU frame (the report's north, east, vertical system), ready for the simulator and
// the estimators.
#pragma once

#include <memory>
#include <vector>

#include <Eigen/Core>

#include "estimator/bundle.h"
#include "estimator/flight_config.h"
#include "models/geomagnetic_field.h"
#include "models/moon.h"
#include "models/trajectory.h"

namespace spinaxis {

/// Everything the sensors see from outside at one time.
struct EnvironmentSample {
  double t_s = 0.0;                 ///< [s] after launch
  TrajectoryState state;            ///< position and velocity (launcher NEU)
  Eigen::Vector3d field_N_mG;       ///< IGRF at the rocket, launcher NEU components [mG]
  Eigen::Vector3d moon_N;           ///< unit vector rocket -> Moon, launcher NEU (topocentric)
  double moon_distance_km = 0.0;    ///< rocket -> Moon [km]
  double moon_illuminated_fraction = 0.0;  ///< 0..1
};

/// Trajectory + field + Moon for one flight. Immutable after construction; At() is thread-safe.
class Environment {
 public:
  /// Builds the trajectory from the config (ballistic, or `trajectory.csv` resolved against the
  /// config's folder), the IGRF-13 field frozen at the launch epoch's decimal year, and a Moon
  /// ephemeris over the trajectory's span. Throws InputError on a bad config or trajectory file.
  explicit Environment(const FlightConfig& config);
  /// Same with an explicit trajectory (e.g. read from a bundle).
  Environment(const FlightConfig& config, std::shared_ptr<const Trajectory> trajectory);

  /// The environment at t [s] after launch. Throws InputError outside the trajectory's span.
  EnvironmentSample At(double t_s) const;

  const Trajectory& trajectory() const { return *trajectory_; }
  const Geodetic& launcher() const { return launcher_; }
  double decimal_year() const { return field_.DecimalYear(); }

 private:
  Geodetic launcher_;
  UtcEpoch launch_epoch_;
  std::shared_ptr<const Trajectory> trajectory_;
  FieldAtEpoch field_;
  std::unique_ptr<MoonEphemeris> moon_;
};

/// The environment's field and Moon tabulated on a uniform grid over [t0, t1] and linearly
/// interpolated: along a flight the field changes by < 1 mG/s and the Moon direction by
/// < 1e-5 rad/s, so at a 0.05-0.5 s step the error is below 1e-3 mG and 1e-8 rad. Nodes past the
/// trajectory's end repeat its last state; times outside [t0, t1] take the nearest end.
class EnvironmentTable {
 public:
  /// step [s] > 0, t1 > t0 (the caller checks them). Throws InputError when env cannot be
  /// evaluated at t0.
  EnvironmentTable(const Environment& env, double t0, double t1, double step);
  Eigen::Vector3d FieldN(double t) const;  ///< field, launcher NEU [mG]
  Eigen::Vector3d MoonN(double t) const;   ///< unit Moon direction, launcher NEU

 private:
  Eigen::Vector3d Interp(const std::vector<Eigen::Vector3d>& v, double t) const;
  double t0_ = 0.0, step_ = 1.0;
  std::vector<Eigen::Vector3d> field_N_mG_, moon_N_;
};

/// The trajectory a config describes (ballistic, or its trajectory file). Throws InputError.
std::shared_ptr<const Trajectory> MakeTrajectory(const FlightConfig& config);

/// The trajectory of a bundle: its trajectory.csv when it has one, else its config's
/// (MakeTrajectory). Throws InputError.
std::shared_ptr<const Trajectory> BundleTrajectory(const FlightBundle& bundle);

}  // namespace spinaxis
