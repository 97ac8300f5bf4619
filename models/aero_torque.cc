// \brief Aerodynamic restoring and damping torque, exponential atmospheres (see aero_torque.h).
#include "models/aero_torque.h"

#include <array>
#include <cmath>
#include <string>

#include "models/errors.h"
#include "models/frames.h"

namespace spinaxis {
namespace {

struct Layer {
  double base_km;
  double rho0_kg_m3;
  double scale_height_km;
};

// Vallado, Fundamentals of Astrodynamics and Applications, Table 8-4 (to 500 km).
constexpr std::array<Layer, 23> kLayers = {{
    {0, 1.225, 7.249},        {25, 3.899e-2, 6.349},    {30, 1.774e-2, 6.682},
    {40, 3.972e-3, 7.554},    {50, 1.057e-3, 8.382},    {60, 3.206e-4, 7.714},
    {70, 8.770e-5, 6.549},    {80, 1.905e-5, 5.799},    {90, 3.396e-6, 5.382},
    {100, 5.297e-7, 5.877},   {110, 9.661e-8, 7.263},   {120, 2.438e-8, 9.473},
    {130, 8.484e-9, 12.636},  {140, 3.845e-9, 16.149},  {150, 2.070e-9, 22.523},
    {180, 5.464e-10, 29.740}, {200, 2.789e-10, 37.105}, {250, 7.248e-11, 45.546},
    {300, 2.418e-11, 53.628}, {350, 9.518e-12, 53.298}, {400, 3.725e-12, 58.515},
    {450, 1.585e-12, 60.828}, {500, 6.967e-13, 63.822},
}};

double PiecewiseDensity(double h_km) {
  const Layer* layer = &kLayers[0];
  for (const auto& l : kLayers)
    if (h_km >= l.base_km) layer = &l;
  return layer->rho0_kg_m3 * std::exp(-(h_km - layer->base_km) / layer->scale_height_km);
}

void RequireNonNegative(double v, const char* name) {
  if (!(std::isfinite(v) && v >= 0.0))
    throw InputError(std::string("aero torque: ") + name + " = " + std::to_string(v) +
                     " must be finite and >= 0");
}

}  // namespace

double AirDensity_kg_m3(double altitude_m, AtmosphereModel model) {
  if (!std::isfinite(altitude_m)) throw InputError("air density: altitude is not finite");
  switch (model) {
    case AtmosphereModel::kExponential7200:
      return 1.225 * std::exp(-altitude_m / 7200.0);
    case AtmosphereModel::kPiecewiseExponential:
      return PiecewiseDensity(altitude_m / 1000.0);
  }
  throw InputError("air density: unknown atmosphere model");
}

void AeroTorqueParams::Check() const {
  RequireNonNegative(restoring_Nm_per_Pa_per_rad, "restoring_Nm_per_Pa_per_rad");
  RequireNonNegative(transverse_damping_Nm_s_per_Pa_rad, "transverse_damping_Nm_s_per_Pa_rad");
  RequireNonNegative(roll_damping_Nm_s_per_Pa_rad, "roll_damping_Nm_s_per_Pa_rad");
  if (atmosphere != AtmosphereModel::kExponential7200 &&
      atmosphere != AtmosphereModel::kPiecewiseExponential)
    throw InputError("aero torque: unknown atmosphere model");
}

Eigen::Vector3d AeroTorque_B_Nm(const AeroTorqueParams& params, const Eigen::Quaterniond& q_NED_B,
                                const Eigen::Vector3d& omega_B_rad_s,
                                const Eigen::Vector3d& velocity_NED_mps, double altitude_m) {
  if (!q_NED_B.coeffs().allFinite() || !omega_B_rad_s.allFinite() ||
      !velocity_NED_mps.allFinite() || !std::isfinite(altitude_m))
    throw InputError("aero torque: non-finite attitude, rate, velocity or altitude");
  const double speed = velocity_NED_mps.norm();
  const double q_Pa = DynamicPressure_Pa(AirDensity_kg_m3(altitude_m, params.atmosphere), speed);
  Eigen::Vector3d tau_B = Eigen::Vector3d::Zero();
  if (speed > 0.0) {
    const Eigen::Vector3d v_hat_B =
        q_NED_B.normalized().toRotationMatrix().transpose() * (velocity_NED_mps / speed);
    tau_B += params.restoring_Nm_per_Pa_per_rad * q_Pa * Eigen::Vector3d::UnitX().cross(v_hat_B);
  }
  tau_B -= params.transverse_damping_Nm_s_per_Pa_rad * q_Pa *
           Eigen::Vector3d(0.0, omega_B_rad_s(1), omega_B_rad_s(2));
  tau_B(0) -= params.roll_damping_Nm_s_per_Pa_rad * q_Pa * omega_B_rad_s(0);
  return tau_B;
}

TorqueFunction MakeAeroTorqueFunction(const AeroTorqueParams& params,
                                      const Trajectory& trajectory) {
  params.Check();
  const Trajectory* traj = &trajectory;
  return [params, traj](double t_s, const Eigen::Quaterniond& q_NED_B,
                        const Eigen::Vector3d& omega_B_rad_s) {
    const TrajectoryState s = traj->At(t_s);
    return AeroTorque_B_Nm(params, q_NED_B, omega_B_rad_s, NedFromNeu<double>(s.velocity_N_mps),
                           s.position.alt_m);
  };
}

}  // namespace spinaxis
