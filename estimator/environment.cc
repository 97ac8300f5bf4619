// \brief Trajectory, field and Moon along a flight (see environment.h).
#include "estimator/environment.h"

#include <algorithm>
#include <cmath>

#include "estimator/bundle.h"
#include "models/errors.h"

namespace spinaxis {

std::shared_ptr<const Trajectory> BundleTrajectory(const FlightBundle& bundle) {
  if (bundle.trajectory) return std::make_shared<TabulatedTrajectory>(bundle.config.site, *bundle.trajectory);
  return MakeTrajectory(bundle.config);
}

std::shared_ptr<const Trajectory> MakeTrajectory(const FlightConfig& config) {
  if (config.trajectory.source == TrajectoryConfig::Source::kFile) {
    const std::string path = config.ResolvePath(config.trajectory.file);
    return std::make_shared<TabulatedTrajectory>(config.site, ReadTrajectoryCsv(path));
  }
  return std::make_shared<BallisticTrajectory>(config.site, config.trajectory.ballistic);
}

Environment::Environment(const FlightConfig& config)
    : Environment(config, MakeTrajectory(config)) {}

Environment::Environment(const FlightConfig& config, std::shared_ptr<const Trajectory> trajectory)
    : launcher_(config.site),
      launch_epoch_(config.launch_epoch),
      trajectory_(std::move(trajectory)),
      field_(GeomagneticModel::Igrf13().AtYear(DecimalYear(config.launch_epoch))) {
  // Nodes every 60 s reproduce the direct ERFA computation to ~1e-10 rad (models/moon.h).
  moon_ = std::make_unique<MoonEphemeris>(launch_epoch_, config.dut1_s, trajectory_->StartTime(),
                                          trajectory_->EndTime(), 60.0);
}

EnvironmentSample Environment::At(double t_s) const {
  EnvironmentSample s;
  s.t_s = t_s;
  s.state = trajectory_->At(t_s);
  const Geodetic& here = s.state.position;
  s.field_N_mG = NeuAtLauncherFromNeuAt(launcher_, here, field_.FieldN_mG(here));
  const MoonObservation moon = moon_->Observe(t_s, here);
  s.moon_N = NeuAtLauncherFromNeuAt(launcher_, here, moon.direction_N).normalized();
  s.moon_distance_km = moon.distance_km;
  s.moon_illuminated_fraction = moon.illuminated_fraction;
  return s;
}

EnvironmentTable::EnvironmentTable(const Environment& env, double t0, double t1, double step)
    : t0_(t0), step_(step) {
  const auto n = static_cast<std::size_t>(std::ceil((t1 - t0) / step)) + 1;
  for (std::size_t k = 0; k < std::max<std::size_t>(n, 2); ++k) {
    const double t = std::min(t0 + static_cast<double>(k) * step, env.trajectory().EndTime());
    const EnvironmentSample s = env.At(t);
    field_N_mG_.push_back(s.field_N_mG);
    moon_N_.push_back(s.moon_N);
  }
}

Eigen::Vector3d EnvironmentTable::FieldN(double t) const { return Interp(field_N_mG_, t); }

Eigen::Vector3d EnvironmentTable::MoonN(double t) const { return Interp(moon_N_, t).normalized(); }

Eigen::Vector3d EnvironmentTable::Interp(const std::vector<Eigen::Vector3d>& v, double t) const {
  double x = (t - t0_) / step_;
  x = std::clamp(x, 0.0, static_cast<double>(v.size() - 1));
  auto k = static_cast<std::size_t>(x);
  if (k >= v.size() - 1) k = v.size() - 2;
  const double w = x - static_cast<double>(k);
  return (1.0 - w) * v[k] + w * v[k + 1];
}

}  // namespace spinaxis
