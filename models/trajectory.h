// \brief Trajectory of the rocket: tabulated (trajectory.csv) or ballistic from the config.
//
// Both give the geodetic position and the velocity at any time inside their span. Velocities
// are in the launcher's NEU frame (frames.h); positions also in that frame [m] from the launcher.
#pragma once

#include <Eigen/Core>
#include <memory>
#include <vector>

#include "models/frames.h"

namespace spinaxis {

/// State of the rocket's centre of mass at one time.
struct TrajectoryState {
  double t_s = 0.0;                                        ///< time after launch [s]
  Geodetic position;                                       ///< geodetic position (WGS84)
  Eigen::Vector3d position_N_m = Eigen::Vector3d::Zero();  ///< from the launcher, launcher NEU [m]
  Eigen::Vector3d velocity_N_mps = Eigen::Vector3d::Zero();  ///< launcher NEU [m/s]
};

/// Interface: position and velocity at any time in [StartTime(), EndTime()].
class Trajectory {
 public:
  virtual ~Trajectory() = default;
  /// State at t [s] after launch. Throws InputError outside the span.
  virtual TrajectoryState At(double t_s) const = 0;
  virtual double StartTime() const = 0;  ///< [s]
  virtual double EndTime() const = 0;    ///< [s]
};

/// One row of trajectory.csv.
struct TrajectorySample {
  double t_s = 0.0;          ///< [s] after launch
  double lat_deg = 0.0;      ///< geodetic latitude [deg]
  double lon_deg = 0.0;      ///< longitude [deg], + east
  double alt_m = 0.0;        ///< height above WGS84 [m]
  double v_north_mps = 0.0;  ///< [m/s]
  double v_east_mps = 0.0;   ///< [m/s]
  double v_up_mps = 0.0;     ///< [m/s]
};

/// Tabulated trajectory. Each sample is converted to the launcher NEU frame (position with
/// LocalNeuFromGeodetic; its velocity, given in the local NEU at the sample point, with
/// NeuAtLauncherFromNeuAt). Between samples the position is the cubic Hermite through the two
/// positions and velocities, and the velocity is the time derivative of that same cubic (so
/// velocity and position are consistent; at the samples it equals the tabulated velocity). Cubic
/// motions are reproduced exactly. The geodetic position is the WGS84 point of the interpolated
/// launcher-NEU position (as GeodeticFromLocalNeu). At() is a binary search plus a cubic: no
/// allocation. Needs >= 2 samples with strictly increasing times.
class TabulatedTrajectory final : public Trajectory {
 public:
  /// Throws InputError on fewer than 2 samples, non-increasing times, a non-finite value or a
  /// latitude outside [-90, 90] deg (the message names the 1-based sample number).
  TabulatedTrajectory(const Geodetic& launcher, std::vector<TrajectorySample> samples);
  /// State at t [s] in [StartTime(), EndTime()]; throws InputError outside, e.g.
  /// "time 401.2 s outside the trajectory span [0, 400] s".
  TrajectoryState At(double t_s) const override;
  double StartTime() const override;  ///< first sample time [s]
  double EndTime() const override;    ///< last sample time [s]

 private:
  Geodetic launcher_;
  Eigen::Vector3d launcher_ecef_m_ = Eigen::Vector3d::Zero();    // launcher, ECEF [m]
  Eigen::Matrix3d ecef_from_neu_ = Eigen::Matrix3d::Identity();  // columns: N, E, U in ECEF
  std::vector<TrajectorySample> samples_;
  std::vector<Eigen::Vector3d> position_N_m_;  // per sample, launcher NEU
  std::vector<Eigen::Vector3d> velocity_N_mps_;
};

/// Parameters of the ballistic trajectory (config keys under `trajectory:`).
struct BallisticParams {
  double launch_elevation_rad = 0.0;  ///< launcher elevation [rad]
  double launch_azimuth_rad = 0.0;    ///< launcher azimuth [rad] from north, + east
  double burnout_velocity_mps = 0.0;  ///< speed at burnout [m/s]
  double apogee_m = 0.0;              ///< apogee height above the launcher's ellipsoid height [m]
  double end_time_s = 600.0;          ///< last time the trajectory is needed [s]
  /// Throws InputError naming the bad field (elevation in (0, 90] deg, azimuth finite, speeds,
  /// apogee and end_time_s > 0 and finite).
  void Check() const;
};

/// Ballistic trajectory: a straight boost from the launcher along the launch direction
/// (elevation/azimuth in the launcher NEU) with constant acceleration from rest up to
/// burnout_velocity_mps over the boost duration t_b (gravity and drag not modelled in the boost),
/// then a drag-free coast in a spherical inverse-square gravity field toward the Earth's centre
/// (GM = 3.986004418e14 m^3/s^2), integrated in ECEF treated as inertial: Earth rotation (and so
/// Coriolis, centrifugal and the launcher's eastward speed) is neglected. t_b is solved by
/// bisection in [0, 200] s (the apogee height increases with t_b) so that the coast's maximum
/// geodetic height equals launcher.alt_m + apogee_m. Because even t_b -> 0 coasts from the
/// launcher at the burnout speed, a burnout velocity too high for the apogee (drag-free) is an
/// error, as is one too low even with a 200 s boost: the constructor then throws InputError
/// saying which and how high the coast would go. Tabulated at 0.05 s (RK4; burnout is a node)
/// and interpolated like TabulatedTrajectory. The table starts at 0 s on the launcher and ends
/// at params.end_time_s or at impact (the first time after apogee the geodetic height is back
/// at launcher.alt_m), whichever is first: At() throws InputError after EndTime().
class BallisticTrajectory final : public Trajectory {
 public:
  /// Calls params.Check(); throws InputError when the apogee cannot be reached (see above), the
  /// burnout velocity exceeds escape velocity, or the apogee is more than 2e5 s after burnout.
  BallisticTrajectory(const Geodetic& launcher, const BallisticParams& params);
  /// State at t [s]; throws InputError outside [StartTime(), EndTime()].
  TrajectoryState At(double t_s) const override;
  double StartTime() const override;  ///< 0 [s]
  double EndTime() const override;    ///< min(end_time_s, impact time) [s]
  double BurnoutTime() const;         ///< solved boost duration t_b [s]
  /// Time of the maximum geodetic height [s] (may be after EndTime() when end_time_s is short).
  double ApogeeTime() const;

 private:
  double burnout_time_s_ = 0.0;
  double apogee_time_s_ = 0.0;
  std::unique_ptr<TabulatedTrajectory> table_;
};

}  // namespace spinaxis
