// \brief The flight simulator of `spinaxis simulate`: experiment YAML -> truth attitude ->
//        magnetometer, lunar sensor, photometer and gyro platform telemetry (+ faults) -> a flight
//        bundle.
//
// Pipeline (docs/simulation.md has the details and the experiment schema):
//   1. FlightConfig of the experiment's `flight:`; its trajectory is tabulated every
//      trajectory_step_s and the WHOLE simulation uses that table (so that the bundle's
//      trajectory.csv reproduces the environment the telemetry was made in).
//   2. Truth attitude: closed-form coning (models/coning.h) or RigidBodyPropagator started from the
//      closed-form state at attitude.initial.reference_time_s, propagated forward and (by time
//      reversal, t -> 2 t_ref - t, omega -> -omega) backward, stored every grid_step_s and
//      interpolated between nodes (cubic Hermite body rate, two RK4 steps of the quaternion
//      kinematics from the nearer node: ~1e-11 rad).
//   3. Magnetometer: field_B = BodyFromNeu(R_NED_B, field_N_mG), MagnetometerModel::SampleSeries.
//   4. Lunar sensor: FindReadouts on the truth, timing noise, angles per the saturation setting.
//   5. Photometers (SampleSeries) and the derived lunar angles (ReadPhotometerPeaks, merged).
//   6. Faults (dropouts, spikes, stuck channels, lunar clock offset).
//   7. Gyro platform (flight `gyro:`): GyroAnglesFromAttitude of the truth, unwrapped, + drift +
//      angle noise, through the MARS / MIDAS / ACS forward model (models/gyro_platform.h), gyro
//      faults; gyro.csv holds GyroConfig::ChannelNames(); the bundle's flight.yaml gets each
//      channel's initial_angle_deg at the first sample.
// Random numbers: one std::mt19937_64 per stream (magnetometer, lunar sensor, each photometer,
// each fault kind, gyro noise, gyro spikes, gyro dropouts), seeded with std::seed_seq{seed_lo, seed_hi, stream id}: the same seed gives the
// same bytes; changing a stream's settings does not reshuffle the others.
#pragma once

#include <cstdint>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "estimator/bundle.h"
#include "estimator/environment.h"
#include "estimator/flight_config.h"
#include "estimator/json.h"
#include "estimator/simulation_config.h"
#include "models/coning.h"
#include "models/lunar_sensor.h"

namespace spinaxis {

/// The true attitude along the simulated span.
class TruthAttitude {
 public:
  virtual ~TruthAttitude() = default;
  /// R_NED_B (body -> NED) at t [s]. Throws InputError outside [StartTime(), EndTime()].
  virtual Eigen::Matrix3d RotationNedFromBody(double t_s) const = 0;
  /// Body rate omega_B [rad/s] at t [s].
  virtual Eigen::Vector3d BodyRate_B(double t_s) const = 0;
  virtual double StartTime() const = 0;  ///< [s]
  virtual double EndTime() const = 0;    ///< [s]
};

/// Counts of what the faults did (also in truth_parameters.json).
struct FaultCounts {
  std::size_t dropped_rows = 0;     ///< magnetometer rows removed
  std::size_t spiked_values = 0;    ///< channel values with a spike
  std::size_t stuck_values = 0;     ///< channel values held
  std::size_t dropped_readouts = 0; ///< lunar readouts whose noisy time was not after the previous
};

/// Everything a simulation produced.
struct SimulationResult {
  SimulationConfig config;        ///< effective experiment (seed set to the one used)
  FlightBundle bundle;            ///< effective flight config + telemetry + truth
  std::shared_ptr<const Environment> environment;  ///< built on the bundle's trajectory table
  std::shared_ptr<const TruthAttitude> truth;
  ConingParams<double> reference_coning;  ///< closed form at attitude.reference_time_s
  Eigen::Matrix3d inertia_B_kgm2 = Eigen::Matrix3d::Identity();  ///< [kg m^2]
  std::vector<LunarReadout> true_readouts;  ///< true times and angles, before noise and faults
  FaultCounts faults;
  JsonValue truth_parameters;     ///< truth_parameters.json
  double truth_seconds = 0.0;     ///< wall time of the truth attitude [s]
  double total_seconds = 0.0;     ///< wall time of Simulate [s]
};

/// Run the pipeline for an experiment and its (already loaded) base flight. `seed` overrides
/// config.seed. Throws InputError on inconsistent inputs (span outside the trajectory, a
/// photometer response for an unknown photometer, ...), ComputationError from the propagator.
SimulationResult Simulate(const SimulationConfig& config, const FlightConfig& flight,
                          std::optional<std::uint64_t> seed = std::nullopt);

/// LoadSimulationConfig + LoadFlightConfig(config.FlightPath()) + Simulate.
SimulationResult SimulateFile(const std::string& experiment_path,
                              std::optional<std::uint64_t> seed = std::nullopt);

/// Write the bundle (WriteBundle) plus simulation.yaml and truth_parameters.json into `dir`
/// atomically as a folder: everything goes to "<dir>.tmp" first, which is then renamed to `dir`.
/// An existing `dir` is replaced only when it holds a previous simulation (simulation.yaml);
/// otherwise InputError (nothing is deleted).
void WriteSimulation(const SimulationResult& result, const std::string& dir);

}  // namespace spinaxis
