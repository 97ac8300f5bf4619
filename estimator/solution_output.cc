// \brief angles.csv of a solution folder (see solution_output.h).
#include "estimator/solution_output.h"

#include <algorithm>
#include <cmath>
#include <memory>
#include <vector>

#include "estimator/csv.h"
#include "estimator/environment.h"
#include "models/frames.h"

namespace spinaxis {

void WriteSolutionAngles(const FlightBundle& bundle, const AttitudeSolution& attitude,
                         const std::string& path) {
  const FlightConfig& config = bundle.config;
  std::shared_ptr<const Trajectory> trajectory = BundleTrajectory(bundle);
  const Environment env(config, trajectory);
  std::vector<std::string> header = {"t", "lunar_pitch_deg", "magnetic_pitch_deg",
                                     "lunar_sensor_angle_deg", "aoa_axis_deg"};
  for (const NamedMounting& p : config.instruments.probes) header.push_back("aoa_" + p.name + "_deg");
  std::vector<std::vector<double>> cols(header.size());
  auto angle_deg = [](const Eigen::Vector3d& a, const Eigen::Vector3d& b) {
    return RadToDeg(std::acos(std::clamp(a.dot(b), -1.0, 1.0)));
  };
  if (attitude.rows.empty()) {
    WriteCsvAtomic(path, header, cols);
    return;
  }
  // The field and the Moon from a table (environment.h: below 1e-3 mG and 1e-8 rad at this step;
  // the IGRF and ERFA at every 50 Hz row had been 1-2% of a whole-flight run), the velocity from
  // the trajectory.
  const double t_first = attitude.rows.front().attitude.t_s, t_last = attitude.rows.back().attitude.t_s;
  const EnvironmentTable table(env, t_first, std::max(t_last, t_first + 1.0), 0.1);
  for (const SolutionAttitudeRow& row : attitude.rows) {
    const double t = row.attitude.t_s;
    const Eigen::Matrix3d R_NED_B = row.attitude.q_NED_B.toRotationMatrix();
    const Eigen::Vector3d axis_N = AxisN(R_NED_B);
    const Eigen::Vector3d v_hat_N = trajectory->At(t).velocity_N_mps.normalized();
    const double lunar_pitch_deg = angle_deg(axis_N, table.MoonN(t));
    cols[0].push_back(t);
    cols[1].push_back(lunar_pitch_deg);
    cols[2].push_back(angle_deg(axis_N, table.FieldN(t).normalized()));
    cols[3].push_back(90.0 - lunar_pitch_deg);
    cols[4].push_back(angle_deg(axis_N, v_hat_N));
    for (size_t p = 0; p < config.instruments.probes.size(); ++p) {
      cols[5 + p].push_back(
          angle_deg(NeuFromBody(R_NED_B, config.instruments.probes[p].mounting.AxisB()), v_hat_N));
    }
  }
  WriteCsvAtomic(path, header, cols);
}

}  // namespace spinaxis
