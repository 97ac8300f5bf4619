// \brief Trajectory, field and Moon along a flight (see environment.h).
#include "estimator/environment.h"

#include "estimator/bundle.h"
#include "models/errors.h"

namespace spinaxis {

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

}  // namespace spinaxis
